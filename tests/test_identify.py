"""The identifier on synthetic data: exact discretisation, Jacobian, round trips, the paper's protocol."""

import numpy as np
import pytest
from scipy.signal import lfilter

from twin.errors import ConfigError
from twin.reduced.firstorder import simulate
from twin.reduced.identify import equation_error, fit_percent, identify, paper_starts, validate
from twin.reduced.model import Delta, ReducedPlant
from twin.reduced.record import VelocityRecord
from twin.state import PlanarState

#: A twin-like delta: fast (0.18 s) and with a gain near 1, unlike the Pioneer's.
TWIN_LIKE = Delta(0.21, 0.19, 1.17, 1.14)
PIONEER = Delta(
    0.5338, 0.2168, 0.9560, 1.0590
)  # literature.md, Pioneer 3-DX without laser (theta1, theta2, theta4, theta6)


def synthetic(delta, seed, duration=60.0, rate=50.0, noise=(0.003, 0.01), t=None, measurement="mean",
              colour=([1.0], [1.0])):
    rng = np.random.default_rng(seed)
    if t is None:
        t = np.arange(int(duration * rate) + 1) / rate
    hold = np.searchsorted(np.arange(0, t[-1] + 2, 1.0), t, side="right")
    levels_v, levels_w = rng.uniform(-0.4, 0.4, hold.max() + 1), rng.uniform(-1.5, 1.5, hold.max() + 1)
    u, w = levels_v[hold], levels_w[hold]
    v = np.r_[0.0, simulate(t, u, delta.time_constant_v_s, 1 / delta.delta3, 0.0, measurement)]
    om = np.r_[0.0, simulate(t, w, delta.time_constant_omega_s, 1 / delta.delta4, 0.0, measurement)]
    # noise filtered by colour = (b, a): white, MA(1) or AR(1); scaled to the asked standard deviation
    for series, sd in ((v, noise[0]), (om, noise[1])):
        e = lfilter(*colour, rng.normal(0, 1, series.size + 200))[200:]
        series[1:] += sd * e[1:] / e.std() if sd else 0.0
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
    fd_tau = (simulate(t, u, tau + eps, gain, 0.1, measurement) - simulate(t, u, tau - eps, gain, 0.1, measurement)) / (
        2 * eps
    )
    fd_gain = (
        simulate(t, u, tau, gain + eps, 0.1, measurement) - simulate(t, u, tau, gain - eps, 0.1, measurement)
    ) / (2 * eps)
    np.testing.assert_allclose(s_tau, fd_tau, atol=1e-7 * np.abs(fd_tau).max())
    np.testing.assert_allclose(s_gain, fd_gain, atol=1e-7 * np.abs(fd_gain).max())


def test_reduced_plant_velocities_are_the_zoh_solution():
    plant = ReducedPlant(TWIN_LIKE, PlanarState())
    t = np.arange(0, 2.02, 0.02)
    v = [0.0]
    for _ in range(t.size - 1):
        v.append(plant.advance(0.3, 0.0, 0.02).v)
    np.testing.assert_allclose(v[1:], simulate(t, np.full(t.size, 0.3), TWIN_LIKE.time_constant_v_s,
                                               1 / TWIN_LIKE.delta3, 0.0, "instant"), rtol=1e-12)


def test_paper_starts_are_in_the_unit_interval_and_follow_the_truncated_normal():
    starts = np.array([s.as_array() for s in paper_starts(5000, seed=3)])
    assert np.all((starts > 0) & (starts < 1))
    # N(1, 1) truncated to (0, 1): density rises toward 1; its mean is 1 - phi(0)-phi(-1) / (Phi(0)-Phi(-1)) = 0.5398.
    assert starts.mean() == pytest.approx(0.5398, abs=0.01)
    assert np.array_equal(starts[:4], np.array([s.as_array() for s in paper_starts(4, seed=3)]))


@pytest.mark.parametrize("truth", [TWIN_LIKE, PIONEER], ids=["twin-like", "pioneer-3dx"])
def test_round_trip_recovers_delta_within_the_reported_interval(truth):
    result = identify(synthetic(truth, seed=5), starts=4, seed=0)
    for key in ("delta1", "delta2", "delta3", "delta4"):
        lo, hi = result.ci95[key]
        assert lo < getattr(truth, key) < hi, key
        assert hi - lo < 0.02 * getattr(truth, key)  # and the interval is informative
    assert not result.warnings


@pytest.mark.parametrize("colour", [([1.0], [1.0]), ([1.0, -0.7], [1.0]), ([1.0, -1.0], [1.0]), ([1.0], [1.0, -0.6])],
                         ids=["white", "MA1 -0.7", "MA1 -1 (differenced, as odometry)", "AR1 0.6"])
def test_confidence_intervals_have_their_nominal_coverage(colour):
    """Over 200 noisy records the 95 % intervals contain the truth 90-99 % of the time, for white and
    coloured noise (measured: 0.94, 0.94, 0.98, 0.94). The white formula covers 1.00 under MA(1) -1
    and about 0.75 under AR(1) 0.6; both fail here."""
    inside = []
    for seed in range(200):
        result = identify(synthetic(PIONEER, seed=1000 + seed, duration=20.0, colour=colour), starts=1, seed=seed)
        inside += [result.ci95[k][0] < getattr(PIONEER, k) < result.ci95[k][1] for k in result.ci95]
    assert result.ci_method == "sandwich-arma11"
    coverage = np.mean(inside)
    assert 0.90 <= coverage <= 0.99, coverage


def test_every_start_converges_to_the_same_optimum():
    result = identify(synthetic(TWIN_LIKE, seed=2), starts=10, seed=4)
    values = np.array([s.identified.as_array() for s in result.starts])
    assert np.max(np.abs(values / values.mean(axis=0) - 1)) < 1e-6
    assert [s.status for s in result.starts] == ["converged"] * 10
    assert result.consensus == {"v": 10, "omega": 10}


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
    # the inertias are unresolved, the gains are not, and the two are not confounded (|corr| < 0.3): the warning
    # names the slow commands, not an inability to separate the pair
    for name in ("v", "omega"):
        note = next(n for n in result.warnings if n.startswith(f"poorly determined {name} channel"))
        assert "too slowly against the channel's time constant" in note and "separate" not in note


def test_fit_percent_of_a_known_error():
    """NRMSE fit: a prediction off by a tenth of the signal's spread everywhere scores 90 %."""
    y = np.sin(np.linspace(0, 20, 500))
    error = 0.1 * np.linalg.norm(y - y.mean()) / np.sqrt(y.size)
    assert fit_percent(y, y + error) == pytest.approx(90.0, abs=1e-9)


def test_validation_against_the_reduced_plant():
    """validate()'s prediction against an independent simulator of the same model: the reduced plant's
    own substepped integration (twin/reduced/model.py), read out as odometry does, as interval means
    (omega from the heading's change, v from the mean of the plant's speed over 40 substeps)."""
    rng = np.random.default_rng(6)
    t = np.arange(1501) * 0.02
    u = np.repeat(rng.uniform(-0.4, 0.4, 61), 25)[: t.size]
    w = np.repeat(rng.uniform(-1.5, 1.5, 61), 25)[: t.size]
    plant = ReducedPlant(PIONEER, PlanarState(), substep_s=0.0005)
    v, om = [0.0], [0.0]
    for k in range(t.size - 1):
        theta0, mean_v = plant.state.theta, 0.0
        for _ in range(40):
            before = plant.state.v
            plant.advance(u[k], w[k], 0.0005)
            mean_v += 0.5 * (before + plant.state.v) / 40
        v.append(mean_v)
        om.append((plant.state.theta - theta0) / 0.02)
    fit = validate(VelocityRecord(t, u, w, np.array(v), np.array(om), source="reduced plant"), PIONEER)
    assert fit.fit_v_percent > 99.99 and fit.fit_omega_percent > 99.99


def test_a_start_caught_elsewhere_is_reported_and_left_out():
    """From delta = (1e4, 1e4, 1e-4, 1e-4) the omega channel ends in another, worse minimum: it is
    labelled so and the consensus is that of the start that found the best one."""
    record = synthetic(TWIN_LIKE, seed=2)
    good = Delta(0.5, 0.5, 0.5, 0.5)
    both = identify(record, start_values=[good, Delta(1e4, 1e4, 1e-4, 1e-4)])
    alone = identify(record, start_values=[good])
    assert both.starts[1].channel_status == {"v": "converged", "omega": "local_minimum"}
    assert both.starts[1].status == "local_minimum"
    assert both.consensus == {"v": 2, "omega": 1}
    assert both.delta.delta2 == alone.delta.delta2 and both.delta.delta4 == alone.delta.delta4
    assert any("omega channel: 1 of 2 starts left out" in note for note in both.warnings)


def test_a_start_stopped_by_the_evaluation_limit(monkeypatch):
    import twin.reduced.identify as ident

    monkeypatch.setattr(ident, "MAX_EVALUATIONS", 3)
    with pytest.raises(ident.IdentificationError, match=r"1 max_iterations of 1 starts"):
        identify(synthetic(TWIN_LIKE, seed=2), start_values=[Delta(0.5, 0.5, 0.5, 0.5)])


def test_no_converged_start_is_an_error_about_the_starts():
    """A record whose output never moves: every start runs its gain to infinity; the error says so."""
    from twin.errors import IdentificationError

    record = synthetic(TWIN_LIKE, seed=3)
    flat = VelocityRecord(record.t, record.v_cmd, record.omega_cmd, 1e-12 * record.v, record.omega, source="flat")
    with pytest.raises(IdentificationError, match=r"no start of the v channel converged \(\d+ diverged"):
        identify(flat, start_values=[Delta(0.5, 0.5, 0.5, 0.5)])


def test_negative_gain_data_is_refused():
    record = synthetic(PIONEER, seed=1)
    flipped = VelocityRecord(record.t, record.v_cmd, record.omega_cmd, -record.v, record.omega, source="flipped")
    with pytest.raises(ConfigError, match="delta3 would come out non-positive"):
        identify(flipped)


def test_the_eq5_reading_is_the_same_model_in_other_numbers():
    """The paper's eq. (5) with its sign fixed, dw/dt = -d4 w + w_d/d2, simulated by scipy's state-space solver
    for four printed numbers, is the project's eq. (21) model with delta4 = d4 d2 (zoh_response with its time
    constant and gain); Table 2 read as eq. (5) has a 4.0 s yaw time constant and a 0.873 gain."""
    from scipy.signal import lsim

    from twin.reduced.model import PAPER_TABLE2_DELTA, Delta, zoh_response

    printed = (3.47, 4.58, 0.87, 0.25)
    eq21 = Delta.from_form(printed, "eq5")
    assert eq21.in_form("eq5").as_array() == pytest.approx(printed, rel=1e-15)
    t = np.arange(0.0, 20.0, 0.02)
    u = np.where((t // 2.0) % 2 == 0, 1.0, -0.5)
    _, y, _ = lsim(([1.0 / printed[1]], [1.0, printed[3]]), u, t, interp=False)  # ZOH input
    np.testing.assert_allclose(zoh_response(t, u, 0.0, eq21.time_constant_omega_s, eq21.gain_omega), y,
                               rtol=0, atol=1e-9)
    assert eq21.time_constant_omega_s == pytest.approx(4.0) and eq21.gain_omega == pytest.approx(0.8734, abs=1e-4)
    assert Delta.from_form(PAPER_TABLE2_DELTA.as_array(), "eq21") == PAPER_TABLE2_DELTA
