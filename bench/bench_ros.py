"""The twin on a live ROS 1 master: command-to-odometry latency, the fastest simulated time with the
controller node in the loop, and the base node's CPU at real time.

Run from the ROS venv (README, "ROS 1"):  python bench/bench_ros.py [--trials 30]

- latency: a rospy node waits until /odom has read rest for ten messages in a row, publishes 0.3 m/s once,
  and times (wall clock) the first /odom whose linear velocity exceeds 10 mm/s (above the encoders' one-tick
  blip at rest, 4.3 mm/s, which an earlier version's 1 mm/s timed); median and 95th percentile over the trials.
- real-time factor: `twin ros base --sim-time --real-time-factor F` with `twin ros controller` on
  paper_circle for 30 simulated seconds, for rising F; the achieved factor is the base's simulated time over
  its wall time, with its overrun count and the controller's settled error.
- CPU: `twin ros base` at real time for 20 s, user+system CPU seconds over wall seconds, from /proc.
"""

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "paper_circle.yaml"

PROBE = """
import sys, time, rospy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
state = {"v": None, "t": None, "rest": 0}
def on_odom(m):
    state["v"] = m.twist.twist.linear.x
    state["t"] = time.monotonic()
    state["rest"] = state["rest"] + 1 if abs(state["v"]) < 0.005 else 0
rospy.init_node("latency_probe")
pub = rospy.Publisher("/mobile_base/commands/velocity", Twist, queue_size=1)
rospy.Subscriber("/odom", Odometry, on_odom, queue_size=1)
rospy.sleep(1.5)
out = []
for k in range(int(sys.argv[1])):
    pub.publish(Twist())
    state["rest"] = 0
    while state["rest"] < 10:  # ten packets in a row at rest: the encoders blip one tick (4.3 mm/s) at rest
        pub.publish(Twist()); time.sleep(0.02)
    time.sleep(0.013 * (k % 7))  # spread the command's phase over the 20 ms tick
    msg = Twist(); msg.linear.x = 0.3
    t0 = time.monotonic(); pub.publish(msg)
    while not (state["v"] is not None and state["v"] > 0.01 and state["t"] > t0):
        time.sleep(0.0005)
    out.append(state["t"] - t0)
    pub.publish(Twist())
print(" ".join(f"{x:.6f}" for x in out))
"""


def _master():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_IP="127.0.0.1", ROS_HOME="/tmp/ros-home")
    proc = subprocess.Popen(["rosmaster", "--core", "-p", str(port)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    for _ in range(200):
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                break
        time.sleep(0.05)
    return env, proc


def _twin(*args, env):
    return subprocess.Popen([sys.executable, "-m", "twin.cli", *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _stop(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=60)
    return out


def latency(env, trials: int) -> np.ndarray:
    base = _twin("ros", "base", env=env)
    try:
        time.sleep(2.0)
        out = subprocess.run([sys.executable, "-c", PROBE, str(trials)], env=env, capture_output=True, text=True,
                             timeout=30 + 3 * trials, check=True).stdout
    finally:
        _stop(base)
    return np.array([float(x) for x in out.split()])


def rtf(env, factor: float) -> dict:
    base = _twin("ros", "base", "--scenario", str(SCENARIO), "--sim-time", "--real-time-factor", str(factor), env=env)
    time.sleep(1.5)
    ctrl = subprocess.run([sys.executable, "-m", "twin.cli", "ros", "controller", str(SCENARIO), "--duration", "30",
                           "--json"], env=env, capture_output=True, text=True, timeout=300)
    report = json.loads(_stop(base).splitlines()[-1])
    settled = None
    if ctrl.returncode == 0:
        settled = json.loads(ctrl.stdout)["results"]["twin"]["settled"]["max_position_error_m"]
    return {"asked": factor, "achieved": report["simulated_s"] / report["wall_s"],
            "overruns": report["overruns"], "ticks": report["ticks"], "controller_rc": ctrl.returncode,
            "settled_max_position_error_m": settled}


def cpu(env, seconds: float = 20.0) -> float:
    base = _twin("ros", "base", "--duration", str(seconds), env=env)
    tick = os.sysconf("SC_CLK_TCK")
    time.sleep(3.0)  # past the imports and the model's compile

    def used():
        fields = Path(f"/proc/{base.pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / tick

    c0, w0 = used(), time.monotonic()
    time.sleep(seconds - 6.0)
    c1, w1 = used(), time.monotonic()
    _stop(base)
    return (c1 - c0) / (w1 - w0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--latency-only", action="store_true")
    args = ap.parse_args()
    env, master = _master()
    try:
        lat = latency(env, args.trials) * 1e3
        print(f"command-to-odometry latency over {lat.size} commands: median {np.median(lat):.1f} ms, "
              f"p95 {np.percentile(lat, 95):.1f} ms, min {lat.min():.1f} ms, max {lat.max():.1f} ms")
        if args.latency_only:
            return
        for factor in (1.0, 5.0, 10.0, 20.0, 50.0):
            r = rtf(env, factor)
            print(f"real-time factor asked {r['asked']:5.1f}: achieved {r['achieved']:5.2f}, overruns "
                  f"{r['overruns']}/{r['ticks']}, controller rc {r['controller_rc']}, settled max position "
                  f"error {r['settled_max_position_error_m']}")
        print(f"base node CPU at real time: {100 * cpu(env):.1f} % of one core")
    finally:
        master.send_signal(signal.SIGINT)
        master.wait(timeout=10)


if __name__ == "__main__":
    main()
