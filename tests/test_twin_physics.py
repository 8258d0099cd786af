"""The twin's physics against the reduced model's closed forms (docs/model.md)."""

import math

import numpy as np
import pytest

from twin.errors import PhysicsError
from twin.robot.delta import saturated_top_speed_m_s
from twin.robot.sim import Twin, build_twin


def rolling_fraction(twin: Twin) -> float:
    """The rolling radius over the wheel radius, measured from the settled contacts.

    MuJoCo's soft contact lets each wheel sphere sink into the floor, and puts the
    contact point midway through the penetration, so the wheel rolls on a radius
    shortened by half the penetration depth: every steady speed falls short of the
    reduced model's by that fraction (0.16 %; docs/model.md).
    """
    twin.reset()
    d, m = twin.data, twin.mj
    dist = [d.contact[i].dist for i in range(d.ncon)
            if {m.geom(d.contact[i].geom1).name, m.geom(d.contact[i].geom2).name} & {"wheel_left", "wheel_right"}]
    assert len(dist) == 2
    return 1.0 - abs(float(np.mean(dist))) / (2.0 * twin.model.plant.wheel_radius_m)


def integrated_time_constant(twin: Twin, tau_s: float) -> float:
    """The time constant that MuJoCo's implicit integrator realises for a first-order loop of time
    constant tau: its step x+ = x / (1 + h/tau) has the pole of exp(-h / tau_eff), tau_eff = h / ln(1 + h/tau),
    about h/2 (0.6 %) longer."""
    h = twin.model.timestep_s
    return h / math.log1p(h / tau_s)


def step_response(twin: Twin, v_d: float, w_d: float, duration_s: float = 2.0):
    """Ground-truth (t, v, w) at every physics step after a step command at t = 0."""
    twin.reset()
    dt = twin.model.timestep_s
    t, v, w = [0.0], [0.0], [0.0]
    for k in range(int(round(duration_s / dt))):
        if k % 100 == 0:
            twin.command(v_d, w_d)  # refresh, as a ROS node publishing cmd_vel would
        twin.step(1)
        g = twin.ground_truth()
        t.append(g.time_s)
        v.append(g.v)
        w.append(g.omega)
    return np.array(t), np.array(v), np.array(w)


def rise_time(t, y):
    """Time to 63.2 % of the final value (the time constant of a first-order response)."""
    return float(np.interp((1.0 - math.exp(-1.0)) * y[-1], y, t))


@pytest.fixture()
def twin(nominal_model):
    return build_twin(nominal_model)


# Measured (docs/model.md): steady speeds within 1.3e-5 of v_d/delta3 times the rolling fraction,
# rise times within 0.07 % of the integrated time constant. The tolerances are three times that.
STEADY_REL = 4e-5
RISE_REL = 2e-3


@pytest.mark.parametrize("v_d", [0.05, 0.3, 0.6])
def test_straight_step_matches_delta1_delta3(twin, v_d):
    delta = twin.model.delta
    rolling = rolling_fraction(twin)
    t, v, w = step_response(twin, v_d, 0.0)
    assert v[-1] == pytest.approx(rolling * v_d / delta.delta3, rel=STEADY_REL)
    assert rise_time(t, v) == pytest.approx(integrated_time_constant(twin, delta.time_constant_v_s), rel=RISE_REL)


@pytest.mark.parametrize("w_d", [0.1, 1.0, 3.0])
def test_turn_in_place_matches_delta2_delta4(twin, w_d):
    """A sphere wheel contact has no scrub: the yaw channel matches as closely as the forward one.

    (With cylinder wheels the steady rate fell 28 % short at 0.05 rad/s; docs/model.md.)
    """
    delta = twin.model.delta
    rolling = rolling_fraction(twin)
    t, v, w = step_response(twin, 0.0, w_d)
    assert w[-1] == pytest.approx(rolling * w_d / delta.delta4, rel=STEADY_REL)
    assert rise_time(t, w) == pytest.approx(integrated_time_constant(twin, delta.time_constant_omega_s),
                                            rel=RISE_REL)
    assert np.max(np.abs(v)) < 1e-3  # turning in place: no forward speed to speak of


def test_equal_wheel_commands_do_not_yaw(twin):
    twin.command(0.4, 0.0)
    for _ in range(50):
        twin.advance(0.2)
        twin.command(0.4, 0.0)
    g = twin.ground_truth()
    assert g.time_s == pytest.approx(10.0)
    assert abs(g.theta) < 1e-6
    assert abs(g.y) < 1e-6


def test_constant_command_follows_the_unicycle_arc(twin):
    """After the transient, constant (v, w) moves the base on a circle of radius v/w at rate w.

    Two effects tilt the path a little off the heading, and are bounded here:
    the wheels' soft contacts creep sideways under the centripetal load, like a
    tyre's slip angle, and the semi-implicit integrator moves the pose with the
    velocity solved at the start of each step (a lag of w h in heading).
    Measured: 2.9 mrad in all at v = 0.216 m/s, w = 0.69 rad/s (docs/model.md).
    """
    twin.reset(0.3, -0.2, 0.5)
    for _ in range(150):  # 3 s: 17 time constants
        twin.command(0.25, 0.8)
        twin.advance(0.02)
    g0 = twin.ground_truth()
    speed, w = float(np.hypot(*twin.data.qvel[:2])), g0.omega
    samples = []
    for _ in range(150):
        twin.command(0.25, 0.8)
        twin.advance(0.02)
        g = twin.ground_truth()
        samples.append((g.time_s, g.x, g.y, g.theta))
    t, x, y, theta = np.array(samples).T
    np.testing.assert_allclose(theta, g0.theta + w * (t - g0.time_s), atol=1e-6)
    # Algebraic circle fit: x^2 + y^2 + D x + E y + F = 0.
    (D, E, F), *_ = np.linalg.lstsq(np.column_stack([x, y, np.ones_like(x)]), -(x**2 + y**2), rcond=None)
    cx, cy = -D / 2, -E / 2
    radius = math.sqrt(cx**2 + cy**2 - F)
    assert np.max(np.abs(np.hypot(x - cx, y - cy) - radius)) < 1e-6
    assert radius == pytest.approx(speed / w, rel=1e-4)
    # The heading against the path tangent (w > 0: the centre lies to the left).
    tangent = np.arctan2(y - cy, x - cx) + math.pi / 2
    slip = np.angle(np.exp(1j * (tangent - theta)))
    assert np.max(np.abs(slip)) < 4e-3


def _random_drive(twin, seed, seconds, v_max=0.7, w_max=math.pi):
    rng = np.random.default_rng(seed)
    states = []
    t_next = 0.0
    while twin.time_s < seconds - 1e-9:
        if twin.time_s >= t_next - 1e-9:
            cmd = (rng.uniform(-v_max, v_max), rng.uniform(-w_max, w_max))
            t_next += rng.choice([0.1, 0.2, 0.5, 1.0])
        twin.command(*cmd)
        twin.advance(0.02)
        states.append(np.concatenate([twin.data.qpos, twin.data.qvel]))
    return np.array(states)


def test_same_inputs_give_bit_identical_states(nominal_model):
    a = _random_drive(build_twin(nominal_model), seed=7, seconds=5.0)
    b = _random_drive(build_twin(nominal_model), seed=7, seconds=5.0)
    assert np.array_equal(a, b)


def test_random_commands_over_the_full_range_raise_no_warning(nominal_model):
    """0.7 m/s and 180 deg/s are the Kobuki's limits; beyond them too (saturating) runs clean."""
    twin = build_twin(nominal_model)
    _random_drive(twin, seed=11, seconds=30.0)
    assert not twin.data.warning.number.any()
    twin = build_twin(nominal_model)
    _random_drive(twin, seed=12, seconds=10.0, v_max=1.5, w_max=6.0)
    assert twin.saturated_steps > 0
    assert not twin.data.warning.number.any()


def test_fast_path_equals_step_by_step_saturation(nominal_model):
    """The chunked native stepping gives the same states as deciding saturation at every step."""
    def run(step_by_step):
        twin = build_twin(nominal_model)
        rng = np.random.default_rng(3)
        out = []
        for k in range(100):
            if k % 10 == 0:
                cmd = (rng.uniform(-1.5, 1.5), rng.uniform(-6, 6))
            twin.command(*cmd)
            if step_by_step:
                for _ in range(twin.steps_per_odometry):
                    twin.drive._saturated = twin.drive._step_exact()
                    twin.drive._set_native()
                    twin.step_count += 1
            else:
                twin.advance(0.02)
            out.append(twin.data.qpos.copy())
        return np.array(out), twin.saturated_steps

    fast, n_fast = run(False)
    exact, n_exact = run(True)
    assert n_fast == n_exact > 0
    np.testing.assert_allclose(fast, exact, atol=1e-9)


def test_voltage_saturation_caps_the_top_speed(nominal_model):
    for battery in (14.8, 12.0):
        twin = Twin.load(drive_overrides={"battery_V": battery})
        for _ in range(150):
            twin.command(2.0, 0.0)
            twin.advance(0.02)
        g, drive = twin.ground_truth(), twin.drive_state()
        top = saturated_top_speed_m_s(twin.model.plant, twin.model.drive)
        assert drive.saturated
        assert drive.voltage_left_V == drive.voltage_right_V == battery
        assert g.v == pytest.approx(top * rolling_fraction(twin), rel=STEADY_REL)
    # At the motor's rated 12 V the cap is the data sheet's no-load speed, 9960 rpm,
    # within the data sheet's own inconsistency (12 V - R I0 over Ke gives 10216 rpm, +2.6 %).
    datasheet = 9960 * 2 * math.pi / 60 / twin.model.drive.gear_ratio * twin.model.plant.wheel_radius_m
    assert g.v == pytest.approx(datasheet, rel=0.03)
    assert datasheet == pytest.approx(0.736, abs=1e-3)


def test_command_timeout_stops_the_robot(twin):
    twin.command(0.3, 0.0)
    twin.advance(0.58)
    assert twin.commanded == (0.3, 0.0)
    twin.advance(0.04)
    assert twin.commanded == (0.0, 0.0)
    twin.advance(2.0)
    assert abs(twin.ground_truth().v) < 1e-3


def test_odometry_reproduces_ground_truth_on_a_no_slip_path(twin):
    """Within the encoder resolution, plus the documented 0.16 % rolling-radius shortfall."""
    distance = 0.0
    for v_d, w_d, seconds in ((0.3, 0.0, 2.0), (0.2, 0.5, 4.0), (0.25, -0.3, 3.0)):
        for _ in range(int(seconds / 0.02)):
            twin.command(v_d, w_d)
            twin.advance(0.02)
            distance += abs(twin.ground_truth().v) * 0.02
    g, o = twin.ground_truth(), twin.odometry()
    plant = twin.model.plant
    tick_m = twin.model.drive.rad_per_tick * plant.wheel_radius_m
    budget = 2 * tick_m + (1 - rolling_fraction(build_twin(twin.model))) * distance * 1.1
    assert math.hypot(o.x - g.x, o.y - g.y) < budget
    assert abs(o.theta - g.theta) < 2 * tick_m / plant.half_track_m + 0.01 * abs(g.theta)
    # The encoder part alone: odometry equals exact kinematics of the true wheel angles to a tick.
    angles = twin.wheel_angles()
    travelled = 0.5 * plant.wheel_radius_m * (angles[0] + angles[1])
    assert abs(o.time_s - g.time_s) < 1e-12
    assert abs(travelled - distance) < 0.002 * distance


def test_divergence_stops_the_run(twin, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working folder
    twin.command(0.2, 0.0)
    twin.data.qvel[0] = np.nan
    with pytest.raises(PhysicsError, match="t = "):
        twin.advance(0.02)


def test_a_mujoco_warning_stops_the_run(twin, tmp_path, monkeypatch):
    """The base lifted past MuJoCo's 1e10 limit (clear of the ground, so the wheels' voltages stay small and
    the chunk runs natively): mj_step's own check warns (BADQPOS) and resets its data, from which it would go
    on silently; the twin stops with the warning's name."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working folder
    twin.command(0.2, 0.0)
    twin.data.qpos[2] = 1e11
    with pytest.raises(PhysicsError, match="MuJoCo warning mjWARN_BADQPOS at t = "):
        twin.advance(0.02)


def test_saturated_turn_drives_each_wheel_with_its_own_voltage(nominal_model):
    """A spin faster than the battery allows: the right wheel forward at +battery, the left backward at
    -battery. In the differential mode the motors' torques only overcome viscous friction at steady
    state (an energy balance that a left/right mix-up of the voltages breaks); measured within 0.25 %.
    The common mode carries the centripetal force of the centre of mass, which sits behind the axle."""
    twin = build_twin(nominal_model)
    for _ in range(150):
        twin.command(0.0, 12.0)
        twin.advance(0.02)
    drive, limit = twin.drive_state(), nominal_model.drive.battery_V
    assert drive.saturated
    assert drive.voltage_right_V == limit and drive.voltage_left_V == -limit
    assert drive.wheel_speed_right_rad_s > 0 > drive.wheel_speed_left_rad_s
    friction = nominal_model.plant.viscous_friction_N_m_s
    assert drive.torque_right_N_m - drive.torque_left_N_m == pytest.approx(
        friction * (drive.wheel_speed_right_rad_s - drive.wheel_speed_left_rad_s), rel=0.0075)


@pytest.mark.parametrize("every", [1, 10, 250])
def test_ground_truth_heading_does_not_depend_on_how_often_it_is_read(nominal_model, every):
    """5 s at 3 rad/s turns 2.4 times: theta must be the unwrapped angle whether it is read every
    tick, every 10th tick or only at the end."""
    twin = build_twin(nominal_model)
    for k in range(250):
        twin.command(0.0, 3.0)
        twin.advance(0.02)
        if (k + 1) % every == 0:
            theta = twin.ground_truth().theta
    reference = build_twin(nominal_model)
    thetas = []
    for _ in range(250):
        reference.command(0.0, 3.0)
        reference.advance(0.02)
        thetas.append(reference.ground_truth().theta)
    assert np.all(np.diff(thetas) > 0)  # continuous, no jump of 2 pi
    assert theta == thetas[-1]
    assert theta > 3.9 * math.pi  # 12.46 rad: more than the (-pi, pi] a wrapped angle would give
