"""The physics-derived delta: closed forms and the sign claims of docs/model.md."""

import dataclasses

import numpy as np
import pytest

from twin.delta import analytic_delta, saturated_top_speed_m_s
from twin.errors import ConfigError
from twin.params import DriveParams, PlantParams


def _plant(**kw):
    base = dict(mass_kg=5.0, yaw_inertia_kg_m2=0.07, wheel_radius_m=0.035, half_track_m=0.115,
                wheel_inertia_kg_m2=0.0018, viscous_friction_N_m_s=0.005)
    base.update(kw)
    return PlantParams(**base)


def _drive(**kw):
    base = dict(motor_torque_constant_N_m_per_A=0.011, motor_back_emf_V_s_per_rad=0.011,
                motor_resistance_ohm=1.55, gear_ratio=49.6, gearbox_efficiency=0.9,
                encoder_ticks_per_motor_rev=52, battery_V=14.8, kPT=100.0, kDT=20.0, kPR=11.5, kDR=2.3,
                cmd_vel_timeout_s=0.6, odometry_rate_Hz=50.0)
    base.update(kw)
    return DriveParams(**base)


def test_delta_matches_the_wheel_and_chassis_balance():
    """Recompute delta from the balance at one wheel, written out independently of twin/delta.py."""
    p, d = _plant(), _drive()
    ka = d.motor_torque_constant_N_m_per_A * d.gear_ratio * d.gearbox_efficiency
    kb = d.motor_back_emf_V_s_per_rad * d.gear_ratio
    R, r, h = d.motor_resistance_ohm, p.wheel_radius_m, p.half_track_m
    # Forward: (I_w + m r^2/2) dv/dt * (1/r) ... written as force balance on the robot
    # in m/s units: sum over two wheels, divided by the command gain.
    inertia_v = p.wheel_inertia_kg_m2 + p.mass_kg * r**2 / 2
    damp = p.viscous_friction_N_m_s + ka * kb / R
    gain_v = ka * r * d.kPT / R
    inertia_w = p.wheel_inertia_kg_m2 + r**2 * p.yaw_inertia_kg_m2 / (2 * h**2)
    gain_w = ka * r * d.kPR / (R * h)
    expected = (inertia_v / gain_v + d.kDT / d.kPT, inertia_w / gain_w + d.kDR / d.kPR,
                1 + damp / gain_v, 1 + damp / gain_w)
    np.testing.assert_allclose(analytic_delta(p, d).as_array(), expected, rtol=1e-12)


def test_positive_physics_gives_delta3_and_delta4_above_one():
    """The paper's Table 2 has delta3 = 0.87, delta4 = 0.25: no positive physical parameters give that."""
    rng = np.random.default_rng(1)
    for _ in range(500):
        p = _plant(mass_kg=rng.uniform(0.5, 50), yaw_inertia_kg_m2=rng.uniform(0.001, 5),
                   wheel_radius_m=rng.uniform(0.01, 0.3), half_track_m=rng.uniform(0.05, 1),
                   wheel_inertia_kg_m2=rng.uniform(1e-6, 0.1), viscous_friction_N_m_s=rng.uniform(0, 1))
        d = _drive(kPT=rng.uniform(0.1, 1e4), kPR=rng.uniform(0.1, 1e4), kDT=rng.uniform(0, 100),
                   kDR=rng.uniform(0, 100), gearbox_efficiency=rng.uniform(0.1, 1))
        delta = analytic_delta(p, d)
        assert delta.delta3 > 1 and delta.delta4 > 1
        assert delta.delta1 > 0 and delta.delta2 > 0


def test_per_wheel_gains_give_equal_channel_gains():
    """kPR = d kPT is one PD loop per wheel; then the two channels have the same static gain."""
    p = _plant()
    d = _drive(kPT=80.0, kPR=80.0 * p.half_track_m)
    delta = analytic_delta(p, d)
    assert delta.delta3 == pytest.approx(delta.delta4, rel=1e-12)


def test_heavier_robot_has_larger_delta1_only():
    p, d = _plant(), _drive()
    light, heavy = analytic_delta(p, d), analytic_delta(dataclasses.replace(p, mass_kg=p.mass_kg + 5), d)
    assert heavy.delta1 > light.delta1
    assert (heavy.delta2, heavy.delta3, heavy.delta4) == (light.delta2, light.delta3, light.delta4)


def test_negative_d_gain_beyond_the_inertia_is_rejected():
    with pytest.raises(ConfigError, match="kDT .* unstable"):
        analytic_delta(_plant(), _drive(kDT=-50.0))
    with pytest.raises(ConfigError, match="kDR .* unstable"):
        analytic_delta(_plant(), _drive(kDR=-50.0))


def test_top_speed_closed_form():
    """At full voltage the wheel settles where motor torque equals viscous friction."""
    p, d = _plant(viscous_friction_N_m_s=0.0), _drive()
    # Without friction the wheel runs at V / k_b exactly.
    assert saturated_top_speed_m_s(p, d) == pytest.approx(d.battery_V / d.back_emf_V_s_per_rad * p.wheel_radius_m)
