"""The kobuki drive profile (docs/kobuki.md): the driver's encoding against hand-worked cases from the
protocol's table, the firmware PID against closed forms of a DC motor behind a PI loop, the gyro against
MuJoCo's own heading, the timing against the reported dead time, and the profile with every part switched
off against the paper profile."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tests.conftest import assert_one_line_error, run_cli
from twin.io.scenario import load_scenario, parse_scenario
from twin.robot.kobuki import (
    DEG,
    AccelerationLimiter,
    AccelerationLimits,
    Gyro,
    GyroSpec,
    KobukiOdometry,
    KobukiProfile,
    PidGains,
    decode_wheel_speeds,
    encode_velocity,
    paper_pd_as_wheel_pid,
)
from twin.robot.sim import build_twin
from twin.studies.identification import identify_twin
from twin.studies.tracking import run_tracking

B = 0.23  # kobuki_core's wheel separation ("bias") [m]
#: The profile with every part off: only what is switched on in a test acts.
BARE = KobukiProfile(command_encoding=False, wheel_controller="paper_pd", heading="encoders", sensor_clock=False,
                     command_latency_s=0.0)


# ------------------------------------------------------------------ encoding (hand-worked from the table)
@pytest.mark.parametrize("v,w,expected", [
    (0.2, 0.0, (200, 0)),              # straight: radius 0, speed 1000 v
    (0.2, 5e-5, (200, 0)),             # |w| < eps: still straight
    (-0.1005, 0.0, (-100, 0)),         # 1 mm/s steps, truncated toward zero
    (0.0, 1.0, (115, 1)),              # pure rotation: radius 1, speed 1000 b w / 2
    (0.0, -1.0, (-115, 1)),            # turning clockwise: the speed's sign, not the radius's
    (0.0005, 1.0, (115, 1)),           # |1000 v / w| = 0.5 <= 1: also pure rotation
    (0.2, 0.5, (257, 400)),            # R = 400 mm > 0: outer (right) wheel (400 + 115) 0.5 = 257.5 -> 257
    (0.2, -0.5, (257, -400)),          # R < 0: (R - 115) w = (-515)(-0.5) = 257.5 -> 257
    (-0.2, 0.5, (-257, -400)),         # reversing on a left arc: R < 0, speed -257.5 -> -257
    (0.2, 0.005, (200, 32767)),        # R = 40 m: the radius saturates at 32767 mm; speed (40000 + 115) w
    (0.2, 1e-4, (200, 32767)),         # exactly eps is not below eps: the general case, saturated
    (1e-4, 1.0, (115, 1)),             # v exactly eps: |1000 v / w| = 0.1 <= 1, pure rotation
    (40.0, 0.0, (32767, 0)),           # the speed saturates as a C short too
])
def test_encoding_matches_the_hand_worked_table(v, w, expected):
    assert encode_velocity(v, w, B) == expected


@pytest.mark.parametrize("speed,radius,expected", [
    (200, 0, (0.2, 0.2)),
    (115, 1, (-0.115, 0.115)),
    (-115, 1, (0.115, -0.115)),
    (257, 400, (0.257 * 285 / 515, 0.257)),     # inner left wheel at (R - b/2) / (R + b/2) of the outer
    (257, -400, (0.257, 0.257 * 285 / 515)),    # the mirror: the left wheel is outer
])
def test_firmware_decoding(speed, radius, expected):
    assert decode_wheel_speeds(speed, radius, B) == pytest.approx(expected, abs=1e-12)


def test_radius_saturation_tightens_a_gentle_arc():
    """Asked for 0.005 rad/s at 0.2 m/s (R = 40 m), the base turns on R = 32.767 m: 22 % faster than asked,
    not straighter. The outer wheel runs at the 200 mm/s sent, so w = 0.2 / (32.767 + b/2). Every |w| between
    eps and about v / 32.8 m turns at that rate."""
    left, right = decode_wheel_speeds(*encode_velocity(0.2, 0.005, B), B)
    omega = (right - left) / B
    assert omega == pytest.approx(0.2 / (32.767 + B / 2), rel=1e-12)
    assert omega / 0.005 == pytest.approx(1.22, abs=0.005)
    left, right = decode_wheel_speeds(*encode_velocity(0.2, 0.001, B), B)
    assert (right - left) / B == pytest.approx(omega, rel=1e-12)


@pytest.mark.parametrize("v,w", [(0.1, 0.1), (0.3, -0.7), (-0.2, 0.4), (0.0, 2.0), (0.35, 0.0)])
def test_encoding_round_trip_is_within_the_millimetre_quantisation(v, w):
    left, right = decode_wheel_speeds(*encode_velocity(v, w, B), B)
    assert 0.5 * (left + right) == pytest.approx(v, abs=1.01e-3)
    assert (right - left) / B == pytest.approx(w, abs=1.01e-3 / (B / 2))


def test_encoding_on_the_twin_sends_the_decoded_command(nominal_model):
    twin = build_twin(nominal_model, dataclasses.replace(BARE, command_encoding=True))
    twin.command(0.2, 0.005)
    v, w = twin.commanded
    assert w == pytest.approx(0.2 / (32.767 + B / 2), rel=1e-12) and v == pytest.approx(0.2, abs=1e-3)


# ------------------------------------------------------------------ wheel PID
def _spin(model, profile, seconds, rate=1.0):
    twin = build_twin(model, profile)
    t, rim, yaw_rate = [], [], []
    for _ in range(int(round(seconds / 0.02))):
        twin.command(0.0, rate)
        twin.advance(0.02)
        t.append(twin.time_s)
        rim.append(twin.data.qvel[model.wheel_dof[1]] * model.firmware_radius_m)
        yaw_rate.append(twin.ground_truth().omega)
    return twin, np.array(t), np.array(rim), np.array(yaw_rate)


def _motor_load(model) -> float:
    """Back-EMF plus viscous friction per m/s of rim speed, in volts: (k_b + B_e R / k_a) / r."""
    d = model.drive
    return (d.back_emf_V_s_per_rad + model.plant.viscous_friction_N_m_s / d.torque_per_volt_N_m_per_V) \
        / model.firmware_radius_m


def test_proportional_part_alone_settles_where_the_motor_balance_says(nominal_model):
    """With ki = 0 a spinning wheel settles where kp (target - speed) = load speed: the fraction
    kp / (kp + load). Measured 0.7389 against 0.7390 (0.02 %)."""
    profile = dataclasses.replace(BARE, wheel_controller="pid", pid=PidGains(ki=0.0))
    twin, _, rim, _ = _spin(nominal_model, profile, 3.0)
    kp = twin.drive.gains.kp_V_s_per_m
    target = 1.0 * nominal_model.plant.half_track_m
    assert rim[-1] / target == pytest.approx(kp / (kp + _motor_load(nominal_model)), rel=1e-3)


def test_integral_part_creeps_with_the_predicted_time_constant(nominal_model):
    """kobuki issues 395/397: a 1 rad/s spin reaches about 0.7 quickly, then creeps to 1.0 over seconds. The
    creep is the PI loop's slow pole, (kp + load) / ki: predicted 2.706 s, measured 2.701 s."""
    profile = dataclasses.replace(BARE, wheel_controller="pid")
    twin, t, rim, yaw_rate = _spin(nominal_model, profile, 12.0)
    target = 1.0 * nominal_model.plant.half_track_m
    si = twin.drive.gains
    assert 0.6 < np.interp(0.3, t, yaw_rate) < 0.85  # fast to about 0.7 (measured 0.77)
    assert yaw_rate[-1] > 0.98                        # and to 1.0 in the end (measured 0.995)
    assert np.all(np.diff(yaw_rate[t > 0.3]) > -1e-3)  # a creep, not an overshoot
    late = (t > 1.0) & (t < 10.0)
    tau = -1.0 / np.polyfit(t[late], np.log(1.0 - rim[late] / target), 1)[0]
    assert tau == pytest.approx((si.kp_V_s_per_m + _motor_load(nominal_model)) / si.ki_V_per_m, rel=1e-2)


def test_gain_mapping_follows_the_stated_units(nominal_model):
    """Error in mm/s, output in 1/32767 of the battery, integral summed and derivative differenced per tick."""
    si = PidGains(kp=100, ki=0.1, kd=2, rate_Hz=500).si(14.8)
    volts_per_mm_s = 14.8 / 32767
    assert si.kp_V_s_per_m == pytest.approx(100 * volts_per_mm_s * 1000)
    assert si.ki_V_per_m == pytest.approx(0.1 * 500 * volts_per_mm_s * 1000)
    assert si.kd_V_s2_per_m == pytest.approx(2 / 500 * volts_per_mm_s * 1000)
    back = PidGains.from_si(si, 14.8, 500)
    assert (back.kp, back.ki, back.kd) == pytest.approx((100, 0.1, 2))


def test_pid_without_integral_mapped_to_the_papers_pd_gives_the_paper_delta(nominal_model):
    """The paper's PD is one PD per wheel (kPR = kPT d, kDR = kDT d). As the firmware's PID with ki = 0 it
    identifies to the paper profile's delta within 1 %: measured -0.96 % on delta1/delta2 (the PID's P is
    sampled and held, the paper's is integrated implicitly: one 2 ms step of the 176 ms time constant) and
    0.004 % on delta3/delta4."""
    d = nominal_model.drive
    si = paper_pd_as_wheel_pid(d.kPT, d.kDT, d.kPR, d.kDR, nominal_model.plant.half_track_m)
    pid = build_twin(nominal_model, dataclasses.replace(BARE, wheel_controller="pid"), pid_override=si)
    on_pid = identify_twin(twin=pid, starts=2, duration_s=30.0).result.delta.as_dict()
    on_paper = identify_twin(twin=build_twin(nominal_model), starts=2, duration_s=30.0).result.delta.as_dict()
    for key in on_paper:
        assert on_pid[key] == pytest.approx(on_paper[key], rel=1e-2), key
    assert on_pid["delta3"] == pytest.approx(on_paper["delta3"], rel=2e-4)


def test_paper_pd_per_wheel_needs_the_papers_gain_ratio():
    from twin.errors import ConfigError

    with pytest.raises(ConfigError, match="kPR"):
        paper_pd_as_wheel_pid(100.0, 20.0, 12.0, 2.3, 0.115)


# ------------------------------------------------------------------ gyro
def test_gyro_without_noise_or_bias_is_the_ground_truth_heading(nominal_model):
    """Zero noise and bias: the gyro heading, at every packet of a 30 s spin at 1 rad/s and of a slalom,
    equals MuJoCo's yaw within the 0.01 deg quantisation (measured 2.5e-5 rad with the quantisation off)."""
    spec = GyroSpec(noise_density_rad_s_sqrt_Hz=0.0)
    twin = build_twin(nominal_model, dataclasses.replace(BARE, heading="gyro", gyro=spec))
    for command in (lambda k: (0.0, 1.0), lambda k: (0.1, 1.5 * math.sin(0.01 * k))):
        twin.reset(0.0, 0.0, 0.3)
        worst = 0.0
        for k in range(1500):
            twin.command(*command(k))
            twin.advance(0.02)
            truth = twin.ground_truth().theta
            worst = max(worst, abs(twin.odometry().theta - truth), abs(twin.imu()[0] - truth))
        assert worst <= 0.5 * spec.angle_resolution_rad + 5e-5


def test_gyro_bias_drifts_the_heading_at_the_bias_rate(nominal_model):
    spec = GyroSpec(noise_density_rad_s_sqrt_Hz=0.0, bias_rad_s=0.01 * DEG)
    twin = build_twin(nominal_model, dataclasses.replace(BARE, heading="gyro", gyro=spec))
    twin.advance(60.0)  # at rest
    assert twin.odometry().theta - twin.ground_truth().theta == pytest.approx(0.6 * DEG, abs=spec.angle_resolution_rad)


def test_gyro_noise_integrates_to_the_angle_random_walk():
    """White rate noise of density N integrates to an angle whose variance grows as N^2 t (200 seeds)."""
    density = 0.03 * DEG
    finals = []
    for seed in range(200):
        gyro = Gyro(GyroSpec(noise_density_rad_s_sqrt_Hz=density, angle_resolution_rad=0.0, seed=seed), 0.002)
        for _ in range(5000):  # 10 s
            gyro.sample(0.0)
        finals.append(gyro.angle_rad)
    # the sample standard deviation of 200 draws is within about 10 % of the true one (2 sigma)
    assert np.std(finals) == pytest.approx(density * math.sqrt(10.0), rel=0.12)


def test_gyro_saturates_above_its_full_scale():
    """The default range is the L3G4200D's 250 deg/s (4.36 rad/s, above anything the base does); the
    specification's 110 deg/s as a hard limit, and half the excess measured, as set."""
    default = Gyro(GyroSpec(noise_density_rad_s_sqrt_Hz=0.0), 0.002)
    assert default.measure(5.0) == pytest.approx(250 * DEG) and default.measure(3.0) == 3.0
    gyro = Gyro(GyroSpec(noise_density_rad_s_sqrt_Hz=0.0, full_scale_rad_s=110 * DEG), 0.002)
    assert gyro.measure(3.0) == pytest.approx(110 * DEG)
    assert gyro.measure(-3.0) == pytest.approx(-110 * DEG)
    half = Gyro(GyroSpec(noise_density_rad_s_sqrt_Hz=0.0, full_scale_rad_s=110 * DEG, over_range_gain=0.5), 0.002)
    assert half.measure(3.0) == pytest.approx(110 * DEG + 0.5 * (3.0 - 110 * DEG))
    assert gyro.measure(1.0) == 1.0


def test_gyro_is_deterministic_for_a_seed(nominal_model):
    runs = []
    for _ in range(2):
        twin = build_twin(nominal_model, dataclasses.replace(BARE, heading="gyro"))
        twin.command(0.0, 0.5)
        twin.advance(2.0)
        runs.append(twin.odometry().theta)
    assert runs[0] == runs[1]


# ------------------------------------------------------------------ sensor clock and odometry
def test_odometry_survives_the_16_bit_counters():
    """Encoder counts and the millisecond timestamp wrap at 65536; the driver's short arithmetic does not care."""
    per_tick = 0.002436916871363930
    odo = KobukiOdometry(per_tick, 0.035, 0.035, 0.115, use_gyro=False, sensor_clock=True)
    angle = 65530 * per_tick + 1e-9
    odo.reset(angle, angle, 0.0, 0.0, 0.0, time_s=65.52)
    step = 20 * per_tick  # 20 ticks in 20 ms on both wheels: straight at 20 * per_tick * r / 0.02 m/s
    state = odo.update(angle + step, angle + step, 65.54)
    assert state.v == pytest.approx(20 * per_tick * 0.035 / 0.020, rel=1e-12)
    assert state.omega == 0.0


def test_commands_wait_for_the_next_packet_and_the_latency(nominal_model):
    """kobuki issue 389 reports about 200 ms from a command to the first odometry change. The twin's default
    latency (170 ms) plus the wait for the next packet (20 ms) plus one odometry period makes exactly that;
    without latency and packets the first change is in the first period."""
    def first_change(profile):
        twin = build_twin(nominal_model, profile)
        twin.advance(1.0)
        start = twin.time_s
        for _ in range(50):
            twin.command(0.2, 0.0)
            twin.advance(0.02)
            if twin.odometry().v != 0.0:
                return twin.time_s - start
        return None

    assert first_change(KobukiProfile()) == pytest.approx(0.200, abs=1e-9)
    assert first_change(dataclasses.replace(KobukiProfile(), command_latency_s=0.0)) == pytest.approx(0.040, abs=1e-9)
    assert first_change(dataclasses.replace(BARE, wheel_controller="pid")) == pytest.approx(0.020, abs=1e-9)


def test_the_limiter_ramps_at_the_drivers_defaults(nominal_model):
    """kobuki_core's limiter: +0.5 m/s^2 up, -0.6 m/s^2 down, on each packet (every 20 ms)."""
    twin = build_twin(nominal_model, dataclasses.replace(BARE, acceleration_limiter=True, sensor_clock=True))
    seen = []
    for _ in range(25):
        twin.command(0.5, 0.0)
        twin.advance(0.02)
        seen.append(twin.commanded[0])
    assert np.diff(seen) == pytest.approx(np.full(24, 0.5 * 0.02), abs=1e-12)
    twin.command(0.0, 0.0)
    twin.advance(0.02)
    assert seen[-1] - twin.commanded[0] == pytest.approx(0.6 * 0.02, abs=1e-12)


def test_limiter_treats_faster_backwards_as_deceleration():
    """kobuki_core issue 52: going faster backwards is limited by the deceleration limit."""
    limiter = AccelerationLimiter(AccelerationLimits())
    assert limiter.limit(-1.0, 0.0, 0.1) == pytest.approx((-0.06, 0.0))


# ------------------------------------------------------------------ the profile as a whole
def _scenario(**drive):
    text = {"duration_s": 20, "trajectory": {"type": "circle", "radius_m": 1.0, "omega_rad_s": 0.1},
            "initial_pose": {"x_m": 0.0, "y_m": -0.05, "theta_rad": 0.0}, "odometry": {"wheel_radius": "calibrated"}}
    if drive:
        text["drive"] = drive
    return parse_scenario(text, name="k")


def test_kobuki_with_every_part_off_is_the_paper_profile():
    """Same physics, same odometry: the paper profile's run and the bare kobuki profile's agree to rounding
    (the kobuki profile steps one 2 ms step at a time; measured 1e-15 m)."""
    bare = {"profile": "kobuki", "command_encoding": False, "wheel_controller": "paper_pd", "heading": "encoders",
            "sensor_clock": False, "command_latency_s": 0.0}
    paper = run_tracking(_scenario(), record_bodies=False).plants["twin"]
    kobuki = run_tracking(_scenario(**bare), record_bodies=False).plants["twin"]
    np.testing.assert_allclose(kobuki.pose.array, paper.pose.array, rtol=0, atol=1e-9)
    np.testing.assert_allclose(kobuki.measured_pose.array, paper.measured_pose.array, rtol=0, atol=1e-9)


def test_scenario_defaults_and_latency():
    scenario = _scenario(profile="kobuki")
    assert scenario.drive.kobuki == KobukiProfile()
    assert scenario.drive.latency_s == 0.17
    assert _scenario().drive.latency_s == 0.0 and _scenario().drive.kobuki is None


def test_project_kobuki_scenarios_load():
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent / "scenarios"
    for name in ("kobuki_circle.yaml", "kobuki_spin.yaml"):
        assert load_scenario(root / name).drive.profile == "kobuki"


BASE = """duration_s: 1
trajectory: {type: circle, radius_m: 1.0, omega_rad_s: 0.1}
drive:
  profile: kobuki
  heading: gyro
"""


@pytest.mark.parametrize("old,new,fragments", [
    ("profile: kobuki", "profile: paper", ("drive.heading", "only with drive.profile: kobuki")),
    ("heading: gyro", "heading: compass", ("drive.heading", "must be one of")),
    ("heading: gyro", "wheel_controller: pi", ("drive.wheel_controller", "must be one of")),
    ("heading: gyro", "pid: {ki: -1}", ("drive.pid.ki", "must be in [0, 100000]")),
    ("heading: gyro", "pid: {rate_Hz: 300}", ("drive.pid.rate_Hz", "whole number")),
    ("heading: gyro", "pid: {rate_Hz: 1000}", ("drive.pid.rate_Hz", "must be in [1, 500]")),
    ("heading: gyro", "gyro: {full_scale_rad_s: 0}", ("drive.gyro.full_scale_rad_s", "(0, 100]")),
    ("heading: gyro", "gyro: {noise: 1}", ("drive.gyro.noise", "unknown key")),
    ("heading: gyro", "acceleration_limits: {linear_acc_m_s2: 1e9}", ("drive.acceleration_limits.linear_acc_m_s2",)),
    ("heading: gyro", "command_latency_s: 0.001", ("drive.command_latency_s", "whole number")),
    ("heading: gyro", "command_encoding: 1", ("drive.command_encoding", "true or false")),
])
def test_bad_kobuki_drive_sections(tmp_path, old, new, fragments):
    assert old in BASE
    path = tmp_path / "s.yaml"
    path.write_text(BASE.replace(old, new, 1))
    assert_one_line_error(run_cli("run", str(path), "--out", str(tmp_path)), *fragments)
    assert not list(tmp_path.glob("*.npz"))


# ------------------------------------------------------------------ the two-time-constant reduced model
def test_second_order_model_with_its_zero_on_a_pole_is_the_first_order_model():
    """An independent check of the exact discretisation: T_z = T_1 cancels a pole, leaving the paper's model,
    which twin.reduced.identify.simulate integrates in closed form (measured 2e-15)."""
    from twin.reduced.excitation import ExcitationSpec, generate
    from twin.reduced.identify import simulate
    from twin.reduced.record import VelocityRecord
    from twin.reduced.second_order import simulate_second_order

    t, v, w = generate(ExcitationSpec(kind="multisine", duration_s=20.0, seed=1))
    record = VelocityRecord(t, v, w, np.zeros_like(v), np.zeros_like(w))
    first = simulate(t, v, 0.176, 0.862, 0.0, "mean")
    np.testing.assert_allclose(simulate_second_order(record, "v", 0.862, 0.05, 0.176, 0.05), first,
                               rtol=0, atol=1e-13)


def test_two_time_constants_capture_the_pid_where_one_cannot(nominal_model):
    """On the PID (no latency, no encoding), the first-order model finds only the fast P part (tau 9 ms) and
    predicts held-out steps poorly (measured 84.6 / 82.5 %); the two-time-constant model predicts them
    (97.3 / 98.2 %) and its constants are the PI loop's: the slow pole is the creep (kp + load) / ki
    (fitted 2.64 / 2.70 s, predicted 2.71 s), and T_z / T_2 the fast fraction kp / (kp + load) (0.741 / 0.741
    against 0.739)."""
    from twin.reduced.excitation import ExcitationSpec
    from twin.reduced.identify import identify, validate
    from twin.reduced.second_order import fit_second_order
    from twin.studies.excitation_run import run_excitation

    twin = build_twin(nominal_model, dataclasses.replace(BARE, wheel_controller="pid"))
    fit = run_excitation(twin, ExcitationSpec(kind="multisine", duration_s=60.0, seed=0)).record
    held = run_excitation(twin, ExcitationSpec(kind="steps", duration_s=60.0, seed=1)).record
    first = validate(held, identify(fit, starts=2).delta)
    assert max(first.fit_v_percent, first.fit_omega_percent) < 87.0
    si, load = twin.drive.gains, _motor_load(nominal_model)
    for channel in ("v", "omega"):
        two = fit_second_order(held, channel, fit_on=fit)
        assert two.fit_percent > 96.0, channel
        assert two.t2_s == pytest.approx((si.kp_V_s_per_m + load) / si.ki_V_per_m, rel=0.04), channel
        assert two.tz_s / two.t2_s == pytest.approx(si.kp_V_s_per_m / (si.kp_V_s_per_m + load), rel=0.01), channel
        assert two.gain == pytest.approx(1.0, abs=0.006), channel  # the integral: no steady-state error


def test_the_velocity_smoother_ramps_at_its_limits_at_20_Hz(nominal_model):
    """The bringup's smoother in front of the driver: a 1 rad/s spin command reaches the firmware as a staircase
    of 50 ms steps rising 2 rad/s^2 x 50 ms = 0.1 rad/s each; commanded back to zero, it falls 1.5 times
    faster (0.15 rad/s a step); and off, the firmware gets the command at once."""
    bare = dataclasses.replace(KobukiProfile(), command_encoding=False, sensor_clock=False, command_latency_s=0.0,
                               wheel_controller="paper_pd", heading="encoders", velocity_smoother=True)
    twin = build_twin(nominal_model, bare)
    seen = []
    for _ in range(40):  # 0.8 s at the controller's 50 Hz
        twin.command(0.0, 1.0)
        twin.advance(0.02)
        seen.append(twin.commanded[1])
    # the smoother publishes at the 2 ms steps 0, 25, 50, ...: after k advances (steps 0 .. 10 k - 1) it has
    # published (10 k - 1) // 25 + 1 times
    expected = [min(0.1 * ((10 * k - 1) // 25 + 1), 1.0) for k in range(1, 41)]
    np.testing.assert_allclose(seen, expected, atol=1e-12)
    falling = []
    for _ in range(10):
        twin.command(0.0, 0.0)
        twin.advance(0.05)
        falling.append(twin.commanded[1])
    np.testing.assert_allclose(falling[:6], [1.0 - 0.15 * (k + 1) for k in range(6)], atol=1e-12)
    assert falling[-1] == 0.0
    direct = build_twin(nominal_model, dataclasses.replace(bare, velocity_smoother=False))
    direct.command(0.0, 1.0)
    direct.advance(0.02)
    assert direct.commanded[1] == 1.0
