"""The base node's loop without a transport (twin/ros/session.py): pause, step, reset, reset_odometry and
lock-step, against the twin's own clock and pose. ROS 1 and ROS 2 run this loop; tests/test_ros.py and
tests/test_ros2.py check it again over their transports.

A fake transport records what the loop publishes; a "controller" thread answers each published tick with the
in-process controller, which is what a lock-stepped run must reproduce exactly.
"""

from __future__ import annotations

import contextlib
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from twin.errors import ConfigError
from twin.io.scenario import load_scenario
from twin.robot.build import load_twin
from twin.robot.sim import build_twin
from twin.ros.session import BaseSession, Control, LockStep, base_from_scenario
from twin.studies.tracking import run_tracking

ROOT = Path(__file__).resolve().parent.parent
DT_S = 0.002  # the MJCF's timestep; 10 steps per 20 ms packet


class FakeIO:
    def __init__(self, twin, publishers: int = 1):
        self.twin = twin
        self.published: list[tuple[float, bool, tuple]] = []
        self.publishers = publishers
        self.on_publish = None
        self.lock = threading.Lock()

    def publish(self, sim_time_s: float, again: bool) -> float:
        odo, truth = self.twin.odometry(), self.twin.ground_truth()
        with self.lock:
            self.published.append((sim_time_s, again, (odo.x, odo.y, odo.theta, truth.x, truth.y)))
        if self.on_publish is not None:
            self.on_publish(sim_time_s, again, odo)
        return sim_time_s

    def check(self) -> None:
        pass

    def command_publishers(self) -> int:
        return self.publishers

    def stamps(self) -> list[float]:
        with self.lock:
            return [t for t, again, _ in self.published if not again]


@pytest.fixture(scope="module")
def model():
    return load_twin()


@contextlib.contextmanager
def _running(session, io):
    """The session's loop on a thread of its own, stopped and joined whatever the test does (a loop left
    stepping MuJoCo while the interpreter shuts down crashes it)."""
    result = {}
    thread = threading.Thread(target=lambda: result.update(report=session.run(io)), daemon=True)
    thread.start()
    try:
        yield thread, result
    finally:
        session.stop()
        thread.join(30)


def _wait(predicate, timeout_s=30.0):
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.005)


def test_pause_step_resume_reset_and_reset_odometry(model):
    twin = build_twin(model)
    session = BaseSession(twin, real_time_factor=50.0, paused=True)
    io = FakeIO(twin)
    with _running(session, io) as (thread, result):
        _wait(lambda: io.stamps())
        time.sleep(0.2)
        assert io.stamps() == [0.0]  # paused from the start: the state at t = 0 and nothing more
        # 25 physics steps cross the packets at 20 and 40 ms and stop 10 ms after the second
        stepped = session.control(Control.STEP, 25)
        assert stepped.success and stepped.time_s == pytest.approx(25 * DT_S, abs=1e-12)
        assert io.stamps() == pytest.approx([0.0, 0.02, 0.04], abs=1e-12)
        assert not session.control(Control.STEP, 0).success
        # running again: the next period ends on the packet grid, not 20 ms after the step's end
        session.command(0.2, 0.0)
        assert session.control(Control.RESUME).success
        assert not session.control(Control.STEP, 5).success  # only while paused
        _wait(lambda: len(io.stamps()) > 60)
        stamps = np.array(io.stamps()[3:])
        assert np.allclose(np.diff(stamps), 0.02, atol=1e-12) and stamps[0] == pytest.approx(0.06, abs=1e-12)
        session.command(0.2, 0.0)
        _wait(lambda: twin.ground_truth().x > 0.05)
        # reset_odometry: the odometry from zero, the robot where it is
        assert session.control(Control.PAUSE).success
        truth_x = twin.ground_truth().x
        assert session.control(Control.RESET_ODOMETRY).success
        odo = twin.odometry()
        assert (odo.x, odo.y, odo.theta) == (0.0, 0.0, 0.0) and twin.ground_truth().x == truth_x > 0.05
        session.control(Control.STEP, 10)
        assert 0.0 < twin.odometry().x < 0.2 * 0.02 * 1.5  # one packet's travel at 0.2 m/s, not the run's
        # reset: time, pose and odometry back at the start
        assert session.control(Control.RESET).success
        assert twin.time_s == 0.0 and io.stamps()[-1] == 0.0
        truth = twin.ground_truth()
        assert abs(truth.x) < 1e-6 and abs(truth.y) < 1e-6 and twin.commanded == (0.0, 0.0)
    report = result["report"]
    assert report.resets == 1 and report.error is None


def _lockstep_run(model, scenario, duration_s, *, delay_answers_s=0.0, answer_every=1, timeout_s=1.0):
    """A lock-stepped session whose controller is scenario's in-process one, answering each tick."""
    from twin.ros.tracker import Tracker

    twin, pose = base_from_scenario(scenario, None)
    controller = Tracker(scenario)._controller(twin.model)  # the ROS nodes' controller
    session = BaseSession(twin, initial_pose=pose, real_time_factor=None, duration_s=duration_s,
                          lockstep=LockStep(timeout_s))
    io = FakeIO(twin)
    truths, seen = [], set()
    previous = [(0.0, 0.0)]

    def answer(t, again, odo):
        if t in seen:
            return
        seen.add(t)
        truths.append(twin.ground_truth())
        k = len(seen) - 1
        if k % answer_every:
            return
        out = controller.tick(t, scenario.trajectory.sample(t), odo, previous[0])
        previous[0] = out.command
        if delay_answers_s:
            threading.Timer(delay_answers_s, session.command, (*out.command, "c")).start()
        else:
            session.command(*out.command, "c")

    io.on_publish = answer
    with _running(session, io) as (thread, result):
        thread.join(120)
    return result["report"], truths


def test_a_lockstepped_session_reproduces_the_in_process_run(model):
    """The same scenario in process and lock-stepped through the session: the same ground truth at every tick
    (the command from the odometry at t acts from t in both), bit for bit here (measured: 0 difference)."""
    scenario = load_scenario(ROOT / "scenarios" / "paper_circle.yaml")
    report, truths = _lockstep_run(model, scenario, 4.0)
    assert report.lockstep_timeouts == 0 and report.ticks == 201
    result = run_tracking(scenario, duration_s=4.0)
    pose = result.plants["twin"].pose
    xy = np.column_stack([pose.x, pose.y])
    ours = np.array([(s.x, s.y) for s in truths])
    assert ours.shape == xy.shape
    assert np.max(np.abs(ours - xy)) == 0.0


def test_lockstep_waits_for_slow_answers_and_counts_the_missing_ones(model):
    """Answers 30 ms late (longer than a 20 ms tick) change nothing: the base waits. A controller answering
    every other tick leaves the base to time out on the rest, each counted."""
    scenario = load_scenario(ROOT / "scenarios" / "paper_circle.yaml")
    prompt, truths_prompt = _lockstep_run(model, scenario, 0.4)
    slow, truths_slow = _lockstep_run(model, scenario, 0.4, delay_answers_s=0.03)
    assert slow.lockstep_timeouts == 0
    assert [s.x for s in truths_slow] == [s.x for s in truths_prompt]
    sparse, _ = _lockstep_run(model, scenario, 0.2, answer_every=2, timeout_s=0.05)
    assert sparse.lockstep_timeouts == 5  # ticks 1, 3, 5, 7, 9 of ten went unanswered


def test_a_session_without_pacing_must_be_lockstepped(model):
    with pytest.raises(ConfigError, match="real_time_factor"):
        BaseSession(build_twin(model), real_time_factor=None)
    with pytest.raises(ConfigError, match="timeout_s"):
        LockStep(0.0)


# ------------------------------------------------------------------ the controller node's loop, without a transport
class FakeControllerIO:
    def __init__(self):
        self.commands = []
        self.answered = threading.Semaphore(0)

    def publish_command(self, v_m_s, omega_rad_s):
        self.commands.append((v_m_s, omega_rad_s))
        self.answered.release()

    def now_s(self):
        return 0.0

    def running(self):
        return True


@pytest.mark.parametrize("scenario,edit,key", [
    ("paper_circle.yaml", {"rate_Hz": 20.0}, "controller.rate_Hz: 20 Hz does not divide"),
    ("paper_circle.yaml", {"pose_source": "ground_truth"}, "controller.pose_source"),
    ("room_walker.yaml", {}, "controller.behaviour"),
    ("circle_obstacle_safety.yaml", {}, "controller.safety"),
    ("circle_obstacle_scan.yaml", {}, "controller.scan_guard"),
    ("payload_step.yaml", {}, "payload_step"),
])
def test_the_controller_node_refuses_what_it_cannot_run_as_twin_run_does(scenario, edit, key):
    import dataclasses

    from twin.ros.tracker import Tracker

    spec = load_scenario(ROOT / "scenarios" / scenario)
    if edit:
        spec = dataclasses.replace(spec, controller=dataclasses.replace(spec.controller, **edit))
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        Tracker(spec).run(FakeControllerIO())


def test_a_rate_that_divides_the_odometry_rate_answers_in_lockstep_between_its_ticks():
    """25 Hz on 50 Hz odometry: a command on every second message, the held one sent again between them."""
    import dataclasses

    from twin.ros.tracker import Tracker
    from twin.state import PlanarState

    spec = load_scenario(ROOT / "scenarios" / "paper_circle.yaml")
    spec = dataclasses.replace(spec, controller=dataclasses.replace(spec.controller, rate_Hz=25.0))
    tracker = Tracker(spec, duration_s=0.2, answer_every=True)
    io = FakeControllerIO()

    def feed():  # as a lock-stepped base: the next state once the last one is answered
        for k in range(11):
            tracker.odometry(PlanarState(0.0, -0.05, 0.0, 0.0, 0.0, 0.02 * k))
            if not io.answered.acquire(timeout=30):
                return

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    report = tracker.run(io)
    feeder.join()
    assert report.command_count == 6  # ticks at 0, 0.04 ... 0.2 s
    sent = io.commands[:-3]  # the three stops at the end
    assert len(sent) == 11 and all(sent[k] == sent[k - 1] for k in range(1, 11, 2))


def test_the_controller_node_ends_when_the_base_is_reset():
    from twin.ros.tracker import BaseReset, Tracker
    from twin.state import PlanarState

    tracker = Tracker(load_scenario(ROOT / "scenarios" / "paper_circle.yaml"), answer_every=True)
    io = FakeControllerIO()

    def feed():  # as a lock-stepped base, then a reset
        for t in (0.0, 0.02, 0.04, 0.0):
            tracker.odometry(PlanarState(0.0, -0.05, 0.0, 0.0, 0.0, t))
            if not io.answered.acquire(timeout=30):
                return

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    with pytest.raises(BaseReset, match="went back from 0.040 s to 0.000 s"):
        tracker.run(io)
    feeder.join(30)


def test_a_lockstepped_base_waits_for_a_new_controller_when_the_last_one_leaves(model):
    """After its controller leaves (no command publisher), the base waits without end, as at the start, rather
    than waiting out a timeout at every tick."""
    twin = build_twin(model)
    session = BaseSession(twin, real_time_factor=None, lockstep=LockStep(0.05))
    io = FakeIO(twin)
    io.on_publish = lambda t, again, odo: session.command(0.0, 0.0, "c") if t < 0.1 and not again else None
    with _running(session, io):
        _wait(lambda: len(io.stamps()) >= 6)
        io.publishers = 0
        time.sleep(0.5)
    assert io.stamps()[-1] == pytest.approx(0.1, abs=1e-9)  # held at its last tick
    assert session._timeouts <= 1
