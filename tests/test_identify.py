"""The identifier on synthetic data: exact discretisation, Jacobian, round trips, the paper's protocol."""

import numpy as np
import pytest

from twin.errors import ConfigError
from twin.firstorder import simulate
from twin.identify import equation_error, identify, paper_starts, validate
from twin.reduced import Delta, ReducedPlant, ReducedState
from twin.velocity_record import VelocityRecord

NOMINAL = Delta(0.2043, 0.2046, 1.1595, 1.1595)
PIONEER = Delta(0.5338, 0.2168, 0.9560, 1.0590)  # literature.md, Pioneer 3-DX without laser (theta1, theta2, theta4, theta6)


def synthetic(delta, seed, duration=60.0, rate=50.0, noise=(0.003, 0.01), t=None, measurement="mean"):
    rng = np.random.default_rng(seed)
    if t is None:
        t = np.arange(int(duration * rate) + 1) / rate
    hold = np.searchsorted(np.arange(0, t[-1] + 2, 1.0), t, side="right")
    levels_v, levels_w = rng.uniform(-0.4, 0.4, hold.max() + 1), rng.uniform(-1.5, 1.5, hold.max() + 1)
    u, w = levels_v[hold], levels_w[hold]
    v = np.r_[0.0, simulate(t, u, delta.time_constant_v_s, 1 / delta.delta3, 0.0, measurement)]
    om = np.r_[0.0, simulate(t, w, delta.time_constant_omega_s, 1 / delta.delta4, 0.0, measurement)]
    v[1:] += rng.normal(0, noise[0], v.size - 1)
    om[1:] += rng.normal(0, noise[1], om.size - 1)
    return VelocityRecord(t, u, w, v, om, source="synthetic")


def test_zoh_solution_is_exact():
    """Against the closed-form step response, sampled instantly and as interval means."""
    t = np.linspace(0, 2, 101)
    u = np.ones_like(t)
    tau, gain = 0.3, 0.8
    y = simulate(t, u, tau, gain, 0.1, "instant")
    np.testing.assert_allclose(y, gain + (0.1 - gain) * np.exp(-t[1:] / tau), rtol=1e-13)
    ym = simulate(t, u, tau, gain, 0.1, "mean")
    # mean over (t_k, t_k+1] of the exact response
    h = t[1] - t[0]
    exact = gain + (0.1 - gain) * tau / h * (np.exp(-t[:-1] / tau) - np.exp(-t[1:] / tau))
    np.testing.assert_allclose(ym, exact, rtol=1e-12)


def test_uneven_sampling_matches_a_step_by_step_loop():
    rng = np.random.default_rng(0)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.005, 0.04, 1999)])
    u = rng.uniform(-1, 1, t.size)
    tau, gain = 0.2, 0.86
    x, ref = 0.05, []
    for k in range(t.size - 1):
        a = np.exp(-(t[k + 1] - t[k]) / tau)
        x = a * x + (1 - a) * gain * u[k]
        ref.append(x)
    np.testing.assert_allclose(simulate(t, u, tau, gain, 0.05, "instant"), ref, rtol=1e-11, atol=1e-14)


@pytest.mark.parametrize("measurement", ["mean", "instant"])
@pytest.mark.parametrize("even", [True, False])
def test_analytic_sensitivities_equal_finite_differences(measurement, even):
    rng = np.random.default_rng(1)
    t = np.arange(0, 30, 0.02) if even else np.cumsum(np.r_[0.0, rng.uniform(0.01, 0.03, 1499)])
    u = np.repeat(rng.uniform(-1, 1, 40), 40)[: t.size]
    tau, gain, eps = 0.18, 0.86, 1e-6
    _, s_tau, s_gain = simulate(t, u, tau, gain, 0.1, measurement, sensitivities=True)
    fd_tau = (simulate(t, u, tau + eps, gain, 0.1, measurement) - simulate(t, u, tau - eps, gain, 0.1, measurement)) / (2 * eps)
    fd_gain = (simulate(t, u, tau, gain + eps, 0.1, measurement) - simulate(t, u, tau, gain - eps, 0.1, measurement)) / (2 * eps)
    np.testing.assert_allclose(s_tau, fd_tau, atol=1e-7 * np.abs(fd_tau).max())
    np.testing.assert_allclose(s_gain, fd_gain, atol=1e-7 * np.abs(fd_gain).max())


def test_reduced_plant_velocities_are_the_zoh_solution():
    plant = ReducedPlant(NOMINAL, ReducedState())
    t = np.arange(0, 2.02, 0.02)
    v = [0.0]
    for _ in range(t.size - 1):
        v.append(plant.advance(0.3, 0.0, 0.02).v)
    np.testing.assert_allclose(v[1:], simulate(t, np.full(t.size, 0.3), NOMINAL.time_constant_v_s,
                                               1 / NOMINAL.delta3, 0.0, "instant"), rtol=1e-12)


def test_paper_starts_are_in_the_unit_interval_and_follow_the_truncated_normal():
    starts = np.array([s.as_array() for s in paper_starts(5000, seed=3)])
    assert np.all((starts > 0) & (starts < 1))
    # N(1, 1) truncated to (0, 1): density rises toward 1; its mean is 1 - phi(0)-phi(-1) / (Phi(0)-Phi(-1)) = 0.5398.
    assert starts.mean() == pytest.approx(0.5398, abs=0.01)
    assert np.array_equal(starts[:4], np.array([s.as_array() for s in paper_starts(4, seed=3)]))


@pytest.mark.parametrize("truth", [NOMINAL, PIONEER], ids=["twin-like", "pioneer-3dx"])
def test_round_trip_recovers_delta_within_the_reported_interval(truth):
    result = identify(synthetic(truth, seed=5), starts=4, seed=0)
    for key in ("delta1", "delta2", "delta3", "delta4"):
        lo, hi = result.ci95[key]
        assert lo < getattr(truth, key) < hi, key
        assert hi - lo < 0.02 * getattr(truth, key)  # and the interval is informative
    assert not result.warnings


def test_confidence_intervals_have_their_nominal_coverage():
    """Over 40 noisy records, about 95 % of the intervals contain the truth."""
    inside = []
    for seed in range(40):
        result = identify(synthetic(PIONEER, seed=100 + seed, duration=20.0), starts=1, seed=seed)
        inside += [result.ci95[k][0] < getattr(PIONEER, k) < result.ci95[k][1] for k in result.ci95]
    coverage = np.mean(inside)
    assert 0.88 <= coverage <= 1.0, coverage


def test_every_start_converges_to_the_same_optimum():
    result = identify(synthetic(NOMINAL, seed=2), starts=10, seed=4)
    values = np.array([s.identified.as_array() for s in result.starts])
    assert np.max(np.abs(values / values.mean(axis=0) - 1)) < 1e-6
    assert all(s.iterations > 0 and s.seconds > 0 for s in result.starts)


def test_uneven_sampling_round_trip():
    rng = np.random.default_rng(8)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.01, 0.03, 2999)])
    result = identify(synthetic(PIONEER, seed=9, t=t), starts=2, seed=1)
    for key in result.ci95:
        assert result.ci95[key][0] < getattr(PIONEER, key) < result.ci95[key][1], key


def test_equation_error_is_close_but_biased_by_the_interval_mean():
    """Noise-free, instantly sampled: the equation-error estimate is within 1 %; with odometry-style
    interval means it lags by half a sample and reads that lag as extra inertia."""
    exact = equation_error(synthetic(PIONEER, seed=3, noise=(0, 0), measurement="instant"))
    np.testing.assert_allclose(exact.as_array(), PIONEER.as_array(), rtol=0.01)
    lagged = equation_error(synthetic(PIONEER, seed=3, noise=(0, 0), measurement="mean"))
    assert lagged.delta1 > exact.delta1


def test_poor_excitation_is_flagged():
    """A command far slower than the time constant shows only the static gain: delta1 is unresolved."""
    t = np.arange(0, 60, 0.02)
    u = 0.3 * np.sin(2 * np.pi * 0.01 * t)
    w = 0.5 * np.sin(2 * np.pi * 0.012 * t)
    rng = np.random.default_rng(0)
    v = np.r_[0.0, simulate(t, u, 0.2, 1 / 1.2, 0.0)] + np.r_[0.0, rng.normal(0, 0.01, t.size - 1)]
    om = np.r_[0.0, simulate(t, w, 0.2, 1 / 1.2, 0.0)] + np.r_[0.0, rng.normal(0, 0.03, t.size - 1)]
    result = identify(VelocityRecord(t, u, w, v, om, source="poor"), starts=2)
    assert any("ill-conditioned v channel" in note for note in result.warnings)
    assert any("ill-conditioned omega channel" in note for note in result.warnings)


def test_validation_fit_is_100_percent_on_the_model_itself():
    record = synthetic(PIONEER, seed=6, noise=(0, 0))
    fit = validate(record, PIONEER)
    assert fit.fit_v_percent == pytest.approx(100.0, abs=1e-8)
    assert fit.fit_omega_percent == pytest.approx(100.0, abs=1e-8)


def test_negative_gain_data_is_refused():
    record = synthetic(PIONEER, seed=1)
    flipped = VelocityRecord(record.t, record.v_cmd, record.omega_cmd, -record.v, record.omega, source="flipped")
    with pytest.raises(ConfigError, match="delta3 would come out non-positive"):
        identify(flipped)
