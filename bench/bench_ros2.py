"""The twin on ROS 2 over DDS: command-to-odometry latency, and the fastest simulated time with the
controller node in the loop, free-running and lock-stepped (with ROS 1's lock-step beside it when rospy is
importable). The ROS 1 figures it compares with are bench/bench_ros.py's (docs/ros.md).

Run:  python bench/bench_ros2.py [--trials 30]      (the ros2 extra: pip install -e '.[ros2]')

- latency: a DDS node waits until odom has read rest for REST_MESSAGES messages in a row, publishes 0.3 m/s
  once on commands/velocity, and times (wall clock) the first odom whose linear velocity exceeds MOVED_M_S;
  median and 95th percentile over the trials. At rest the encoders' odometry blips to one tick per packet,
  4.3 mm/s: a threshold below that (an earlier version's 1 mm/s) timed blips, not the command.
- real-time factor: `twin ros2 base --sim-time --real-time-factor F` with `twin ros2 controller` on paper_circle
  for 30 simulated seconds, for rising F; then `--lockstep` (no pacing: as fast as the two nodes go). The
  achieved factor is the base's simulated time over its wall time; the overruns, the lock-step timeouts and
  the controller's settled error beside it.
"""

import argparse
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))
from bench_ros import _stop  # noqa: E402 - the same way of ending a node

SCENARIO = ROOT / "scenarios" / "paper_circle.yaml"
DOMAIN = 77
#: Above one encoder tick per 20 ms packet (2578.33 ticks a turn of a 35 mm wheel: 4.3 mm/s), below the command.
MOVED_M_S = 0.01
REST_M_S = 0.005
REST_MESSAGES = 10


def _twin(*args):
    return subprocess.Popen([sys.executable, "-m", "twin.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def latency(trials: int) -> np.ndarray:
    from twin.ros import fill
    from twin.ros2 import dds
    from twin.ros2.messages import Ros2Kit

    base = _twin("ros2", "base", "--domain-id", str(DOMAIN))
    node = dds.Node("latency_probe", dds.GraphOptions(DOMAIN))
    kit = Ros2Kit()
    state = {"v": None, "t": 0.0, "rest": 0}

    def on_odom(msg):
        v = msg.twist.twist.linear.x
        state["v"], state["t"] = v, time.monotonic()
        state["rest"] = state["rest"] + 1 if abs(v) < REST_M_S else 0

    pub = node.publisher("commands/velocity", fill.TWIST)
    node.subscription("odom", fill.ODOMETRY, on_odom)
    out = []
    try:
        while state["v"] is None or not pub.get_matched_subscriptions():
            time.sleep(0.05)
        for k in range(trials):
            state["rest"] = 0
            while state["rest"] < REST_MESSAGES:
                pub.write(fill.twist(kit, 0.0, 0.0))
                time.sleep(0.02)
            time.sleep(0.013 * (k % 7))  # spread the command's phase over the 20 ms tick
            t0 = time.monotonic()
            pub.write(fill.twist(kit, 0.3, 0.0))
            while not (state["v"] > MOVED_M_S and state["t"] > t0):
                time.sleep(0.0005)
            out.append(state["t"] - t0)
            pub.write(fill.twist(kit, 0.0, 0.0))
    finally:
        node.close()
        _stop(base)
    return np.array(out)


def rtf(ros: str, factor: float | None) -> dict:
    domain = [] if ros == "ros" else ["--domain-id", str(DOMAIN)]
    pace = ["--lockstep"] if factor is None else ["--sim-time", "--real-time-factor", str(factor)]
    base = _twin(ros, "base", "--scenario", str(SCENARIO), *pace, *domain)
    time.sleep(1.5)
    ctrl = subprocess.run([sys.executable, "-m", "twin.cli", ros, "controller", str(SCENARIO), "--duration", "30",
                           "--json", *(["--lockstep"] if factor is None else []), *domain],
                          capture_output=True, text=True, timeout=600)
    report = json.loads(_stop(base).splitlines()[-1])
    settled = None
    if ctrl.returncode == 0:
        settled = json.loads(ctrl.stdout)["results"]["twin"]["settled"]["max_position_error_m"]
    return {"asked": "lockstep" if factor is None else factor, "achieved": report["simulated_s"] / report["wall_s"],
            "overruns": report["overruns"], "timeouts": report["lockstep_timeouts"], "ticks": report["ticks"],
            "controller_rc": ctrl.returncode, "settled_max_position_error_m": settled}


def _row(ros: str, r: dict) -> str:
    err = r["settled_max_position_error_m"]
    return (f"{ros:5s} real-time factor {str(r['asked']):>8s}: achieved {r['achieved']:6.2f}, overruns "
            f"{r['overruns']}/{r['ticks']}, lock-step timeouts {r['timeouts']}, controller rc {r['controller_rc']}, "
            f"settled max position error {'-' if err is None else f'{err * 1e3:.3f} mm'}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--latency-only", action="store_true")
    args = ap.parse_args()
    lat = latency(args.trials) * 1e3
    print(f"command-to-odometry latency over DDS, {lat.size} commands: median {np.median(lat):.1f} ms, "
          f"p95 {np.percentile(lat, 95):.1f} ms, min {lat.min():.1f} ms, max {lat.max():.1f} ms")
    if args.latency_only:
        return
    for factor in (1.0, 5.0, 10.0, 20.0, 50.0, None):
        print(_row("ros2", rtf("ros2", factor)), flush=True)
    try:
        import rospy  # noqa: F401
    except ImportError:
        print("ROS 1 lock-step: skipped (rospy is not importable: run from the ROS venv, README 'ROS 1')")
        return
    sys.path.insert(0, str(ROOT / "bench"))
    from bench_ros import _master

    env, master = _master()
    import os

    os.environ.update(env)
    try:
        print(_row("ros", rtf("ros", None)))
    finally:
        master.send_signal(signal.SIGINT)
        master.wait(timeout=10)


if __name__ == "__main__":
    main()
