"""The twin by composition: the command channel's stages against their definitions, the constructor that runs
no physics, models that are not shared, and a sensor added as one class and one line in the sensors' list."""

import copy
import dataclasses
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from twin.io.scenario import load_scenario
from twin.robot import sensors as sensor_list
from twin.robot.assemble import make_channel, make_drive, make_physics, packet_steps, settle
from twin.robot.channel import CommandChannel
from twin.robot.kobuki import KobukiProfile, SmootherSpec, VelocitySmoother
from twin.robot.sensors import SensorContext, make_sensors
from twin.robot.sim import Twin, build_twin
from twin.state import PlanarState
from twin.studies.tracking import run_tracking

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


# ------------------------------------------------------------------ the channel
def _arrivals(channel: CommandChannel, until: int, packets: int | None = None, start: int = 0
              ) -> list[tuple[int, tuple]]:
    """(tick, target) each time the firmware's target changes, stepping tick by tick from ``start``."""
    seen = []
    for now in range(start, until):
        if channel.update(now):
            seen.append((now, tuple(channel.target[:2])))
        if packets and now % packets == 0 and channel.packet(now):
            seen.append((now, tuple(channel.target[:2])))
    return seen


def test_a_delay_per_component_moves_each_part_that_late():
    channel = CommandChannel(delay=(3, 7))
    channel.command(2, 0.5, -1.0)
    assert _arrivals(channel, 20) == [(5, (0.5, 0.0)), (9, (0.5, -1.0))]


def test_the_timeout_zeroes_the_command_that_long_after_the_last():
    channel = CommandChannel(delay=(4, 4), timeout=10)
    channel.command(0, 0.3, 0.1)
    channel.command(6, 0.2, 0.0)
    # the last command at 6 arrives at 10; the timeout fires at 16, its zero arrives at 20
    assert _arrivals(channel, 30) == [(4, (0.3, 0.1)), (10, (0.2, 0.0)), (20, (0.0, 0.0))]
    assert channel.next_event(20) is None  # nothing left to do


def test_a_driver_on_the_sensor_clock_sends_on_the_next_packet():
    channel = CommandChannel(forward_on_packet=True, encode=lambda v, w: (v - w, v + w), bias_m=2.0)
    assert not channel.command(3, 0.4, 0.1) and channel.target[:2] == (0.0, 0.0)  # heard, not yet sent
    seen = _arrivals(channel, 12, packets=5, start=3)
    assert seen[0][0] == 5  # waited for the packet at 5, not sent at 3
    assert seen[0][1] == pytest.approx((0.4, 0.1))  # wheel speeds back to (v, omega) through the separation
    assert channel.target.wheels == pytest.approx((0.3, 0.5))


def test_the_smoother_ramps_at_its_acceleration_per_period():
    spec = SmootherSpec(linear_acc_m_s2=1.0, angular_acc_rad_s2=2.0, decel_factor=1.5, rate_Hz=20.0)
    channel = CommandChannel(smoother=VelocitySmoother(spec), smoother_period=25)
    channel.command(0, 0.3, 1.0)
    seen = dict(_arrivals(channel, 200))
    ticks = sorted(seen)
    assert ticks[:3] == [0, 25, 50]  # one output per smoother period, at multiples of it
    # speeding up: 1.0 m/s^2 and 2.0 rad/s^2 for 0.05 s per period, until the command is reached
    for k, tick in enumerate(ticks):
        assert seen[tick][0] == pytest.approx(min(0.3, 0.05 * (k + 1)))
        assert seen[tick][1] == pytest.approx(min(1.0, 0.1 * (k + 1)))


# ------------------------------------------------------------------ building
def test_the_constructor_runs_no_physics(nominal_model):
    physics = make_physics(nominal_model)
    drive = make_drive(physics, None)
    channel = make_channel(physics, None)
    settle(physics, drive)
    before = physics.get_state().copy(), physics.data.qacc.copy(), physics.mj.actuator_gainprm.copy()
    twin = Twin(physics, drive, channel, make_sensors(SensorContext(physics, None, (0.035, 0.035))),
                packet_steps=packet_steps(physics), odometry_radii_m=(0.035, 0.035))
    after = physics.get_state(), physics.data.qacc, physics.mj.actuator_gainprm
    for a, b in zip(before, after, strict=True):
        np.testing.assert_array_equal(a, b)
    assert twin.step_count == 0


def test_twins_of_one_model_share_no_mujoco_model(nominal_model):
    pristine = copy.deepcopy(nominal_model.mj)
    a, b = build_twin(nominal_model), build_twin(nominal_model)
    assert a.mj is not b.mj and a.mj is not nominal_model.mj
    for _ in range(25):  # hard enough to saturate a wheel: the drive rewrites its model's fields
        a.command(1.5, 6.0)
        a.advance(0.02)
    assert a.saturated_steps > 0
    a.mj.body_mass[1] += 1.0  # a live payload on one twin only
    for name in ("actuator_gainprm", "actuator_biasprm", "tendon_armature", "dof_armature", "body_mass"):
        np.testing.assert_array_equal(getattr(nominal_model.mj, name), getattr(pristine, name), err_msg=name)
        np.testing.assert_array_equal(getattr(b.mj, name), getattr(pristine, name), err_msg=name)


# ------------------------------------------------------------------ a sensor in one class and one line
class WheelSpeeds(NamedTuple):
    left_rad_s: float
    right_rad_s: float


class WheelSpeedSensor:
    """A test sensor: the wheels' joint speeds every 7 physics steps, reported 3 steps late."""

    name = "wheel_speeds"
    topic = None
    reading = WheelSpeeds
    period_steps = 7
    delay_steps = 3

    @classmethod
    def make(cls, ctx: SensorContext):
        return cls() if ctx.profile is None else None

    def reset(self, physics, pose: PlanarState) -> None:
        self._last = WheelSpeeds(0.0, 0.0)
        self.samples: list[int] = []

    def sample(self, physics, time_s: float) -> None:
        self.samples.append(round(time_s / physics.timestep_s))
        self._last = WheelSpeeds(*physics.wheel_speeds())

    def read(self) -> WheelSpeeds:
        return self._last


def test_a_new_sensor_is_one_class_and_one_line(nominal_model, monkeypatch):
    monkeypatch.setattr(sensor_list, "SENSORS", [*sensor_list.SENSORS, WheelSpeedSensor.make])
    twin = build_twin(nominal_model)
    kobuki = build_twin(nominal_model, dataclasses.replace(KobukiProfile(), command_latency_s=0.0))
    assert "wheel_speeds" in twin.sensors and "wheel_speeds" not in kobuki.sensors  # its maker decides
    truth = {}
    for step in range(1, 120):  # the truth, step by step: the joints' speeds at each step's end
        twin.command(0.3, 1.0)
        twin.step(1)
        truth[step] = twin.physics.wheel_speeds()
        held = twin.read("wheel_speeds")
        due = [s for s in twin.sensors["wheel_speeds"].samples if s + 3 <= step]
        assert held == (WheelSpeeds(*truth[due[-1]]) if due else WheelSpeeds(0.0, 0.0)), step  # reset's until due
    assert twin.sensors["wheel_speeds"].samples == list(range(7, 120, 7))
    # the same sampling when stepped in long calls (chunks end on its samples, not only on the 50 Hz packets)
    twin.reset()
    twin.command(0.3, 1.0)
    twin.step(119)
    assert twin.sensors["wheel_speeds"].samples == list(range(7, 120, 7))
    np.testing.assert_allclose(twin.read("wheel_speeds"), truth[112], rtol=0, atol=1e-12)  # sampled at 112
    # and through a run: in the trace, the recording and a bag (no topic: left out of the bag)
    result = run_tracking(load_scenario(SCENARIOS / "paper_circle.yaml"), duration_s=1.0, twin=twin,
                          record_bodies=False)
    trace = result.plants["twin"].sensors["wheel_speeds"]
    assert trace.reading is WheelSpeeds and trace.signals.array.shape == (result.t.size, 2)
    assert trace.signals.left_rad_s[0] == 0.0 != trace.signals.left_rad_s[1]  # sampled at 7, due at 10
    assert trace.signals.left_rad_s[-1] != 0.0


@pytest.mark.parametrize("scenario", ["paper_circle.yaml", "kobuki_circle.yaml"])
def test_reset_odometry_zeroes_the_odometry_and_the_heading_and_leaves_the_robot(scenario):
    """kobuki_node's reset_odometry (Twin.reset_odometry): pose and heading from zero at once, the physics
    where it was; the odometry then measures the motion since the reset (its increments, to the encoders'
    resolution and the wheels' slip: measured 2.1e-5 m and 9e-5 rad over 0.5 s at 0.2 m/s)."""
    from twin.robot.build import load_twin
    from twin.studies.tracking import scenario_twin

    spec = load_scenario(SCENARIOS / scenario)
    twin = scenario_twin(spec, load_twin())
    twin.reset()
    for _ in range(100):  # 2 s at 0.2 m/s turning, re-sent at the packet rate (the command times out at 0.6 s)
        twin.command(0.2, 0.3)
        twin.advance(0.02)
    before = twin.ground_truth()
    assert twin.odometry().x > 0.1 and abs(twin.imu().heading_rad) > 0.3
    twin.reset_odometry()
    odo, imu = twin.odometry(), twin.imu()
    assert (odo.x, odo.y, odo.theta) == (0.0, 0.0, 0.0) and imu.heading_rad == 0.0
    assert twin.ground_truth() == before
    for _ in range(25):
        twin.command(0.2, 0.0)
        twin.advance(0.02)
    after = twin.ground_truth()
    moved = np.hypot(after.x - before.x, after.y - before.y)
    odo = twin.odometry()
    assert abs(np.hypot(odo.x, odo.y) - moved) < 1e-4
    assert abs(odo.theta - (after.theta - before.theta)) < 3e-4
    assert abs(twin.imu().heading_rad - (after.theta - before.theta)) < 3e-4
