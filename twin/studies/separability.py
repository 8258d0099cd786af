"""Which physical parameters a log of commands and odometry can tell apart, for `twin calibrate`.

Two tests. The structure, from the analytic delta (no MuJoCo): odometry sees the physics mostly through
delta1..delta4, so parameters that move delta along directions the others reproduce cannot be separated by
any such log. The data, from a fit's covariance: a parameter the others explain beyond a multiple
correlation of SEPARABLE_CORRELATION is not separated by this log.
"""

from __future__ import annotations

import math

import numpy as np

from twin.reduced.model import Delta
from twin.robot.delta import analytic_delta
from twin.robot.tunable import read_values, replaced_params

SEPARABLE_CORRELATION = 0.98
#: Step of the structural test's differences in log-parameter (1 %).
DELTA_STEP = 0.01


def delta_columns(names, nominal_model) -> np.ndarray:
    """d log(delta) / d log(parameter) at the nominal robot, from the analytic delta (4 x p); parameters that
    act only through saturation (the battery) have a zero column."""
    nominal = read_values(nominal_model, names)
    base = np.log(analytic_for(nominal_model, nominal).as_array())
    columns = []
    for name in names:
        bumped = dict(nominal)
        bumped[name] = nominal[name] * math.exp(DELTA_STEP)
        columns.append((np.log(analytic_for(nominal_model, bumped).as_array()) - base) / DELTA_STEP)
    return np.column_stack(columns)


def analytic_for(nominal_model, values: dict[str, float]) -> Delta:
    """The closed-form delta of the nominal robot with the named parameters set."""
    return analytic_delta(*replaced_params(nominal_model, values), nominal_model.firmware_radius_m)


def structurally_tangled(names, nominal_model) -> list[tuple[str, str, float]]:
    """[(name, partner, cosine)] of every parameter whose delta direction the others reproduce (residual below 1 %
    of its own after least squares on them): fixing any one of them may untangle the set, and the caller
    decides which from the data. Empty when the set is separable in delta."""
    J = delta_columns(names, nominal_model)
    norms = np.linalg.norm(J, axis=0)
    candidates = []
    for i in range(len(names)):
        others = [j for j in range(len(names)) if j != i and norms[j] > 0]
        if norms[i] == 0 or not others:
            continue
        A = J[:, others]
        coef, *_ = np.linalg.lstsq(A, J[:, i], rcond=None)
        if np.linalg.norm(J[:, i] - A @ coef) < 0.01 * norms[i]:
            cosines = {j: float(J[:, i] @ J[:, j] / (norms[i] * norms[j])) for j in others}
            partner = max(cosines, key=lambda j: abs(cosines[j]))
            candidates.append((names[i], names[partner], cosines[partner]))
    return candidates


def least_separable(corr: np.ndarray, names: list[str]):
    """(name, its most correlated partner, their correlation, its multiple correlation) of the parameter that the
    others explain best, if they explain it beyond SEPARABLE_CORRELATION. The multiple correlation also catches
    three parameters tangled with no pair beyond the line. Which of the pair to fix is the caller's to decide
    from the data (twin/studies/calibration.py tries both)."""
    if len(names) < 2:
        return None
    try:
        inverse = np.linalg.inv(corr)
    except np.linalg.LinAlgError:
        inverse = np.linalg.pinv(corr)
    multiple = np.sqrt(np.clip(1.0 - 1.0 / np.maximum(np.diag(inverse), 1.0), 0.0, 1.0))
    i = len(names) - 1 - int(np.argmax(multiple[::-1] - 1e-12 * np.arange(len(names))))
    if multiple[i] <= SEPARABLE_CORRELATION:
        return None
    others = [j for j in range(len(names)) if j != i]
    j = max(others, key=lambda k: abs(corr[i, k]))
    return names[i], names[j], float(corr[i, j]), float(multiple[i])
