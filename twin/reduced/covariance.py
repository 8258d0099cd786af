"""Parameter covariance of an output-error fit whose residuals are coloured. Pure numerics.

The white-noise formula s^2 (J^T J)^-1 is wrong for odometry: its velocity is a
difference of quantised encoder positions, so the residuals are close to a
differenced white sequence (lag-1 autocorrelation about -0.5, measured on the
twin). Errors that telescope average out much faster than white ones, and the
white formula overstates the spread of delta by an order of magnitude.

The estimator here is the sandwich of an unweighted least-squares fit under a
stationary noise model r = H(q) e, e white (Ljung, *System Identification*,
2nd ed., ch. 9, the asymptotic covariance of a prediction-error estimate whose
noise model is wrong):

    cov = (J^T J)^-1  (sigma_e^2  G^T G)  (J^T J)^-1,     G = H^T J,

where H^T, the adjoint of the causal filter H, is H run backwards in time.
H = C(q)/A(q) is an ARMA(1, 1) model fitted to the residuals by conditional
least squares. It contains white noise (a = c), AR(1) (c = 0), MA(1) (a = 0)
and the differenced quantisation noise of odometry (c close to -1). With
a = c it reduces to the white formula.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter

CI_METHOD = "sandwich-arma11"
"""``ci_method`` in the JSON: Ljung's output-error sandwich with an ARMA(1,1) noise model."""
#: Stationarity / invertibility margin of the fitted noise polynomials.
_ROOT_LIMIT = 0.999


@dataclass(frozen=True)
class NoiseModel:
    """r_t + ar r_{t-1} = e_t + ma e_{t-1}, e white with variance sigma2."""

    ar: float
    ma: float
    sigma2: float

    @property
    def lag1_autocorrelation(self) -> float:
        """rho(1) of the ARMA(1,1) process (phi = -ar, theta = ma)."""
        phi, theta = -self.ar, self.ma
        return (1 + phi * theta) * (phi + theta) / (1 + 2 * phi * theta + theta * theta)

    def adjoint(self, columns: np.ndarray) -> np.ndarray:
        """H^T applied to each column: the noise filter run backwards in time."""
        return lfilter([1.0, self.ma], [1.0, self.ar], columns[::-1], axis=0)[::-1]


def fit_noise_model(residuals: np.ndarray) -> NoiseModel:
    """ARMA(1,1) by conditional least squares on the one-step prediction errors."""
    r = np.asarray(residuals, dtype=float)
    r = r - r.mean()

    def innovations(p):
        return lfilter([1.0, p[0]], [1.0, p[1]], r)

    limit = _ROOT_LIMIT
    fit = least_squares(innovations, np.zeros(2), bounds=([-limit, -limit], [limit, limit]), method="trf")
    e = innovations(fit.x)
    return NoiseModel(float(fit.x[0]), float(fit.x[1]), float(e @ e) / max(r.size - 2, 1))


def sandwich_covariance(jacobian: np.ndarray, residuals: np.ndarray) -> tuple[np.ndarray, NoiseModel]:
    """Covariance of the parameters of an unweighted least-squares fit with coloured residuals.

    ``jacobian`` (n, p) is d(residual)/d(parameter) at the optimum. The
    degrees-of-freedom factor n/(n - p) is that of the white formula.
    """
    J = np.asarray(jacobian, dtype=float)
    n, p = J.shape
    noise = fit_noise_model(residuals)
    G = noise.adjoint(J)
    bread = np.linalg.inv(J.T @ J)
    meat = noise.sigma2 * (G.T @ G) * n / max(n - p, 1)
    cov = bread @ meat @ bread
    return 0.5 * (cov + cov.T), noise
