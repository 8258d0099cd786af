"""The twin on a live ROS 1 master: Debian's rostopic and rosbag drive and record it, the controller node tracks.

These run only where rospy imports (Debian's /usr/bin/python3 with python3-rospy; README, "ROS 1"); CI
installs it and runs them from a `/usr/bin/python3 -m venv --system-site-packages` venv. Each test starts
its own `rosmaster --core` on a free port of 127.0.0.1 and stops it by its own pid.
"""

import json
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
    out, _ = proc.communicate(timeout=10)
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
    assert report["ticks"] == 1000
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
