"""`twin sweep --backend ray --ray-address` on a real Ray cluster: a head and a worker started by `ray start` on
this machine, each in its own session and stopped by killing its own process group, so that no other Ray on the
machine is touched (`ray stop` would stop them all). docs/perturbation.md has the recipe for a real network."""

import csv
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("ray", reason="Ray is an extra: pip install -e '.[ray]'")

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
RAY = str(Path(sys.executable).with_name("ray"))
#: How long a node may take to join (Ray's own start-up is 5-15 s here); a hang guard, not a measurement.
JOIN_DEADLINE_S = 180.0
VARIANTS = (0.0, 1.0, 2.0, 3.0)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start_node(args: list[str], temp_dir: Path) -> subprocess.Popen:
    return subprocess.Popen([RAY, "start", "--block", "--disable-usage-stats", "--num-cpus", "1",
                             "--node-ip-address", "127.0.0.1", *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True,
                            env={**os.environ, "RAY_TMPDIR": str(temp_dir)})


def _stop_node(proc: subprocess.Popen) -> None:
    """Kill the node's own process group (`ray start --block` and the raylet, store and workers it started)."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            continue
        time.sleep(1.0)  # the group's daemons outlive its leader for a moment
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            return


def _alive_nodes(address: str) -> int:
    out = subprocess.run([RAY, "status", "--address", address], capture_output=True, text=True).stdout
    active = out.split("Active:")[1].split("Pending:")[0] if "Active:" in out else ""
    return sum(1 for line in active.splitlines() if "node_" in line)


def _wait_for_nodes(address: str, count: int, procs) -> None:
    deadline = time.monotonic() + JOIN_DEADLINE_S
    while _alive_nodes(address) < count:
        for proc in procs:
            assert proc.poll() is None, f"ray start exited with {proc.returncode}"
        assert time.monotonic() < deadline, f"the cluster at {address} has fewer than {count} nodes"
        time.sleep(1.0)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    temp = tmp_path_factory.mktemp("ray")
    address = f"127.0.0.1:{_free_port()}"
    head = _start_node(["--head", "--port", address.split(":")[1], "--include-dashboard=false",
                        "--temp-dir", str(temp)], temp)
    nodes = [head]
    try:
        _wait_for_nodes(address, 1, nodes)
        nodes.append(_start_node(["--address", address], temp))
        _wait_for_nodes(address, 2, nodes)
        yield address, temp
    finally:
        for proc in reversed(nodes):
            _stop_node(proc)


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("sweep") / "cluster.yaml"
    grid = ", ".join(str(p) for p in VARIANTS)
    path.write_text(f"name: cluster\nscenario: {SCENARIOS / 'sweep_circle.yaml'}\ntracking_duration_s: 3\n"
                    f"identification: {{duration_s: 3, starts: 1}}\ngrid: {{payload_kg: [{grid}]}}\n")
    return path


@pytest.fixture(scope="module")
def local_rows(sweep_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    _sweep(sweep_file, out, "--workers", "2")
    return _rows(out / "results.csv")


def _sweep(sweep: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "twin.cli", "sweep", str(sweep), "--out", str(out), "--json",
                           *extra], capture_output=True, text=True)


def _rows(path: Path) -> list[dict]:
    with open(path) as handle:
        return sorted(({k: v for k, v in row.items() if k != "seconds"} for row in csv.DictReader(handle)),
                      key=lambda r: r["variant"])


def test_rows_on_the_cluster_are_the_local_pools(cluster, sweep_file, local_rows, tmp_path):
    address, _ = cluster
    proc = _sweep(sweep_file, tmp_path / "out", "--backend", "ray", "--ray-address", address)
    assert proc.returncode == 0, proc.stderr
    rows = _rows(tmp_path / "out" / "results.csv")
    assert len(rows) == len(VARIANTS) and all(r["status"] == "ok" for r in rows)
    assert rows == local_rows


def test_a_worker_killed_mid_sweep_loses_no_variant(cluster, sweep_file, local_rows, tmp_path):
    """A third node joins, the sweep starts, and that node is killed once the first row lands: its task is
    retried on the others (or `--resume` finishes the sweep), and every variant lands exactly once."""
    address, temp = cluster
    extra = _start_node(["--address", address], temp)
    try:
        _wait_for_nodes(address, 3, [extra])
        out = tmp_path / "out"
        results = out / "results.csv"
        sweep = subprocess.Popen([sys.executable, "-m", "twin.cli", "sweep", str(sweep_file), "--out", str(out),
                                  "--backend", "ray", "--ray-address", address, "--json"],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

        def landed() -> int:
            return len(_rows(results)) if results.is_file() else 0

        while landed() == 0 and sweep.poll() is None:
            time.sleep(0.05)
        at_kill = landed()
        _stop_node(extra)
        rc = sweep.wait(timeout=600)
    finally:
        _stop_node(extra)
    assert at_kill < len(VARIANTS), "the sweep ended before the worker was killed: nothing was tested"
    if rc != 0:
        resumed = _sweep(sweep_file, out, "--backend", "ray", "--ray-address", address, "--resume")
        assert resumed.returncode == 0, resumed.stderr
    with open(results) as handle:
        keys = [row["variant"] for row in csv.DictReader(handle)]
    assert sorted(keys) == sorted(set(keys)) and len(keys) == len(VARIANTS)
    assert _rows(results) == local_rows
