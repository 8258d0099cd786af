"""A real Ray cluster on this machine: a head and a worker started by `ray start`, a sweep run on it, its rows
compared with the local pool's, and a worker killed mid-sweep.

    python bench/bench_ray_cluster.py [--variants 4] [--seconds 4]

Each `ray start --block` runs in its own session (process group) and is stopped by killing that group, so
nothing else on the machine that uses Ray is touched (`ray stop` would stop every Ray on the machine).
Prints the wall time of the local pool and of the cluster on the same sweep, whether their rows (less the
per-variant seconds) are identical, and, after a worker is killed mid-sweep and the sweep resumed, whether
every variant landed exactly once.
"""

import argparse
import csv
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RAY = str(Path(sys.executable).with_name("ray"))


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(args, log):
    return subprocess.Popen([RAY, "start", "--block", "--disable-usage-stats", "--num-cpus", "1",
                             "--node-ip-address", "127.0.0.1", *args], stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)


def _stop(proc) -> None:
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=15)
            time.sleep(1.0)  # the group's daemons outlive the leader for a moment
        except subprocess.TimeoutExpired:
            continue


def _nodes(address: str) -> int:
    out = subprocess.run([RAY, "status", "--address", address], capture_output=True, text=True).stdout
    active = out.split("Active:")[1].split("Pending:")[0] if "Active:" in out else ""
    return sum(1 for line in active.splitlines() if "node_" in line)


def _rows(path: Path):
    with open(path) as handle:
        return sorted(({k: v for k, v in r.items() if k != "seconds"} for r in csv.DictReader(handle)),
                      key=lambda r: r["variant"])


def _sweep(sweep: Path, out: Path, *extra) -> float:
    tic = time.monotonic()
    subprocess.run([sys.executable, "-m", "twin.cli", "sweep", str(sweep), "--out", str(out), *extra],
                   check=True, capture_output=True, text=True)
    return time.monotonic() - tic


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", type=int, default=4)
    ap.add_argument("--seconds", type=float, default=4.0, help="tracking and identification duration per variant")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="twin-ray-"))
    sweep = tmp / "sweep.yaml"
    # payloads spread over the Kobuki's 0-5 kg, whatever the count
    grid = ", ".join(f"{5.0 * k / max(1, args.variants - 1):.4g}" for k in range(args.variants))
    sweep.write_text(f"name: cluster\nscenario: {ROOT / 'scenarios' / 'sweep_circle.yaml'}\n"
                     f"tracking_duration_s: {args.seconds}\nidentification: {{duration_s: {args.seconds}, starts: 1}}\n"
                     f"grid: {{payload_kg: [{grid}]}}\n")
    local_s = _sweep(sweep, tmp / "local", "--workers", "2")
    print(f"local pool, 2 workers: {local_s:.1f} s for {args.variants} variants")

    port = _port()
    address = f"127.0.0.1:{port}"
    log = subprocess.DEVNULL  # Ray's own logs are under --temp-dir
    head = _start(["--head", "--port", str(port), "--include-dashboard=false", "--temp-dir", str(tmp / "ray")], log)
    workers = []
    try:
        tic = time.monotonic()
        while _nodes(address) < 1:
            time.sleep(1.0)
        workers.append(_start(["--address", address], log))
        while _nodes(address) < 2:
            time.sleep(1.0)
        print(f"cluster of 2 nodes up in {time.monotonic() - tic:.1f} s")
        cluster_s = _sweep(sweep, tmp / "cluster", "--backend", "ray", "--ray-address", address)
        same = _rows(tmp / "local" / "results.csv") == _rows(tmp / "cluster" / "results.csv")
        print(f"cluster: {cluster_s:.1f} s ({cluster_s / local_s:.2f}x the local pool); rows identical: {same}")

        # A worker killed while the sweep runs: Ray retries its tasks elsewhere, or --resume finishes them.
        proc = subprocess.Popen([sys.executable, "-m", "twin.cli", "sweep", str(sweep), "--out", str(tmp / "killed"),
                                 "--backend", "ray", "--ray-address", address],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(0.5 * cluster_s)
        _stop(workers.pop())
        rc = proc.wait()
        if rc != 0:
            _sweep(sweep, tmp / "killed", "--backend", "ray", "--ray-address", address, "--resume")
        with open(tmp / "killed" / "results.csv") as handle:
            variants = [r["variant"] for r in csv.DictReader(handle)]
        once = sorted(variants) == sorted(set(variants)) and len(variants) == args.variants
        same = _rows(tmp / "killed" / "results.csv") == _rows(tmp / "local" / "results.csv")
        print(f"worker killed mid-sweep: sweep rc {rc}{', resumed' if rc else ''}; every variant exactly once: "
              f"{once}; rows identical to local: {same}")
    finally:
        for w in workers:
            _stop(w)
        _stop(head)


if __name__ == "__main__":
    main()
