"""The twin on a live ROS 1 master: Debian's rostopic and rosbag drive and record it, the controller node tracks.

These run only where rospy imports (Debian's /usr/bin/python3 with python3-rospy; README, "ROS 1"); CI
installs it and runs them from a `/usr/bin/python3 -m venv --system-site-packages` venv. Each test starts
its own `rosmaster --core` on a free port of 127.0.0.1 and stops it by its own pid.
"""

import io
import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from twin.ros.runtime import INSTALL

try:
    import rospy  # noqa: F401
except ImportError:
    pytest.skip(f"rospy is not importable: {INSTALL}; CI does", allow_module_level=True)

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "paper_circle.yaml"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture()
def master():
    port = _free_port()
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_IP="127.0.0.1", ROS_HOME="/tmp/ros-home")
    proc = subprocess.Popen(["rosmaster", "--core", "-p", str(port)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                break
        time.sleep(0.05)
    yield env, proc
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()


def _twin(*args, env, **kw):
    return subprocess.Popen([sys.executable, "-m", "twin.cli", *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def _wait_for_topic(env, topic: str, timeout_s: float = 30.0) -> None:
    """Until some node publishes ``topic`` (a hang guard, not a speed requirement)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        listed = subprocess.run(["rostopic", "list"], env=env, capture_output=True, text=True, timeout=30).stdout
        if topic in listed.split():
            return
        time.sleep(0.2)
    raise AssertionError(f"{topic} never appeared")


def _odom_v(env, count=20) -> np.ndarray:
    out = subprocess.run(["rostopic", "echo", "-p", "-n", str(count), "/odom/twist/twist/linear/x"], env=env,
                         capture_output=True, text=True, timeout=30).stdout
    return np.array([float(line.split(",")[1]) for line in out.splitlines()[1:] if line])


def test_rostopic_pub_drives_the_twin_at_50_hz(master, nominal_model):
    """Debian's rostopic publishes 0.2 m/s at 10 Hz: the median /odom speed is 0.2/delta3 within 2 %
    (measured -1.1 %: the encoder's velocity comes in steps of one tick per 20 ms period, 2.1 % of 0.2 m/s),
    and `rostopic hz` reads 50 Hz within 2 % (measured 0.002 %)."""
    env, _ = master
    base = _twin("ros", "base", "--duration", "60", env=env)  # stopped below, once measured
    pub = subprocess.Popen(["rostopic", "pub", "-r", "10", "/mobile_base/commands/velocity", "geometry_msgs/Twist",
                            "{linear: {x: 0.2}}"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    expected = 0.2 / nominal_model.delta.delta3
    try:
        # Until the base is up and the robot moves (on a loaded machine the base's start took over 4 s and the
        # samples were of a robot at rest), then 1.5 s more, eight time constants, before the samples.
        _wait_for_topic(env, "/odom")
        deadline = time.monotonic() + 60.0  # a hang guard, not a speed requirement
        while np.max(_odom_v(env, count=5)) < 0.5 * expected:
            assert time.monotonic() < deadline, "the robot never moved"
        time.sleep(1.5)
        v = _odom_v(env)
        rate = _rate(env, "/odom")
    finally:
        pub.terminate()
        pub.wait()
        base.send_signal(signal.SIGINT)
    out, err = base.communicate(timeout=30)
    assert base.returncode == 0, err
    assert np.median(v) == pytest.approx(expected, rel=0.02), v.tolist()
    assert rate == pytest.approx(50.0, rel=0.02)
    report = json.loads(out.splitlines()[-1])
    assert report["commands_received"] > 20


def _rate(env, topic) -> float:
    proc = subprocess.Popen(["rostopic", "hz", "-w", "100", topic], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    time.sleep(3.5)
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)  # a hang guard
    rates = [float(r) for r in re.findall(r"average rate: ([0-9.]+)", out)]
    assert rates, out
    return rates[-1]


def test_the_controller_node_tracks_the_circle_over_the_master(master, tmp_path):
    """The base in simulated time at 2x real time and the controller node on paper_circle, 60 s: the settled
    errors stay within twice the in-process run's (docs/ros.md gives the measured gap and its cause). At 5x
    the controller node kept up on 2026-12-14's runs and not on 2026-12-15's (9.7 to 15.6 mm, its commands a
    tick late): the factor with nodes in the loop depends on the machine's day, so the test leaves a margin."""
    from twin.io.scenario import load_scenario
    from twin.studies.tracking import run_tracking

    env, _ = master
    base = _twin("ros", "base", "--scenario", str(SCENARIO), "--sim-time", "--real-time-factor", "2", env=env)
    time.sleep(1.5)
    ctrl = subprocess.run([sys.executable, "-m", "twin.cli", "ros", "controller", str(SCENARIO), "--duration", "60",
                           "--json"], env=env, capture_output=True, text=True, timeout=180)
    base.send_signal(signal.SIGINT)
    base_out, base_err = base.communicate(timeout=30)
    assert ctrl.returncode == 0, ctrl.stderr
    doc = json.loads(ctrl.stdout)
    assert doc["measured_against"] == "twin"
    over_ros = doc["results"]["twin"]["settled"]
    local = run_tracking(load_scenario(SCENARIO), duration_s=60.0, record_bodies=False).plants["twin"].metrics.settled
    assert over_ros["max_position_error_m"] <= 2.0 * max(local.max_position_error_m, 1e-3)
    assert over_ros["max_abs"]["e_theta_rad"] <= 2.0 * max(local.max_abs.e_theta_rad, 1e-3)
    assert json.loads(base_out.splitlines()[-1])["error"] is None, base_err


EXCITER = """
import sys, rospy
from geometry_msgs.msg import Twist
from twin.reduced.excitation import ExcitationSpec, generate
t, v, w = generate(ExcitationSpec(kind="multisine", duration_s=float(sys.argv[1]), seed=4))
rospy.init_node("exciter")
pub = rospy.Publisher("/mobile_base/commands/velocity", Twist, queue_size=10)
rospy.sleep(1.0)
rate = rospy.Rate(50)
for k in range(t.size):
    msg = Twist(); msg.linear.x = float(v[k]); msg.angular.z = float(w[k]); pub.publish(msg); rate.sleep()
"""


def test_a_rosbag_recorded_session_gives_back_the_twins_delta(master, tmp_path, nominal_model):
    """Debian's `rosbag record` records the base driven by a multisine: `twin identify --data` recovers the
    analytic delta within 2 % (measured 0.58 % on delta1/delta2, under 0.01 % on delta3/delta4) and a dead
    time for the ROS path within the transport's command-to-odometry latency (measured 1.5 ms on an idle
    machine; the transport's p95 is 38 ms, docs/ros.md, and a loaded machine's delays reach it)."""
    env, _ = master
    bag = tmp_path / "session.bag"
    base = _twin("ros", "base", "--duration", "40", env=env)
    record = subprocess.Popen(["rosbag", "record", "-O", str(bag), "/mobile_base/commands/velocity", "/odom"], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    subprocess.run([sys.executable, "-c", EXCITER, "30"], env=env, check=True, timeout=60)
    record.send_signal(signal.SIGINT)
    record.wait(timeout=20)
    base.send_signal(signal.SIGINT)
    base.communicate(timeout=30)
    proc = subprocess.run([sys.executable, "-m", "twin.cli", "identify", "--data", str(bag), "--json", "--no-record",
                           "--save", str(tmp_path / "d.yaml")], env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    np.testing.assert_allclose([doc["mean"][k] for k in ("delta1", "delta2", "delta3", "delta4")],
                               nominal_model.delta.as_array(), rtol=0.02)
    assert 0.0 <= doc["dead_time_s"]["v"] <= 0.04 and 0.0 <= doc["dead_time_s"]["omega"] <= 0.04
    assert doc["data"]["time_source"] == {"commands": "receive", "odometry": "header"}


def test_sim_time_runs_faster_than_real_time(master):
    """--sim-time at a real-time factor of 5: 20 s of simulated time are all simulated, faster than real time
    (measured 4.0 to 4.6 s of wall time), and the base counts the ticks it could not keep up with (1 to 10 %,
    by the machine's load) instead of absorbing them."""
    env, _ = master
    base = _twin("ros", "base", "--sim-time", "--real-time-factor", "5", "--duration", "20", env=env)
    out, err = base.communicate(timeout=60)
    assert base.returncode == 0, err
    report = json.loads(out.splitlines()[-1])
    assert report["simulated_s"] == pytest.approx(20.0)
    assert report["ticks"] == 1001  # the state at t = 0, then one per 20 ms period
    assert report["wall_s"] < report["simulated_s"]
    assert 0 <= report["overruns"] < report["ticks"]


def test_the_master_disappearing_ends_the_base_and_the_recording_is_complete(master, tmp_path):
    from twin.io.viewer import check_recording

    env, proc = master
    rrd = tmp_path / "session.rrd"
    base = _twin("ros", "base", "--record", str(rrd), env=env)
    _wait_for_topic(env, "/odom")  # the master must go while the base runs, not before it has started
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        # rosmaster's process outlived SIGINT by more than 10 s once on a loaded CI machine (why, its code does
        # not say): the test is of the master going away, which a kill does as well
        proc.kill()
        proc.wait(timeout=10)
    out, err = base.communicate(timeout=30)
    assert base.returncode == 1
    assert "stopped answering" in err and "ROS_MASTER_URI" in err
    assert check_recording(rrd) == rrd


def test_no_master_is_one_line_naming_ros_master_uri():
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{_free_port()}", ROS_IP="127.0.0.1")
    tic = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "twin.cli", "ros", "base"], env=env, capture_output=True, text=True,
                          timeout=30)
    assert time.monotonic() - tic < 15
    assert proc.returncode == 2
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "ROS_MASTER_URI" in lines[0], proc.stderr


# ------------------------------------------------------------------ the Kobuki's messages (kobuki_msgs)
def test_the_kobuki_classes_genpy_makes_have_rosbags_md5_and_the_packages_text():
    """genpy builds each kobuki_msgs class from the definition the bags store (the package's .msg text and its
    dependencies): its md5 equals rosbags' for the registered type, and the published sum (README)."""
    from twin.io import bags, kobuki_msgs
    from twin.ros import messages

    readme = (ROOT / "twin" / "io" / "msg" / "README.md").read_text()
    for name in kobuki_msgs.MESSAGES:
        cls = messages.kobuki_class(name)
        text, md5 = bags.message_definition(kobuki_msgs.msgtype(name, True), True)
        assert cls._type == f"kobuki_msgs/{name}" and cls._md5sum == md5
        assert f"{name} `{md5}`" in readme
        assert cls._full_text.startswith(kobuki_msgs.msg_text(name, True).rstrip("\n"))


def test_readings_become_the_kobukis_messages():
    """The pure functions readings -> messages of the live base: an event per changed switch (left, centre,
    right), the core state's bitmasks and arrays, a LaserScan only for a new scan."""
    from twin.robot.build import load_twin
    from twin.robot.sensors.base import BumperReading, CliffReading, ScanGeometry, ScanReading, WheelDropReading
    from twin.ros import messages

    first = messages.switch_events(BumperReading(0.0, 0.0, 1.0), None)  # the driver starts with all released
    assert [(m.bumper, m.state) for m in first] == [(2, 1)]
    change = messages.switch_events(BumperReading(0.0, 1.0, 0.0), BumperReading(1.0, 0.0, 0.0))
    assert [(m.bumper, m.state) for m in change] == [(0, 0), (1, 1)]
    assert messages.switch_events(BumperReading(1.0, 0.0, 0.0), BumperReading(1.0, 0.0, 0.0)) == []
    cliff = messages.switch_events(CliffReading(0.0, 0.0, 1.0, 100.0, 200.0, 300.4), None)
    assert [(m.sensor, m.state, m.bottom) for m in cliff] == [(2, 1, 300)]
    drop = messages.switch_events(WheelDropReading(1.0, 1.0), WheelDropReading(0.0, 1.0))
    assert [(m.wheel, m.state) for m in drop] == [(0, 1)]

    drive = load_twin().drive
    core = messages.sensor_state([BumperReading(1.0, 0.0, 1.0), CliffReading(0.0, 1.0, 0.0, 11.0, 22.0, 33.0)],
                                 70.0, (2 * math.pi, -drive.rad_per_tick / 2), (drive.battery_V / 2, 0.0),
                                 (0.0, 0.0), drive, rospy.Time(3))
    assert (core.bumper, core.cliff, core.wheel_drop, core.time_stamp) == (5, 2, 0, 70000 % 65536)
    assert (core.left_encoder, core.right_encoder) == (math.floor(2 * math.pi / drive.rad_per_tick), 65535)
    assert (core.left_pwm, core.right_pwm, core.battery) == (50, 0, round(10 * drive.battery_V))
    assert list(core.bottom) == [33, 22, 11] and list(core.current) == [0, 0] and list(core.analog_input) == [0] * 4
    buffer = io.BytesIO()
    core.serialize(buffer)  # the genpy class writes it (uint8, uint16, int8 ranges hold)

    geometry = ScanGeometry("laser", -1.0, 0.5, 5, 0.1, 4.0, 0.1, 0.02)
    scan = ScanReading(1.95, np.array([1.0, np.inf, 2.0, 3.0, 0.5]))
    (msg,) = messages.sensor_messages(scan, None, rospy.Time(2), "odom", "base_footprint", info=geometry, time_s=2.0)
    assert msg.header.frame_id == "laser" and msg.header.stamp == rospy.Time(1.95)
    assert msg.angle_max == pytest.approx(1.0) and math.isinf(msg.ranges[1])
    again = messages.sensor_messages(scan, scan, rospy.Time(2.02), "odom", "base_footprint", info=geometry,
                                     time_s=2.02)
    assert again == []  # the same scan, still the latest at the next packet


def test_debians_rosbag_decodes_the_kobuki_messages_from_the_bags_definitions(tmp_path, nominal_model):
    """Debian's rosbag builds each connection's class from the definition stored in the bag (genpy, as
    `rosbag play` and `rostopic echo -b` do): every kobuki topic decodes, its md5 is genpy's of that text, and
    the events are those written."""
    import genpy.dynamic
    import rosbag
    from test_bags_sensors import EXPECTED, N, _write

    path = _write(tmp_path / "sensors.bag", nominal_model.drive)
    with rosbag.Bag(str(path)) as bag:
        info = bag.get_type_and_topic_info().topics
        got = {topic: [] for topic in info}
        for topic, msg, _ in bag.read_messages():
            got[topic].append(msg)
        connections = list(bag._connections.values())
    for conn in connections:
        built = genpy.dynamic.generate_dynamic(conn.datatype, conn.msg_def)[conn.datatype]
        assert built._md5sum == conn.md5sum, conn.topic
    assert info["/mobile_base/events/bumper"].msg_type == "kobuki_msgs/BumperEvent"
    assert info["/mobile_base/sensors/core"].msg_type == "kobuki_msgs/SensorState"
    assert [(m.bumper, m.state) for m in got["/mobile_base/events/bumper"]] == [
        (b, s) for _, b, s in EXPECTED["/mobile_base/events/bumper"]]
    assert [m.bottom for m in got["/mobile_base/events/cliff"]] == [970, 959, 2090]
    assert len(got["/mobile_base/sensors/core"]) == N and got["/mobile_base/sensors/core"][12].bumper == 5
    assert got["/scan"][0].header.frame_id == "laser_link" and len(got["/scan"][0].ranges) == 360
    assert {c.topic: c.header.get("latching") for c in connections}["/tf_static"] == b"1"
    info = subprocess.run(["rosbag", "info", str(path)], capture_output=True, text=True)
    assert info.returncode == 0 and "kobuki_msgs/SensorState    [430a4bfd78449c8740bfef32b26613a6]" in info.stdout


#: A base whose twin carries fake switches and a fake scan (the real sensors are twin/robot/sensors'; these only
#: exercise the node): the left bumper pressed for the second half of every second, a 10 Hz scan of 36 rays.
BASE_WITH_SENSORS = """
import json, sys
import numpy as np
from twin.robot import sensors
from twin.robot.build import load_twin
from twin.robot.sensors.base import BumperReading, ScanGeometry, ScanReading
from twin.robot.sim import build_twin
from twin.robot.steps import rate_steps
from twin.ros.base import BaseNode

class Bumpers:
    name, topic, reading, delay_steps = "bumpers", "/mobile_base/events/bumper", BumperReading, 0
    def __init__(self, period): self.period_steps, self._r = period, BumperReading(0.0, 0.0, 0.0)
    def reset(self, physics, pose): self._r = BumperReading(0.0, 0.0, 0.0)
    def sample(self, physics, time_s): self._r = BumperReading(float(time_s % 1.0 >= 0.5), 0.0, 0.0)
    def read(self): return self._r

class Scan:
    name, topic, reading, delay_steps = "scan", "/scan", ScanReading, 0
    info = ScanGeometry("top_plate", -np.pi, np.pi / 18, 36, 0.15, 6.0, 0.1, 0.1 / 36)
    def __init__(self, period): self.period_steps, self._r = period, ScanReading(0.0, np.full(36, np.inf))
    def reset(self, physics, pose): self._r = ScanReading(0.0, np.full(36, np.inf))
    def sample(self, physics, time_s): self._r = ScanReading(time_s, np.r_[np.inf, np.linspace(1.0, 5.0, 35)])
    def read(self): return self._r

def steps(ctx, rate):
    return rate_steps(rate, ctx.physics.model.timestep_s, "rate")

sensors.SENSORS += [lambda ctx: Bumpers(steps(ctx, ctx.physics.model.drive.odometry_rate_Hz)),
                    lambda ctx: Scan(steps(ctx, 10.0))]
print(json.dumps(BaseNode(build_twin(load_twin()), duration_s=float(sys.argv[1])).run().as_dict()), flush=True)
"""

#: A subscriber that knows no kobuki type: it takes each message raw (rospy.AnyMsg) and builds its class from
#: the definition the publisher sent in the connection header, as rostopic and rosbag do.
LISTENER = """
import json, threading, time, traceback
import genpy.dynamic, rospy
topics = ["/mobile_base/events/bumper", "/mobile_base/sensors/core", "/scan", "/tf_static"]
got = {t: [] for t in topics}
errors = []
# rospy runs each connection's callbacks on its own thread, and genpy.dynamic is not thread-safe (two topics'
# classes generated at once can import each other's half-written struct helpers): one class per type, under a lock
built, lock = {}, threading.Lock()
def keep(topic):
    def cb(msg):
        try:
            h = msg._connection_header
            with lock:
                if h["type"] not in built:
                    built[h["type"]] = genpy.dynamic.generate_dynamic(h["type"], h["message_definition"])[h["type"]]
            cls = built[h["type"]]
            got[topic].append((h["type"], h["md5sum"], h.get("latching"), cls()._md5sum, cls().deserialize(msg._buff)))
        except Exception:  # a lost message says why (the latched /tf_static comes once)
            errors.append(topic + ": " + traceback.format_exc())
    return cb
rospy.init_node("listener", anonymous=True)
for t in topics:
    rospy.Subscriber(t, rospy.AnyMsg, keep(t))
def enough():
    # Each topic comes on its own connection: the bumper's press and release can arrive before the core states of
    # the same half second, so the wait is for what the checks below read on every topic, not for the first two
    bits = {m.bumper for *_, m in got["/mobile_base/sensors/core"]}
    return len(got["/mobile_base/events/bumper"]) >= 2 and all(got.values()) and {0, 4} <= bits
start = time.monotonic()
while time.monotonic() < start + 30 and not enough():  # a hang guard, not a speed requirement
    time.sleep(0.05)
def first(topic):
    kind, md5, latching, built_md5, msg = got[topic][0]
    return {"type": kind, "md5": md5, "built_md5": built_md5, "latching": latching}
bump = [(m.bumper, m.state) for *_, m in got["/mobile_base/events/bumper"]]
core = [m for *_, m in got["/mobile_base/sensors/core"]]
scan = got["/scan"][0][-1] if got["/scan"] else None
tf = got["/tf_static"][0][-1] if got["/tf_static"] else None
print(json.dumps({"first": {t: first(t) for t in topics if got[t]}, "bumper": bump,
                  "waited_s": round(time.monotonic() - start, 2), "errors": errors,
                  "core_bumper": sorted({m.bumper for m in core}), "core_battery": core[0].battery if core else None,
                  "core_encoders": [m.left_encoder for m in core[:2]], "core_stamps": [m.time_stamp for m in core[:3]],
                  "scan": None if scan is None else [scan.header.frame_id, len(scan.ranges), repr(scan.ranges[0])],
                  "tf_static": None if tf is None else [[t.header.frame_id, t.child_frame_id] for t in tf.transforms]}))
"""


def test_the_base_publishes_the_kobukis_events_core_state_scan_and_tf_static(master, tmp_path):
    """A base whose twin carries (fake) bumpers and a scan, and a rospy subscriber that knows no kobuki type: it
    receives BumperEvents pressed and released, SensorState with the left bumper's bit, a LaserScan in a frame
    of /tf_static, and /tf_static latched (subscribed after it was sent); every class built from the
    definition on the wire has the md5 the publisher announced."""
    env, _ = master
    base = subprocess.Popen([sys.executable, "-c", BASE_WITH_SENSORS, "60"], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        _wait_for_topic(env, "/mobile_base/sensors/core")
        time.sleep(0.5)  # /tf_static was published at the start: the listener comes late, on purpose
        listener = subprocess.run([sys.executable, "-c", LISTENER], env=env, capture_output=True, text=True,
                                  timeout=90)
    finally:
        base.send_signal(signal.SIGINT)
    out, err = base.communicate(timeout=30)
    assert listener.returncode == 0, listener.stderr
    assert base.returncode == 0 and json.loads(out.splitlines()[-1])["error"] is None, err
    doc = json.loads(listener.stdout.splitlines()[-1])
    assert not doc["errors"], doc["errors"]
    first = doc["first"]
    assert set(first) == {"/mobile_base/events/bumper", "/mobile_base/sensors/core", "/scan", "/tf_static"}, doc
    assert first["/mobile_base/events/bumper"]["type"] == "kobuki_msgs/BumperEvent"
    assert first["/mobile_base/events/bumper"]["md5"] == "ffe360cd50f14f9251d9844083e72ac5"
    assert first["/mobile_base/sensors/core"]["md5"] == "430a4bfd78449c8740bfef32b26613a6"
    assert all(f["md5"] == f["built_md5"] for f in first.values())
    assert first["/tf_static"]["latching"] == "1"
    assert {(0, 1), (0, 0)} <= set(map(tuple, doc["bumper"]))  # the left bumper pressed and released
    assert 4 in doc["core_bumper"] and 0 in doc["core_bumper"]  # BUMPER_LEFT, as the bitmask
    assert doc["core_battery"] > 100 and doc["core_stamps"][1] - doc["core_stamps"][0] == 20  # ms at 50 Hz
    assert doc["scan"] == ["top_plate", 36, "inf"]
    assert ["base_footprint", "base_link"] in doc["tf_static"] and ["base_link", "top_plate"] in doc["tf_static"]


def test_the_lockstepped_controller_equals_the_in_process_run_on_a_loaded_machine(master):
    """paper_circle over the master, base and controller lock-stepped, with a process spinning on each core
    beside them: the tracking errors are the in-process run's (measured: equal to 1e-18 m, the heading's round
    trip through a quaternion; bound 1e-12 m), and no tick waited out its timeout."""
    env, _ = master
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        base = _twin("ros", "base", "--lockstep", "--scenario", str(SCENARIO), env=env)
        ctrl = subprocess.run([sys.executable, "-m", "twin.cli", "ros", "controller", str(SCENARIO), "--lockstep",
                               "--duration", "20", "--json"], env=env, capture_output=True, text=True, timeout=300)
    finally:
        for hog in hogs:
            hog.kill()
    base.send_signal(signal.SIGINT)
    base_out, base_err = base.communicate(timeout=30)
    assert ctrl.returncode == 0, ctrl.stderr
    report = json.loads(base_out.splitlines()[-1])
    # none while the controller ran (one when it left, the base waiting out its timeout for the last answer)
    assert all(t > 20.0 for t in report["lockstep_timeouts_at_s"]) and report["error"] is None, base_err
    local = subprocess.run([sys.executable, "-m", "twin.cli", "run", str(SCENARIO), "--duration", "20", "--json",
                            "--no-expect", "--out", "/tmp/twin-ros1-local"], capture_output=True, text=True,
                           timeout=300)
    assert json.loads(ctrl.stdout)["ground_truth_paired"] == 1.0  # every tick measured against its own instant
    over_ros, in_process = json.loads(ctrl.stdout)["results"]["twin"], json.loads(local.stdout)["results"]["twin"]
    for key in ("max_position_error_m", "mean_position_error_m"):
        assert abs(over_ros[key] - in_process[key]) < 1e-12, key
    assert abs(over_ros["settled"]["max_position_error_m"] - in_process["settled"]["max_position_error_m"]) < 1e-12


CONTROL = """
import json, sys, time, rospy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from std_msgs.msg import Empty
from std_srvs.srv import Empty as EmptyService
from twin.ros.base import step_service_class
rospy.init_node("control_test")
odom, truth = [], []
rospy.Subscriber("/odom", Odometry, lambda m: odom.append((m.header.stamp.to_sec(), m.pose.pose.position.x)))
rospy.Subscriber("/ground_truth", Odometry, lambda m: truth.append((m.header.stamp.to_sec(), m.pose.pose.position.x)))
for name in ("step", "pause_physics", "unpause_physics", "reset_simulation"):
    rospy.wait_for_service("/mobile_base/" + name, timeout=60)
step = rospy.ServiceProxy("/mobile_base/step", step_service_class())
pause, resume, reset = (rospy.ServiceProxy("/mobile_base/" + n, EmptyService)
                        for n in ("pause_physics", "unpause_physics", "reset_simulation"))
cmd = rospy.Publisher("/mobile_base/commands/velocity", Twist, queue_size=10)
zero = rospy.Publisher("/mobile_base/commands/reset_odometry", Empty, queue_size=1)
time.sleep(1.0)
out = {"paused": [t for t, _ in odom]}
reply = step(25)
time.sleep(0.3)
out["step"] = [reply.success, reply.time_s, [t for t, _ in odom]]
out["step_running"] = None
resume()
msg = Twist(); msg.linear.x = 0.2
while not truth or truth[-1][1] < 0.05:
    cmd.publish(msg); time.sleep(0.05)
out["step_running"] = step(5).success
pause()
time.sleep(0.3)
zero.publish(Empty())
time.sleep(0.5)
n = len(odom)
step(10)
time.sleep(0.3)
out["after_zero"] = [odom[n:], truth[-1]]
n = len(odom)
reset()
time.sleep(0.3)
out["after_reset"] = [odom[n:], truth[-1]]
print(json.dumps(out))
"""


def test_pause_step_reset_and_reset_odometry_over_the_master(master):
    env, _ = master
    base = _twin("ros", "base", "--sim-time", "--real-time-factor", "4", "--paused", env=env)
    try:
        proc = subprocess.run([sys.executable, "-c", CONTROL], env=env, capture_output=True, text=True, timeout=120)
    finally:
        base.send_signal(signal.SIGINT)
    base_out, base_err = base.communicate(timeout=30)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.splitlines()[-1])
    assert all(t == 0.0 for t in out["paused"])  # paused: at most the state at t = 0
    success, time_s, stamps = out["step"]
    assert success and time_s == pytest.approx(25 * 0.002, abs=1e-12)
    assert [t for t in stamps if t > 0] == pytest.approx([0.02, 0.04], abs=1e-9)
    assert out["step_running"] is False  # a step is refused while running
    after, where = out["after_zero"]
    assert len(after) == 1 and abs(after[0][1]) < 0.2 * 0.02 * 1.5 and where[1] > 0.05
    restarted, home = out["after_reset"]
    assert restarted[0][0] == 0.0 and home[0] == 0.0 and abs(home[1]) < 1e-6
    assert json.loads(base_out.splitlines()[-1])["resets"] == 1, base_err
