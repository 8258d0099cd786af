"""Watching a run: the pacer, the watchers' view of the run, MuJoCo's viewer under Xvfb, the Foxglove server
through a WebSocket client, and that none of them changes a run's results."""

import asyncio
import base64
import contextlib
import io
import json
import os
import shutil
import struct
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import twin.io.live as live
from twin import cli
from twin.io.scenario import load_scenario
from twin.studies.tracking import run_tracking

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "paper_circle.yaml"


def same_run(a, b) -> None:
    """Two runs' results bit for bit: every plant's every trace, the metrics, the bodies."""
    assert a.results_dict() == b.results_dict()
    for name in a.plants:
        pa, pb = a.plants[name], b.plants[name]
        for field in ("pose", "velocity", "measured_pose", "measured_velocity", "command", "errors"):
            assert np.array_equal(getattr(pa, field).array, getattr(pb, field).array), (name, field)
        for sensor, trace in pa.sensors.items():
            assert np.array_equal(trace.signals.array, pb.sensors[sensor].signals.array), sensor
            for key, array in trace.arrays.items():
                assert np.array_equal(array, pb.sensors[sensor].arrays[key], equal_nan=True), (sensor, key)
    for body, poses in a.body_poses.items():
        assert np.array_equal(poses.array, b.body_poses[body].array), body


# ------------------------------------------------------------------ the pacer and the watchers' view
class FakeClock:
    def __init__(self):
        self.now, self.sleeps = 100.0, []

    def monotonic(self):
        return self.now

    def sleep(self, seconds):
        self.sleeps.append(seconds)
        self.now += seconds


def test_the_pacer_holds_each_tick_until_its_wall_time(monkeypatch):
    clock = FakeClock()
    monkeypatch.setattr(live.time, "monotonic", clock.monotonic)
    monkeypatch.setattr(live.time, "sleep", clock.sleep)
    pacer = live.Pacer(2.0)
    pacer.start(None)
    clock.now += 0.1  # the run's own work before tick 1
    pacer.tick(1, 1.0)  # due 0.5 s after the start at 2x
    assert clock.sleeps == [pytest.approx(0.4)]
    clock.now += 1.0  # late: no wait, no catching up
    pacer.tick(2, 1.2)
    assert len(clock.sleeps) == 1
    assert pacer.waited_s == pytest.approx(0.4)
    unwatched = live.Pacer(1.0, watched=lambda: False)
    unwatched.start(None)
    unwatched.tick(1, 10.0)
    fastest = live.Pacer(live.AS_FAST_AS_POSSIBLE)
    fastest.start(None)
    fastest.tick(1, 10.0)
    assert len(clock.sleeps) == 1
    with pytest.raises(ValueError):
        live.Pacer(0.0)


class Spy:
    """A watcher that reads everything a live view may read, at every tick."""

    def __init__(self):
        self.events, self.poses, self.scans = [], [], 0

    def start(self, run):
        self.run = run
        self.events.append("start")

    def tick(self, k, t_s):
        assert t_s == self.run.t[k]
        row = self.run.logger.latest("twin")
        self.poses.append(row["pose"])
        for name, rows in self.run.sensor_rows.items():
            assert len(rows) == k + 1, name
        self.scans += "scan" in self.run.sensor_rows
        _ = self.run.twin.data.qpos.copy(), self.run.references[k]

    def close(self):
        self.events.append("close")


def test_a_watched_run_is_the_unwatched_run_and_the_watcher_sees_it_as_it_goes():
    scenario = load_scenario(ROOT / "scenarios" / "room_walker.yaml")
    spy = Spy()
    watched = run_tracking(scenario, duration_s=3.0, watchers=[spy])
    plain = run_tracking(scenario, duration_s=3.0)
    same_run(watched, plain)
    assert spy.events == ["start", "close"]
    seen = np.array(spy.poses)
    assert seen.shape == (watched.t.size, 3) and spy.scans == watched.t.size
    assert np.array_equal(seen[:, :2], watched.plants["twin"].pose.array[:, :2])  # theta is unwrapped after


def test_watchers_are_closed_when_the_run_fails():
    class Failing(Spy):
        def tick(self, k, t_s):
            if k == 3:
                raise RuntimeError("boom")

    spy, failing = Spy(), Failing()
    with pytest.raises(RuntimeError, match="boom"):
        run_tracking(load_scenario(SCENARIO), duration_s=1.0, watchers=[spy, failing])
    assert spy.events == ["start", "close"] and failing.events == ["start", "close"]


# ------------------------------------------------------------------ MuJoCo's viewer, on a virtual display
def run_cli_main(argv):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = cli.main(argv)
        except SystemExit as exc:
            code = exc.code
    return code, err.getvalue()


def test_view_without_a_display_is_one_line_before_the_run(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    code, err = run_cli_main(["run", str(SCENARIO), "--view", "--out", str(tmp_path / "out")])
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "--view: no display for MuJoCo's viewer (DISPLAY is not set)" in err
    assert not (tmp_path / "out").exists()  # nothing ran


@pytest.fixture(scope="module")
def xvfb():
    """A virtual X display of its own (Xvfb picks a free display number and tells it on a pipe)."""
    if shutil.which("Xvfb") is None:
        pytest.skip("needs Xvfb for a virtual display: apt-get install xvfb")
    read, write = os.pipe()
    proc = subprocess.Popen(["Xvfb", "-displayfd", str(write), "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
                            pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write)
    with os.fdopen(read) as pipe:
        number = pipe.readline().strip()
    if not number:
        proc.kill()
        pytest.skip("Xvfb did not start")
    yield f":{number}"
    proc.terminate()
    proc.wait(10)


def test_view_on_a_display_that_cannot_be_opened(tmp_path, monkeypatch, xvfb):
    monkeypatch.setenv("DISPLAY", ":65000")  # no X server there
    code, err = run_cli_main(["run", str(SCENARIO), "--view", "--out", str(tmp_path / "out")])
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "--view: no display for MuJoCo's viewer: GLFW could not start" in err
    assert not (tmp_path / "out").exists()


def _run(args, env, out):
    proc = subprocess.run([sys.executable, "-m", "twin.cli", "run", str(SCENARIO), "--duration", "3", "--json",
                           "--no-record", "--no-expect", "--out", str(out), *args], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    arrays = np.load(next(Path(out).glob("*.npz")))
    return doc, {key: arrays[key] for key in arrays.files}


def test_the_viewer_opens_shows_every_tick_and_changes_nothing(tmp_path, xvfb):
    env = dict(os.environ, DISPLAY=xvfb)
    env.pop("MUJOCO_GL", None)
    viewed, viewed_arrays = _run(["--view", "--real-time-factor", "max"], env, tmp_path / "viewed")
    plain, plain_arrays = _run([], env, tmp_path / "plain")
    assert viewed["live"]["viewer"] == {"opened": True, "ticks_shown": 151}  # 3 s at 50 Hz, both ends
    assert viewed["results"] == plain["results"]
    assert viewed_arrays.keys() == plain_arrays.keys()
    for key, array in plain_arrays.items():
        if key == "meta":  # the run's description; all of it but the wall time
            meta = [{k: v for k, v in json.loads(str(a)).items() if k != "wall_s"} for a in (viewed_arrays[key], array)]
            assert meta[0] == meta[1]
        else:
            assert np.array_equal(viewed_arrays[key], array, equal_nan=True), key


# ------------------------------------------------------------------ Foxglove, through a WebSocket client
#: The table with a laser: cliffs within the first 6 s (the walker reaches an edge at 5.3 s) and scans.
TABLE_WITH_SCAN = """
name: table_scan
duration_s: 6.5
world: table
trajectory: {type: line, speed_m_s: 0.1}
controller: {rate_Hz: 50, behaviour: random_walker, random_walker: {seed: 0}, safety: {enabled: true}}
sensors: {bumpers: true, cliffs: true, wheel_drops: true, scan: {model: rplidar_a2}}
"""
TOPICS = {"/tf", "/pose", "/reduced/pose", "/reference/pose", "/paths", "/errors", "/scan", "/events"}


def _protobuf_class(channel):
    """The channel's message class from its advertised schema (a FileDescriptorSet), as the Foxglove app does."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for proto in files.file:
        pool.Add(proto)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


async def _client(url, topics):
    """Connect, wait for the topics' advertisements, subscribe to all at once, collect until the server stops."""
    import websockets

    got, channels = {}, {}
    async with websockets.connect(url, subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"],
                                  max_size=None) as ws:
        subprotocol = ws.subprotocol
        while {c["topic"] for c in channels.values()} != topics:
            doc = json.loads(await ws.recv())
            for channel in doc.get("channels", []) if doc["op"] == "advertise" else []:
                channels[channel["id"]] = channel
        ids = list(channels)
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": i, "channelId": c}
                                                                       for i, c in enumerate(ids)]}))
        with contextlib.suppress(websockets.ConnectionClosed):
            async for message in ws:
                if isinstance(message, bytes) and message[0] == 1:  # message data
                    subscription, log_time = struct.unpack_from("<IQ", message, 1)
                    got.setdefault(channels[ids[subscription]]["topic"], []).append((log_time, message[13:]))
    return subprotocol, {c["topic"]: c for c in channels.values()}, got


def test_foxglove_serves_the_run_and_changes_nothing(tmp_path):
    # foxglove.websocket, not foxglove: tests/foxglove (the decoders' npm folder) is a namespace package of that name
    pytest.importorskip("foxglove.websocket", reason="needs the foxglove extra: pip install -e '.[foxglove]'")
    pytest.importorskip("google.protobuf", reason="decodes Foxglove's protobuf messages: pip install protobuf")
    from twin.io.foxglove_live import FoxgloveLive

    path = tmp_path / "table_scan.yaml"
    path.write_text(TABLE_WITH_SCAN)
    scenario = load_scenario(path)
    server = FoxgloveLive(0, wait_for_subscriptions=len(TOPICS), message_backlog_size=100_000)
    url = server.serve()
    assert url.startswith("ws://127.0.0.1:") and not url.endswith(":0")
    out = {}
    runner = threading.Thread(target=lambda: out.update(result=run_tracking(scenario, watchers=[server])))
    runner.start()
    subprotocol, channels, got = asyncio.run(_client(url, TOPICS))
    runner.join()
    served = out["result"]
    assert subprotocol in ("foxglove.sdk.v1", "foxglove.websocket.v1")
    assert set(got) == TOPICS, set(got)
    n = served.t.size
    ns = [int(round(t * 1e9)) for t in served.t]
    for topic in ("/tf", "/pose", "/reduced/pose", "/reference/pose", "/errors"):
        assert [t for t, _ in got[topic]] == ns, topic  # every tick, stamped in simulated time
    # the live errors are the run's (e_theta: the run's is taken after theta is unwrapped)
    twin_errors = served.plants["twin"].errors
    for k in (0, n // 2, n - 1):
        doc = json.loads(got["/errors"][k][1])
        assert doc["t_s"] == served.t[k]
        for key in ("e_x_m", "e_y_m", "e_v_m_s", "e_omega_rad_s"):
            assert doc["twin"][key] == twin_errors[key][k], key
        assert doc["twin"]["e_theta_rad"] == pytest.approx(twin_errors.e_theta_rad[k], abs=1e-12)
    pose = _protobuf_class(channels["/pose"]).FromString(got["/pose"][-1][1])
    assert pose.frame_id == "world"
    assert (pose.pose.position.x, pose.pose.position.y) == tuple(served.plants["twin"].pose.array[-1, :2])
    tf = _protobuf_class(channels["/tf"]).FromString(got["/tf"][-1][1])
    assert {(f.parent_frame_id, f.child_frame_id) for f in tf.transforms} >= {("world", "base_footprint"),
                                                                               ("base_footprint", "base_link")}
    scan_class, geometry = _protobuf_class(channels["/scan"]), served.plants["twin"].sensors["scan"].info
    scans = [scan_class.FromString(payload) for _, payload in got["/scan"]]
    assert len(scans) == np.unique(served.plants["twin"].sensors["scan"].signals.stamp_s).size
    assert all(len(s.ranges) == geometry.rays and s.frame_id == geometry.frame for s in scans)
    log_class = _protobuf_class(channels["/events"])
    texts = [log_class.FromString(payload).message for _, payload in got["/events"]]
    assert texts and texts[0].startswith("cliffs: ") and texts[0].endswith(" cliff")
    paths = _protobuf_class(channels["/paths"]).FromString(got["/paths"][-1][1])
    assert {e.id for e in paths.entities} == {"twin_path", "reduced_path"}  # a walker tracks no reference
    assert server.messages == sum(len(v) for v in got.values())  # the client got every message logged
    same_run(served, run_tracking(scenario))


def test_foxglove_on_a_port_in_use_is_one_line_before_the_run(tmp_path):
    pytest.importorskip("foxglove.websocket", reason="needs the foxglove extra: pip install -e '.[foxglove]'")
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        code, err = run_cli_main(["run", str(SCENARIO), "--foxglove", str(port), "--out", str(tmp_path / "out")])
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert f"--foxglove: cannot serve on 127.0.0.1:{port}" in err
    assert not (tmp_path / "out").exists()


def test_the_cli_states_the_foxglove_port():
    from twin.io.foxglove_live import DEFAULT_PORT

    assert cli.FOXGLOVE_PORT == DEFAULT_PORT
