"""The command channel: what happens to a (v, omega) command between its sender and the wheels' controller.
Pure numerics, one class for every plant: the MuJoCo twin on either profile and the reduced model.

    cmd_vel -> [timeout] -> [velocity smoother] -> driver: [forward at once | on the next sensor packet]
            -> [acceleration limiter] -> [encoding] -> [transport delay, per component] -> the firmware

Every stage is optional; a channel with none passes each command on at once. The paper profile uses the
timeout and the delay; the kobuki profile all of them (twin/robot/kobuki.py has the stages' numerics); the
reduced model only the delay, one per component (its identified dead times).

Time is whatever the plant counts in, as long as every period and delay is in the same unit: the twin
counts physics steps (ints, exact), the reduced model seconds (floats, compared with ``slack``).
``seconds_per_tick`` turns the clock into seconds for the limiter.
"""

from __future__ import annotations

import collections
from collections.abc import Callable
from typing import NamedTuple, Protocol

Pair = tuple[float, float]


class Target(NamedTuple):
    """What the firmware acts on: (v [m/s], omega [rad/s]), and the wheel rim speeds (left, right) [m/s]
    when the command arrived encoded as wheel speeds (None otherwise)."""

    v: float
    omega: float
    wheels: Pair | None = None


class Smoother(Protocol):
    """A periodic stage in front of the driver (the TurtleBot's velocity smoother)."""

    def reset(self) -> None: ...

    def step(self, target: Pair) -> Pair: ...


class Limiter(Protocol):
    """The driver's acceleration limit on what it sends."""

    def reset(self) -> None: ...

    def limit(self, v: float, omega: float, dt_s: float) -> Pair: ...


class DelayLine:
    """A transport delay per component: component i of what is sent at t arrives at t + delay[i]. Equal
    delays move whole values; the reduced model's two dead times move v and omega apart."""

    def __init__(self, delay: Pair, slack: float = 0.0):
        self.delay = delay
        self.slack = slack
        self.reset()

    def reset(self, value: Pair = (0.0, 0.0)) -> None:
        self._queues: tuple[collections.deque, collections.deque] = (collections.deque(), collections.deque())
        self.value = list(value)
        self._arrived = False

    @property
    def immediate(self) -> bool:
        return self.delay[0] == 0 and self.delay[1] == 0

    def send(self, now, value: Pair) -> None:
        if self.delay[0] == 0 and self.delay[1] == 0:  # no delay: it is there now (no queue, at every tick)
            self.value = [value[0], value[1]]
            self._arrived = True
            return
        for queue, delay, component in zip(self._queues, self.delay, value, strict=True):
            queue.append((now + delay, component))

    def next_arrival(self):
        """The earliest pending arrival, or None."""
        first = None
        for queue in self._queues:
            if queue and (first is None or queue[0][0] < first):
                first = queue[0][0]
        return first

    def receive(self, now) -> bool:
        """Take in everything due by ``now`` (the latest of each component wins); whether anything arrived."""
        arrived, self._arrived = self._arrived, False
        if not (self._queues[0] or self._queues[1]):  # nothing in transit: the common case, every tick
            return arrived
        for i, queue in enumerate(self._queues):
            while queue and queue[0][0] <= now + self.slack:
                self.value[i] = queue.popleft()[1]
                arrived = True
        return arrived


class CommandChannel:
    """The stages of the module docstring between a sender and the firmware.

    ``timeout``: a command older than this is replaced by zero (the driver's cmd_vel timeout; with the
    smoother, its input goes to zero and it ramps down). ``smoother`` runs every ``smoother_period`` ticks
    (at multiples of it from reset). ``forward_on_packet``: the driver sends its latest command on each
    sensor packet (:meth:`packet`), not when it hears one. ``encode`` turns a sent (v, omega) into the
    firmware's wheel speeds (the Kobuki's integer speed and radius, decoded), ``bias_m`` the wheel
    separation that turns them back into the firmware's (v, omega)."""

    def __init__(self, *, delay: Pair = (0, 0), timeout=None, smoother: Smoother | None = None,
                 smoother_period=None, forward_on_packet: bool = False, limiter: Limiter | None = None,
                 encode: Callable[[float, float], Pair] | None = None, bias_m: float = 0.0,
                 seconds_per_tick: float = 1.0, slack: float = 0.0):
        if smoother is not None and not smoother_period:
            raise ValueError("CommandChannel: a smoother needs its period")
        if encode is not None and not bias_m > 0:
            raise ValueError("CommandChannel: encoding to wheel speeds needs the wheel separation bias_m")
        self.timeout = timeout
        self.smoother = smoother
        self.smoother_period = smoother_period
        self.forward_on_packet = forward_on_packet
        self.limiter = limiter
        self.encode = encode
        self.bias_m = bias_m
        self.seconds_per_tick = seconds_per_tick
        self.line = DelayLine(delay, slack)
        self.reset()

    def reset(self) -> None:
        self._host: Pair = (0.0, 0.0)
        self._smoother_in: Pair = (0.0, 0.0)
        self._last_command = None
        self._last_send_s = 0.0
        self.line.reset()
        if self.smoother is not None:
            self.smoother.reset()
        if self.limiter is not None:
            self.limiter.reset()
        self.target = Target(0.0, 0.0, (0.0, 0.0) if self.encode is not None else None)

    # ------------------------------------------------------------ inputs
    def command(self, now, v: float, omega: float) -> bool:
        """A command reaching the channel at ``now``; whether the firmware's target changed at once (no delay,
        sent when heard)."""
        self._last_command = now
        if self.smoother is not None:  # the smoother takes it; the driver hears the smoother, at its own rate
            self._smoother_in = (v, omega)
            return False
        self._host = (v, omega)
        if self.forward_on_packet:
            return False
        self._send(now)
        return self.line.immediate and self.receive(now)

    def packet(self, now) -> bool:
        """A sensor packet at ``now``: a driver that forwards on packets sends its latest command. Whether the
        firmware's target changed at once (no delay)."""
        if not self.forward_on_packet:
            return False
        self._send(now)
        return self.line.immediate and self.receive(now)

    # ------------------------------------------------------------ time
    def next_event(self, now):
        """The earliest instant after ``now`` at which the channel must run (:meth:`update`), or None."""
        after = now + self.line.slack
        first = None
        if self.timeout is not None and self._last_command is not None:
            timeout = self._last_command + self.timeout
            if timeout > after:
                first = timeout
        if self.smoother is not None:
            tick = (now // self.smoother_period + 1) * self.smoother_period
            first = tick if first is None or tick < first else first
        arrival = self.line.next_arrival()
        if arrival is not None and arrival > after and (first is None or arrival < first):
            first = arrival
        return first

    def update(self, now) -> bool:
        """What falls due at ``now``, in the driver's order: the timeout, a smoother tick, then arrivals.
        Whether the firmware's target changed (:attr:`target`)."""
        if self.timeout is not None and self._last_command is not None and now - self._last_command >= self.timeout:
            self._last_command = None
            if self.smoother is not None:  # a stale input: the smoother ramps its output down to zero
                self._smoother_in = (0.0, 0.0)
            else:
                self._host = (0.0, 0.0)
                if not self.forward_on_packet:
                    self._send(now)
        if self.smoother is not None and now % self.smoother_period == 0:
            self._host = self.smoother.step(self._smoother_in)
            if not self.forward_on_packet:
                self._send(now)
        return self.receive(now)

    def receive(self, now) -> bool:
        """Arrivals due by ``now`` only (a command just sent with no delay); whether the target changed."""
        if not self.line.receive(now):
            return False
        a, b = self.line.value
        if self.encode is not None:  # wheel speeds: the firmware's (v, omega) is what they drive
            self.target = Target(0.5 * (a + b), (b - a) / self.bias_m, (a, b))
        else:
            self.target = Target(a, b)
        return True

    def _send(self, now) -> None:
        """The driver's command, limited and encoded, on its way to the firmware."""
        v, w = self._host
        if self.limiter is not None:
            now_s = now * self.seconds_per_tick
            v, w = self.limiter.limit(v, w, now_s - self._last_send_s)
            self._last_send_s = now_s
        self.line.send(now, self.encode(v, w) if self.encode is not None else (v, w))
