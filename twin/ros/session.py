"""The base node's loop, whatever carries its messages: pacing, simulation control and lock-step.

``twin ros base`` (ROS 1, twin/ros/base.py) and ``twin ros2 base`` (ROS 2 over DDS, twin/ros2/base.py) each
hand commands in (:meth:`BaseSession.command`, from their transport's threads), serve the control services by
calling :meth:`BaseSession.control` and give the session a :class:`BaseIO` that publishes a tick's messages.
The session is the only code that steps MuJoCo, on the thread that calls :meth:`BaseSession.run`.

Each tick applies the command received last, advances the physics to the next sensor packet (a period of
the odometry rate: 20 ms on the Kobuki) and publishes the state there.

- **Free-running** (the default): a tick is paced at ``real_time_factor`` times real time; the physics of a
  period is computed at its start, the state published at its end, so a command that answers that state acts
  from the next tick on (a tick of dead time, as between a real base and a ROS node). A tick that cannot keep
  up is an overrun: counted and reported.
- **Lock-step**: after publishing a tick the base waits until every controller publishing commands has
  answered it, then applies the answer at once: a command computed from the odometry at t acts from t, as in
  ``twin run``, whatever the machine's load. It waits for the first controller before it advances at all
  (repeating its first state for a node that subscribes late), and ``LockStep.timeout_s`` of wall-clock time
  for an answer after that (counted as a lock-step timeout, and the base goes on).
- **Control** (services): pause, resume, step N physics steps while paused (publishing at every packet the
  steps reach), reset (the pose, the odometry, the firmware and the time, to the start) and reset_odometry
  (the Kobuki's: odometry and heading from zero, the physics untouched).
"""

from __future__ import annotations

import enum
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from twin.errors import ConfigError, TwinError
from twin.io.recording import write_series_recording
from twin.robot.build import load_twin
from twin.robot.sim import Twin, build_twin
from twin.studies.tracking import scenario_twin


class Control(enum.Enum):
    """What the simulation-control services ask of the base."""

    PAUSE = "pause"
    RESUME = "resume"
    STEP = "step"
    RESET = "reset"
    RESET_ODOMETRY = "reset_odometry"


@dataclass(frozen=True)
class ControlResult:
    success: bool
    message: str
    time_s: float
    """The simulated time after the request [s]."""


@dataclass(frozen=True)
class LockStep:
    """Lock-step with the controllers: ``timeout_s`` of wall-clock time to wait for their answers to a tick
    (once the first has answered; before, the base waits for one without end)."""

    timeout_s: float = 1.0

    def __post_init__(self):
        if not self.timeout_s > 0:
            raise ConfigError(f"lockstep timeout_s: must be positive, got {self.timeout_s}")


#: How often [s of wall-clock time] a lock-stepped base repeats its state while no controller has answered.
REPEAT_S = 0.25
TIMEOUTS_LISTED = 20
#: How often [s] the transport's health is checked (a ROS 1 master that went away).
CHECK_S = 1.0


class BaseIO(Protocol):
    """What a transport does for the session."""

    def publish(self, sim_time_s: float, again: bool) -> float:
        """Publish the twin's state now (``again``: the same tick once more, for a late subscriber); returns the
        messages' stamp [s]."""

    def check(self) -> None:
        """Raise a TwinError when the graph the node lives on has gone."""

    def command_publishers(self) -> int:
        """How many publishers (controllers) the command topics have now."""


@dataclass
class SessionLog:
    """What the node did, for the recording: stamps [s], commands, odometry and ground truth at each tick."""

    t: list[float] = field(default_factory=list)
    command: list[tuple[float, float]] = field(default_factory=list)
    odometry: list[tuple[float, ...]] = field(default_factory=list)
    truth: list[tuple[float, ...]] = field(default_factory=list)


@dataclass
class BaseReport:
    ticks: int
    simulated_s: float
    wall_s: float
    overruns: int
    commands: int
    lockstep_timeouts: int = 0
    resets: int = 0
    error: str | None = None
    lockstep_timeouts_at_s: list[float] = field(default_factory=list)
    """The simulated times of the first TIMEOUTS_LISTED lock-step timeouts."""
    command_sources: int = 0
    """How many publishers sent commands (more than one compete: the last command wins, as on a real base)."""

    def as_dict(self) -> dict:
        return {"ticks": self.ticks, "simulated_s": self.simulated_s, "wall_s": self.wall_s,
                "overruns": self.overruns, "commands_received": self.commands,
                "lockstep_timeouts": self.lockstep_timeouts, "lockstep_timeouts_at_s": self.lockstep_timeouts_at_s,
                "command_sources": self.command_sources, "resets": self.resets, "error": self.error}


@dataclass
class _Request:
    kind: Control
    steps: int = 0
    done: threading.Event = field(default_factory=threading.Event)
    result: ControlResult | None = None


class BaseSession:
    def __init__(self, twin: Twin, *, initial_pose=(0.0, 0.0, 0.0), real_time_factor: float | None = 1.0,
                 duration_s: float | None = None, lockstep: LockStep | None = None, paused: bool = False):
        if real_time_factor is None and lockstep is None:
            raise ConfigError("real_time_factor: only a lock-stepped base may run unpaced (None)")
        self.twin = twin
        self.initial_pose = tuple(initial_pose)
        self.rtf = real_time_factor
        self.duration_s = duration_s
        self.lockstep = lockstep
        self.paused = paused
        self.log = SessionLog()
        self.commands = 0
        self._packet = twin.steps_per_odometry
        self._cond = threading.Condition()
        self._latest: tuple[float, float] | None = None
        self._answers: set[str] = set()
        self._sources: set[str] = set()
        """Every command publisher seen: more than one competes, as on a real base (the last command wins)."""
        self._answered_once = False
        self._requests: deque[_Request] = deque()
        self._stop = threading.Event()
        self._io: BaseIO | None = None
        self._ticks = self._overruns = self._timeouts = self._resets = 0
        self._timeouts_at: list[float] = []
        self._next_wall = 0.0

    # ------------------------------------------------------------ from the transport's threads
    def command(self, v_m_s: float, omega_rad_s: float, source: str = "") -> None:
        """A velocity command from ``source`` (a publisher's identity: lock-step counts its answers)."""
        with self._cond:
            self._latest = (float(v_m_s), float(omega_rad_s))
            self.commands += 1
            self._answers.add(source)
            self._sources.add(source)
            self._answered_once = True
            self._cond.notify_all()

    def control(self, kind: Control, steps: int = 0, timeout_s: float = 30.0) -> ControlResult:
        """Ask the loop for ``kind`` and wait until it has been done (``steps``: for STEP, physics steps)."""
        if kind is Control.STEP and not 1 <= steps <= 10**7:
            return ControlResult(False, f"steps: must be 1 to 10000000, got {steps}", self.twin.time_s)
        request = _Request(kind, steps)
        with self._cond:
            self._requests.append(request)
            self._cond.notify_all()
        if not request.done.wait(timeout_s):
            return ControlResult(False, f"{kind.value}: the base did not answer within {timeout_s:g} s", float("nan"))
        return request.result

    def stop(self, *_) -> None:
        self._stop.set()
        with self._cond:
            self._cond.notify_all()

    # ------------------------------------------------------------ the loop
    def run(self, io: BaseIO) -> BaseReport:
        self._io = io
        twin = self.twin
        twin.reset(*self.initial_pose)
        wall0 = time.monotonic()
        self._next_wall = wall0
        last_check = wall0
        error = None
        try:
            self._publish()
            while not self._stop.is_set():
                now = time.monotonic()
                if now - last_check > CHECK_S:
                    last_check = now
                    io.check()
                if self._serve():
                    continue
                if self.duration_s is not None and twin.time_s >= self.duration_s - 1e-9:
                    break
                if self.paused:
                    with self._cond:
                        if not (self._requests or self._stop.is_set()):
                            self._cond.wait(0.1)
                    continue
                if self.lockstep is not None and not self._await_answers():
                    continue  # a request or the stop came first: serve it, then wait again
                self._tick()
        except TwinError as exc:
            error = str(exc)
        return BaseReport(self._ticks, twin.time_s, time.monotonic() - wall0, self._overruns, self.commands,
                          self._timeouts, self._resets, error, self._timeouts_at, len(self._sources))

    def _apply_command(self) -> None:
        with self._cond:
            latest, self._latest = self._latest, None
        if latest is not None:
            self.twin.command(*latest)

    def _tick(self) -> None:
        """One period: the last command in, the physics to the next packet, the state out (paced when free)."""
        self._apply_command()
        twin = self.twin
        twin.step(self._packet - twin.step_count % self._packet)
        if self.rtf is not None:
            self._next_wall += self._packet * twin.physics.timestep_s / self.rtf
            now = time.monotonic()
            if self._next_wall > now:
                time.sleep(self._next_wall - now)
            else:
                if self.lockstep is None:
                    self._overruns += 1
                if now - self._next_wall > 1.0:  # far behind: pace again from now, counted above
                    self._next_wall = now
        self._publish()

    def _publish(self, again: bool = False) -> None:
        twin = self.twin
        if not again:
            with self._cond:  # the answers to this tick are those that come after it
                self._answers = set()
        stamp = self._io.publish(twin.time_s, again)
        if again:
            return
        self._ticks += 1
        odo, truth = twin.odometry(), twin.ground_truth()
        log = self.log
        log.t.append(stamp)
        log.command.append(twin.commanded)
        log.odometry.append((odo.x, odo.y, odo.theta, odo.v, odo.omega))
        log.truth.append((truth.x, truth.y, truth.theta, truth.v, truth.omega))

    def _await_answers(self) -> bool:
        """Wait until every command publisher has answered the last tick; False when a request or the stop
        interrupts the wait. Before any controller has answered, repeat the state every REPEAT_S."""
        io, timeout = self._io, self.lockstep.timeout_s
        start = time.monotonic()
        repeat_at = start + REPEAT_S
        while True:
            with self._cond:
                if self._requests or self._stop.is_set():
                    return False
                expected = io.command_publishers()
                if expected == 0 and not self._answers:
                    self._answered_once = False  # no controller (it left): wait for one without end, as at the start
                if self._answered_once and len(self._answers) >= max(expected, 1):
                    return True
                now = time.monotonic()
                if self._answered_once and now - start > timeout:
                    self._timeouts += 1
                    if len(self._timeouts_at) < TIMEOUTS_LISTED:
                        self._timeouts_at.append(self.twin.time_s)
                    return True
                self._cond.wait(min(0.05, REPEAT_S))
            if not self._answered_once and time.monotonic() > repeat_at:
                repeat_at += REPEAT_S
                io.check()  # waiting for a controller without end: not on a graph that has gone
                self._publish(again=True)

    def _serve(self) -> bool:
        """Do the requests that came in; True when there were any."""
        with self._cond:
            if not self._requests:
                return False
            requests, self._requests = list(self._requests), deque()
        for request in requests:
            request.result = self._do(request)
            request.done.set()
        self._next_wall = time.monotonic()  # pacing starts again from now
        return True

    def _do(self, request: _Request) -> ControlResult:
        twin = self.twin
        kind = request.kind
        if kind is Control.PAUSE:
            self.paused = True
            return ControlResult(True, "paused", twin.time_s)
        if kind is Control.RESUME:
            self.paused = False
            return ControlResult(True, "running", twin.time_s)
        if kind is Control.RESET:
            with self._cond:
                self._latest = None
                self._answers = set()
                self._answered_once = False
            twin.reset(*self.initial_pose)
            self._resets += 1
            self._publish()
            return ControlResult(True, f"reset to {self.initial_pose} at t = 0", twin.time_s)
        if kind is Control.RESET_ODOMETRY:
            twin.reset_odometry()
            return ControlResult(True, "odometry reset", twin.time_s)
        if not self.paused:
            return ControlResult(False, "step: pause the simulation first", twin.time_s)
        self._apply_command()
        left = request.steps
        while left:
            chunk = min(left, self._packet - twin.step_count % self._packet)
            twin.step(chunk)
            left -= chunk
            if twin.step_count % self._packet == 0:
                self._publish()
        return ControlResult(True, f"stepped {request.steps} physics steps", twin.time_s)


def write_session_recording(node, path: str | Path) -> list[Path]:
    """A base node's session (``node.session.log``) as a Rerun recording (written atomically): odometry, ground
    truth and commands."""
    log = node.session.log
    t = np.asarray(log.t) - (log.t[0] if log.t else 0.0)
    odo, truth, cmd = np.asarray(log.odometry), np.asarray(log.truth), np.asarray(log.command)
    series = {}
    for name, data in (("odometry", odo), ("ground_truth", truth)):
        if data.size:
            for i, key in enumerate(("x", "y", "theta", "v", "omega")):
                series[f"state/{name}/{key}"] = (t, data[:, i])
    if cmd.size:
        series["velocity/command/v"], series["velocity/command/omega"] = (t, cmd[:, 0]), (t, cmd[:, 1])
    return write_series_recording(series, Path(path), title="twin ros base session")


def base_from_scenario(scenario, model: str | None) -> tuple[Twin, tuple[float, float, float]]:
    """The twin a scenario describes (model, profile, command latency, odometry radii) and its initial pose."""
    if scenario is None:
        return build_twin(load_twin(model)), (0.0, 0.0, 0.0)
    twin = scenario_twin(scenario, load_twin(model or scenario.model, world=scenario.world))
    return twin, scenario.initial_pose.as_tuple()
