"""The paper's controller stack as a node, whatever carries its messages: the same code as ``twin run``.

``twin ros controller`` (ROS 1, twin/ros/controller.py) and ``twin ros2 controller`` (ROS 2 over DDS,
twin/ros2/controller.py) hand it the odometry and ground truth they receive (:meth:`Tracker.odometry`,
:meth:`Tracker.truth`, as PlanarStates stamped in their ``time_s``) and give it a :class:`ControllerIO` that
publishes commands. It runs the scenario's kinematic law, the inverse-dynamics law of eq. (11) with its delta,
its gains and its reference, through twin/control/loop.py's Controller. The reference starts when the first
odometry arrives. The same node drives a real TurtleBot 2; it enforces the Kobuki's limits (0.7 m/s, pi
rad/s) whatever the scenario says, and stops the robot when odometry is lost for LOST_ODOMETRY_S.

It ticks on each new odometry message (every k-th, for a rate below the odometry's) at the message's own
stamp; a message whose stamp is not newer than the last one used (a base repeating its state for late
subscribers) is skipped. With ``answer_every`` (a lock-stepped base, which waits for an answer to every
odometry message) the held command is sent again on the messages between ticks.

At the end it computes the paper's metrics against the ground truth when the base publishes it (the twin)
and against the odometry otherwise (a real robot), and says which.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from twin.control.loop import ERRORS, CommandLimits, Controller, DynamicCompensation
from twin.control.metrics import plant_metrics, tracking_errors
from twin.control.trajectory import stack as stack_references
from twin.errors import ConfigError, TwinError
from twin.limits import KOBUKI_OMEGA_MAX_RAD_S, KOBUKI_V_MAX_M_S
from twin.reduced.adaptive import FixedDelta
from twin.robot.build import load_twin
from twin.state import PlanarState, Signals

#: The Kobuki's own limits (specifications.rst), enforced on every command whatever a scenario asks.
V_LIMIT_M_S, OMEGA_LIMIT_RAD_S = KOBUKI_V_MAX_M_S, KOBUKI_OMEGA_MAX_RAD_S
#: No odometry for this long [s of wall-clock time] stops the robot and the run (free-running only: a
#: lock-stepped base waits for the controller, so its odometry may pause for as long as the machine is slow,
#: or the simulation is paused).
LOST_ODOMETRY_S = 0.5
#: How long [s of wall-clock time] to wait for the first odometry: free-running, and lock-stepped (a base that
#: is still starting on a loaded machine).
FIRST_ODOMETRY_TIMEOUT_S = 10.0
FIRST_ODOMETRY_LOCKSTEP_S = 120.0
#: Lock-stepped, no odometry for this long [s of wall-clock time] means the base has gone (or is paused that long).
LOST_ODOMETRY_LOCKSTEP_S = 60.0


class NodeStopped(TwinError):
    """The controller node stopped the robot and its run (the CLI's exit code 1, not bad input)."""


class LostOdometry(NodeStopped):
    """No odometry arrived for LOST_ODOMETRY_S while the controller ran."""


class BaseReset(NodeStopped):
    """The base's time went back (a reset): the reference is in the past, the run ends."""


def check_supported(scenario, odometry_rate_Hz: float) -> None:
    """Refuse, naming the scenario's key, what the node cannot run as ``twin run`` does: it reads odometry and
    nothing else, ticks on odometry messages and has no events in the base's physics."""
    spec = scenario.controller
    refusals = [
        (spec.behaviour != "track", "controller.behaviour",
         f"{spec.behaviour} runs in process only (twin run): the ROS controller node tracks a trajectory"),
        (spec.safety.enabled, "controller.safety", "the node reads no bumpers or cliffs: run kobuki_safety_controller "
                                                   "in front of it on ROS, or the scenario with twin run"),
        (spec.scan_guard.enabled, "controller.scan_guard", "the node reads no scan: run the scenario with twin run"),
        (spec.pose_source != "odometry", "controller.pose_source",
         f"{spec.pose_source}: the node reads the base's odometry (a real robot has nothing else)"),
        (scenario.payload_step is not None, "payload_step", "a payload event is in-process physics: run the scenario "
                                                            "with twin run"),
    ]
    for refused, key, why in refusals:
        if refused:
            raise ConfigError(f"{scenario.name}: {key}: {why}")
    ratio = odometry_rate_Hz / spec.rate_Hz
    if abs(ratio - round(ratio)) > 1e-9:
        raise ConfigError(f"{scenario.name}: controller.rate_Hz: {spec.rate_Hz:g} Hz does not divide the base's "
                          f"{odometry_rate_Hz:g} Hz odometry: the node ticks on every k-th odometry message, so its "
                          f"rate must be {odometry_rate_Hz:g}/k Hz")


class ControllerIO(Protocol):
    def publish_command(self, v_m_s: float, omega_rad_s: float) -> None: ...

    def now_s(self) -> float:
        """The transport's clock [s] (ROS time), for the odometry's age."""

    def running(self) -> bool:
        """False once the transport has shut down."""


@dataclass
class ControllerReport:
    plant: str
    """twin (errors against the ground truth) or odometry (a real robot: errors against its own odometry)."""
    t: np.ndarray
    metrics: dict
    command_count: int
    odometry_latency_s: dict
    """Median and 95th percentile of the transport's time now minus the odometry stamp, when a tick used it."""
    wall_s: float
    truth_paired: float = 1.0
    """The share of ticks whose ground truth of the same stamp arrived (the rest: the latest one at the tick)."""

    def as_dict(self, scenario_name: str) -> dict:
        return {"scenario": scenario_name, "results": {self.plant: self.metrics}, "measured_against": self.plant,
                "commands_sent": self.command_count, "odometry_age_s": self.odometry_latency_s,
                "ground_truth_paired": self.truth_paired, "wall_s": self.wall_s}


class Tracker:
    def __init__(self, scenario, *, duration_s: float | None = None, model: str | None = None,
                 answer_every: bool = False, odometry_topic: str = "/odom"):
        self.scenario = scenario
        self.duration_s = scenario.duration_s if duration_s is None else duration_s
        self.model = model
        self.answer_every = answer_every
        self.odometry_topic = odometry_topic
        self._odom: PlanarState | None = None
        self._truth: PlanarState | None = None
        self._fresh = threading.Condition()
        self._count = 0
        self._truth_by_stamp: dict[int, PlanarState] = {}
        self._stop = threading.Event()

    # ------------------------------------------------------------ from the transport's threads
    def odometry(self, state: PlanarState) -> None:
        with self._fresh:
            self._odom = state
            self._count += 1
            self._fresh.notify()

    def truth(self, state: PlanarState) -> None:
        with self._fresh:
            self._truth = state
            self._truth_by_stamp[int(round(state.time_s * 1e9))] = state

    def stop(self, *_):
        self._stop.set()

    # ------------------------------------------------------------ the loop
    def _twin_model(self):
        return load_twin(self.model or self.scenario.model, world=self.scenario.world)

    def _controller(self, model) -> Controller:
        spec = self.scenario.controller
        if spec.law is not None and spec.law.is_controller:  # the user's whole controller
            return spec.law.make()
        delta = spec.dynamic.delta.value(model.delta)
        dynamic = DynamicCompensation(spec.dynamic.k_v, spec.dynamic.k_omega) if spec.dynamic.enabled else None
        limits = CommandLimits(min(spec.limits.v_max_m_s, V_LIMIT_M_S), min(spec.limits.omega_max_rad_s,
                                                                             OMEGA_LIMIT_RAD_S))
        return Controller(self.scenario.kinematic_law(), FixedDelta(delta), dynamic, limits)

    def run(self, io: ControllerIO) -> ControllerReport:
        model = self._twin_model()
        check_supported(self.scenario, model.drive.odometry_rate_Hz)
        controller = self._controller(model)
        wall0 = time.monotonic()
        first = FIRST_ODOMETRY_LOCKSTEP_S if self.answer_every else FIRST_ODOMETRY_TIMEOUT_S
        while self._odom is None:
            if time.monotonic() - wall0 > first or self._stop.is_set():
                raise LostOdometry(f"no odometry on {self.odometry_topic} within {first:g} s: is the base running?")
            time.sleep(0.01)
        # Every k-th odometry message, for a rate below the odometry's (50 Hz on the Kobuki): the command then
        # reaches the base before its next step, as in twin run.
        every = max(1, int(round(model.drive.odometry_rate_Hz / self.scenario.controller.rate_Hz)))
        times, refs, measured, truths, ages = [], [], [], [], []
        previous = (0.0, 0.0)
        sent = used = seen = 0
        start = last_stamp = waited = None
        try:
            while not (self._stop.is_set() or not io.running()):
                with self._fresh:
                    if self._count == seen:
                        self._fresh.wait(timeout=LOST_ODOMETRY_S)
                    if self._count == seen:
                        if not self.answer_every:
                            raise LostOdometry(f"odometry lost for more than {LOST_ODOMETRY_S:g} s: the robot was "
                                               f"stopped")
                        # lock-stepped: the base waits for us, however long its ticks take (or a pause), up to a
                        # minute: a base that is gone must not hang its controller for ever
                        waited = (waited or time.monotonic())
                        if time.monotonic() - waited > LOST_ODOMETRY_LOCKSTEP_S:
                            raise LostOdometry(f"no odometry for {LOST_ODOMETRY_LOCKSTEP_S:g} s of wall-clock time "
                                               f"(lock-stepped): the base is gone or paused; the robot was stopped")
                        continue
                    waited = None
                    odom, truth, seen = self._odom, self._truth, self._count
                if last_stamp is not None and odom.time_s < last_stamp - 1e-9:
                    raise BaseReset(f"the base's time went back from {last_stamp:.3f} s to {odom.time_s:.3f} s (a "
                                    f"reset): the reference is in the past, the run ended")
                if last_stamp is not None and odom.time_s <= last_stamp:
                    continue  # the same state again
                last_stamp = odom.time_s
                used += 1
                if (used - 1) % every:
                    if self.answer_every:
                        io.publish_command(*previous)
                    continue
                start = odom.time_s if start is None else start
                t = odom.time_s - start
                if t > self.duration_s + 1e-9:
                    break
                ref = self.scenario.trajectory.sample(t)
                out = controller.tick(t, ref, odom, previous)
                io.publish_command(*out.command)
                previous = out.command
                sent += 1
                times.append(t)
                refs.append(ref)
                measured.append(odom)
                truths.append(truth)
                ages.append(io.now_s() - odom.time_s)
                if t >= self.duration_s - 1e-9:
                    break  # the last tick, as twin run's: no need to wait for another message
        finally:
            for _ in range(3):
                io.publish_command(0.0, 0.0)
        return self._report(times, refs, measured, truths, ages, sent, time.monotonic() - wall0)

    def _report(self, times, refs, measured, truths, ages, sent, wall) -> ControllerReport:
        # Ground truth of the same instant as each odometry the controller used (it is published after the
        # odometry of its tick, so the latest one at the tick can be a tick old).
        time.sleep(0.2)
        with self._fresh:
            by_stamp = dict(self._truth_by_stamp)
        keys = [int(round(m.time_s * 1e9)) for m in measured]
        paired = [by_stamp.get(k, t) for k, t in zip(keys, truths, strict=True)]
        share = sum(k in by_stamp for k in keys) / len(keys) if keys else 1.0
        use_truth = bool(by_stamp) and all(s is not None for s in paired)
        states = paired if use_truth else measured
        t = np.asarray(times)
        reference = stack_references(refs)

        def errors_of(samples):
            pose = np.unwrap(np.array([[s.x, s.y, s.theta] for s in samples]), axis=0)
            return tracking_errors(reference.array, pose, np.array([[s.v, s.omega] for s in samples]))

        errors = Signals(ERRORS, errors_of(states))
        m = self.scenario.metrics
        metrics = plant_metrics(t, errors.array, m.regulation_band_m, m.regulation_band_rad,
                                errors_of(measured)).as_dict()
        age = np.asarray(ages)
        latency = {"median": float(np.median(age)), "p95": float(np.percentile(age, 95))} if age.size else {}
        return ControllerReport("twin" if use_truth else "odometry", t, metrics, sent, latency, wall,
                                share if use_truth else 0.0)
