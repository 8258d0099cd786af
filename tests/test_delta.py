"""The physics-derived delta: closed forms and the sign claims of docs/model.md."""

import dataclasses

import numpy as np
import pytest

from twin.errors import ConfigError
from twin.robot.delta import analytic_delta, saturated_top_speed_m_s
from twin.robot.params import DriveParams, PlantParams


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


def per_wheel_model(p: PlantParams, d: DriveParams) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of d/dt (v, w) = A (v, w) + B (v_d, w_d), from the equations of each wheel and the chassis.

    An independent derivation of the reduced model: no channel formula, but the per-wheel balance
    I_w q_i'' = tau_i - B_e q_i' - F_i r, the motor tau_i = k_a/R_a (V_i - k_b q_i'), the chassis
    m v' = F_l + F_r and I_z w' = d (F_r - F_l), and the firmware's PD law on (v, w) mixed to
    V_l = u_v - u_w, V_r = u_v + u_w; solved as a 2 x 2 linear system in the wheel speeds.
    """
    ka = d.motor_torque_constant_N_m_per_A * d.gear_ratio * d.gearbox_efficiency
    kb = d.motor_back_emf_V_s_per_rad * d.gear_ratio
    g = ka / d.motor_resistance_ohm
    r, h = p.wheel_radius_m, p.half_track_m
    Tv = np.array([[r / 2, r / 2]])            # v = Tv q'
    Tw = np.array([[-r / (2 * h), r / (2 * h)]])  # w = Tw q'
    Sv, Sw = np.ones((2, 1)), np.array([[-1.0], [1.0]])
    # M q'' = -C q' + E (v_d, w_d)
    M = (p.wheel_inertia_kg_m2 * np.eye(2) + r * 0.5 * (p.mass_kg * Sv @ Tv + (p.yaw_inertia_kg_m2 / h) * Sw @ Tw)
         + g * (d.kDT * Sv @ Tv + d.kDR * Sw @ Tw))
    C = (p.viscous_friction_N_m_s + g * kb) * np.eye(2) + g * (d.kPT * Sv @ Tv + d.kPR * Sw @ Tw)
    E = g * np.hstack([d.kPT * Sv, d.kPR * Sw])
    T = np.vstack([Tv, Tw])
    Minv = np.linalg.inv(M)
    return -T @ Minv @ C @ np.linalg.inv(T), T @ Minv @ E


def test_delta_matches_the_per_wheel_equations():
    """delta from the channel formulas equals delta from the per-wheel system, for random robots."""
    rng = np.random.default_rng(4)
    for _ in range(50):
        p = _plant(mass_kg=rng.uniform(1, 30), yaw_inertia_kg_m2=rng.uniform(0.01, 1),
                   wheel_radius_m=rng.uniform(0.02, 0.2), half_track_m=rng.uniform(0.05, 0.5),
                   wheel_inertia_kg_m2=rng.uniform(1e-5, 0.01), viscous_friction_N_m_s=rng.uniform(0, 0.1))
        d = _drive(kPT=rng.uniform(10, 500), kPR=rng.uniform(1, 100), kDT=rng.uniform(0, 50), kDR=rng.uniform(0, 10))
        A, B = per_wheel_model(p, d)
        assert abs(A[0, 1]) + abs(A[1, 0]) + abs(B[0, 1]) + abs(B[1, 0]) < 1e-9 * np.abs(A).max()  # decoupled
        delta1, delta2 = 1 / B[0, 0], 1 / B[1, 1]
        expected = (delta1, delta2, -A[0, 0] * delta1, -A[1, 1] * delta2)
        np.testing.assert_allclose(analytic_delta(p, d).as_array(), expected, rtol=1e-10)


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
