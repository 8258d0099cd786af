"""Tracking metrics, from a run's arrays. Pure numerics.

Errors are reference minus actual, always against ground truth:
e_x = x_r - x, e_y = y_r - y (world axes, as the paper's figures plot them),
e_theta = wrap(theta_r - theta), e_v = v_r - v, e_omega = w_r - w.

Regulation time (docs/control.md): the first time after which the position
error sqrt(e_x^2 + e_y^2) stays inside its band (default 10 mm) and the
heading error |e_theta| inside its band (default 0.02 rad), to the end of the
run. Both bands, because at low speed a nonholonomic robot closes a lateral
error by driving at an angle: the position band alone is entered while the
heading is still 0.08 rad off (measured on paper_circle). Steady-state figures
(max, RMS, mean) are taken from the regulation time on. A run that never
settles is flagged, and its figures are taken over its last quarter.
``settled`` repeats the maxima over the second half of the run, when any
transient is long gone: what a tracking test should hold to.

``controller_frame`` holds the same errors against the pose the controller was
given (the odometry, where the controller reads it; ground truth otherwise, and
then equal to the rest). A controller that tracks its odometry while the
odometry drifts from the truth regulates there and not in the true frame: the
two frames tell an odometry failure from a control failure (docs/control.md).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

ERROR_KEYS = ("e_x_m", "e_y_m", "e_theta_rad", "e_v_m_s", "e_omega_rad_s")

#: The paper's reported maxima (literature.md): simulation and laboratory.
PAPER_SIMULATION = {"e_x_m": 0.031, "e_y_m": 0.025, "e_theta_rad": 0.014, "e_v_m_s": 0.006,
                    "e_omega_rad_s": 0.0003, "regulation_time_s": 3.5}
PAPER_LABORATORY = {"e_x_m": 0.045, "e_y_m": 0.036, "e_theta_rad": 0.1, "e_v_m_s": 0.1,
                    "e_omega_rad_s": 0.2, "regulation_time_s": 1.7, "mean_position_error_m": 0.030}


def wrap(angle: np.ndarray) -> np.ndarray:
    return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)


def tracking_errors(reference: np.ndarray, pose: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """(n, 5) errors from reference (n, >=5: x, y, theta, v, omega), pose (n, 3) and velocity (n, 2)."""
    return np.column_stack([
        reference[:, 0] - pose[:, 0],
        reference[:, 1] - pose[:, 1],
        wrap(reference[:, 2] - pose[:, 2]),
        reference[:, 3] - velocity[:, 0],
        reference[:, 4] - velocity[:, 1],
    ])


def regulation_time(t: np.ndarray, position_error: np.ndarray, band_m: float,
                    heading_error: np.ndarray | None = None, band_rad: float = np.inf) -> float | None:
    """First time after which the errors stay within their bands; None if they never do."""
    out = position_error > band_m
    if heading_error is not None:
        out |= np.abs(heading_error) > band_rad
    outside = np.flatnonzero(out)
    if outside.size == 0:
        return float(t[0])
    last = int(outside[-1])
    if last == t.size - 1:
        return None
    return float(t[last + 1])


class _Record(Mapping):
    """A frozen record that also reads as the nested dict of ``--json`` (``m["settled"]["max_abs"]``)."""

    def __getitem__(self, key: str):
        if key not in self.__dataclass_fields__:
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self):
        return iter(self.__dataclass_fields__)

    def __len__(self) -> int:
        return len(self.__dataclass_fields__)

    def as_dict(self) -> dict:
        return {k: (v.as_dict() if isinstance(v, _Record) else v) for k, v in ((f, getattr(self, f)) for f in self)}


@dataclass(frozen=True, eq=False)
class ErrorSet(_Record):
    """One figure per error: e_x [m], e_y [m], e_theta [rad], e_v [m/s], e_omega [rad/s]."""

    e_x_m: float
    e_y_m: float
    e_theta_rad: float
    e_v_m_s: float
    e_omega_rad_s: float


@dataclass(frozen=True, eq=False)
class SettledMetrics(_Record):
    """Maxima over the second half of the run, when any transient is long gone."""

    max_abs: ErrorSet
    max_position_error_m: float


@dataclass(frozen=True, eq=False)
class FrameMetrics(_Record):
    """The errors against the pose the controller was given: its own regulation time, the same second half."""

    max_position_error_m: float
    """From the frame's own regulation time on (its last quarter when it never regulates)."""
    regulation_time_s: float | None
    regulated: bool
    settled: SettledMetrics


@dataclass(frozen=True, eq=False)
class NavigationMetrics(_Record):
    """What a reviewer of a run in a world asks (docs/sensors.md): the switches' events, from the sensors'
    reports at each tick (None where the robot does not carry the sensor), and contact and clearance from
    ground truth (None in a world with no obstacle: the robot's outline against the world's geoms)."""

    bumper_presses: int | None
    """Presses of any of the three bumpers (a switch going from released to pressed)."""
    cliff_events: int | None
    """A cliff sensor going from floor to cliff."""
    wheel_drops: int | None
    """A wheel-drop switch going from raised to dropped."""
    time_in_contact_s: float | None
    """Time the robot's body touched an obstacle (its clearance at or below the contact distance)."""
    longest_contact_s: float | None
    """The longest unbroken stretch of contact."""
    closest_approach_m: float | None
    """The least clearance between the robot's outline and an obstacle (negative: the contact's depth; None:
    no obstacle came within 5 m)."""
    x_min_m: float
    x_max_m: float
    y_min_m: float
    y_max_m: float
    """The extent of the path (ground truth)."""


#: The robot touches an obstacle when its clearance is at most this [m]: when the shapes meet or overlap, which
#: is when MuJoCo's contacts (margin 0) push. A robot turning in place beside a wall grazes it a few tenths of
#: a millimetre off without a contact (measured in room_walker.yaml); a pressed bumper overlaps by 0.1 mm.
CONTACT_DISTANCE_M = 0.0


def _rises(columns: np.ndarray | None) -> int | None:
    """How many times any of the switches (columns, 1.0 on) went from off to on; each is off before the first
    tick, as the Kobuki's driver starts (a switch on at the start is an event, as in the bags)."""
    if columns is None:
        return None
    on = np.asarray(columns) > 0.5
    before = np.vstack([np.zeros((1, on.shape[1]), dtype=bool), on[:-1]])
    return int(np.count_nonzero(on & ~before))


def _stretches(t: np.ndarray, on: np.ndarray) -> tuple[float, float]:
    """The total and the longest time ``on`` holds, a tick's state held until the next tick."""
    dt = np.diff(t, append=t[-1])
    total = float(dt[on].sum())
    longest, run = 0.0, 0.0
    for flag, step in zip(on.tolist(), dt.tolist(), strict=True):
        run = run + step if flag else 0.0
        longest = max(longest, run)
    return total, longest


def navigation_metrics(t: np.ndarray, xy: np.ndarray, *, bumpers: np.ndarray | None = None,
                       cliffs: np.ndarray | None = None, wheel_drops: np.ndarray | None = None,
                       clearance_m: np.ndarray | None = None) -> NavigationMetrics:
    """The navigation metrics of a run: ``xy`` the ground-truth positions (n, 2), the switches' columns
    (n, k; 1.0 on) of the sensors the robot carries, and the ground-truth clearance (n,) in a world with
    obstacles."""
    xy = np.asarray(xy, dtype=float)
    contact = longest = closest = None
    if clearance_m is not None:
        clearance = np.asarray(clearance_m, dtype=float)
        contact, longest = _stretches(np.asarray(t, dtype=float), clearance <= CONTACT_DISTANCE_M)
        closest = float(clearance.min()) if np.isfinite(clearance.min()) else None  # none within sight
    return NavigationMetrics(
        bumper_presses=_rises(bumpers), cliff_events=_rises(cliffs), wheel_drops=_rises(wheel_drops),
        time_in_contact_s=contact, longest_contact_s=longest, closest_approach_m=closest,
        x_min_m=float(xy[:, 0].min()), x_max_m=float(xy[:, 0].max()),
        y_min_m=float(xy[:, 1].min()), y_max_m=float(xy[:, 1].max()))


@dataclass(frozen=True, eq=False)
class PlantMetrics(_Record):
    """Tracking metrics of one plant (docs/control.md); as JSON, ``as_dict()`` (the keys of ``twin run --json``)."""

    max_abs: ErrorSet
    """Maxima from the regulation time on (the last quarter when the run never regulates)."""
    rms: ErrorSet
    mean_position_error_m: float
    mean_position_error_whole_run_m: float
    max_position_error_m: float
    regulation_time_s: float | None
    regulated: bool
    regulation_band_m: float
    regulation_band_rad: float
    settled: SettledMetrics
    controller_frame: FrameMetrics | None = None
    navigation: NavigationMetrics | None = None
    """In a world or with the Kobuki's switches (None otherwise, and then left out of ``as_dict``)."""

    def as_dict(self) -> dict:
        out = super().as_dict()
        if self.navigation is None:
            del out["navigation"]
        return out


def _errors(values) -> ErrorSet:
    return ErrorSet(**{k: float(v) for k, v in zip(ERROR_KEYS, values, strict=True)})


def _windows(t: np.ndarray, errors: np.ndarray, band_m: float, band_rad: float):
    position = np.hypot(errors[:, 0], errors[:, 1])
    t_reg = regulation_time(t, position, band_m, errors[:, 2], band_rad)
    t_reg = None if t_reg is None else round(t_reg, 9)  # t = k * period carries float noise
    window = t >= (t_reg if t_reg is not None else t[0] + 0.75 * (t[-1] - t[0]))
    late = errors[t >= t[0] + 0.5 * (t[-1] - t[0])]
    settled = SettledMetrics(max_abs=_errors(np.max(np.abs(late[:, i])) for i in range(len(ERROR_KEYS))),
                             max_position_error_m=float(np.max(np.hypot(late[:, 0], late[:, 1]))))
    return position, t_reg, window, settled


def plant_metrics(t: np.ndarray, errors: np.ndarray, band_m: float, band_rad: float,
                  measured_errors: np.ndarray | None = None) -> PlantMetrics:
    """The metrics of the errors against ground truth; with ``measured_errors`` (against the pose the
    controller was given) also ``controller_frame``."""
    errors = np.asarray(errors)
    position, t_reg, window, settled = _windows(t, errors, band_m, band_rad)
    e = errors[window]
    frame = None
    if measured_errors is not None:
        m_position, m_reg, m_window, m_settled = _windows(t, np.asarray(measured_errors), band_m, band_rad)
        frame = FrameMetrics(max_position_error_m=float(np.max(m_position[m_window])), regulation_time_s=m_reg,
                             regulated=m_reg is not None, settled=m_settled)
    return PlantMetrics(
        max_abs=_errors(np.max(np.abs(e[:, i])) for i in range(len(ERROR_KEYS))),
        rms=_errors(np.sqrt(np.mean(e[:, i] ** 2)) for i in range(len(ERROR_KEYS))),
        mean_position_error_m=float(np.mean(position[window])),
        mean_position_error_whole_run_m=float(np.mean(position)),
        max_position_error_m=float(np.max(position[window])),
        regulation_time_s=t_reg,
        regulated=t_reg is not None,
        regulation_band_m=band_m,
        regulation_band_rad=band_rad,
        settled=settled,
        controller_frame=frame,
    )


def _frame_of(m) -> dict:
    """The true frame's figures in controller_frame's shape: equal when the controller read ground truth."""
    settled = m["settled"]
    return {"max_position_error_m": m["max_position_error_m"], "regulation_time_s": m["regulation_time_s"],
            "regulated": m["regulated"],
            "settled": settled.as_dict() if isinstance(settled, _Record) else settled}


#: The names of the two windows every table, ``--json`` key and ``expect:`` path uses (docs/control.md):
#: (the table's word, the JSON keys measured over it).
WINDOWS = {"from t_reg": "max_abs, rms, mean_position_error_m, max_position_error_m", "settled": "settled"}
#: A from-t_reg maximum this many times its settled one is the end of the transient, not the steady state.
TRANSIENT_FACTOR = 3.0


def window_legend(duration_s: float | None = None, band_m: float | None = None,
                  band_rad: float | None = None) -> list[str]:
    """The lines under a metrics table that define its windows, t_reg and the paper's rows, with the run's
    numbers where they are known."""
    half = "t >= T/2" if duration_s is None else f"t >= {duration_s / 2:g} s"
    quarter = "t >= 3T/4" if duration_s is None else f"t >= {0.75 * duration_s:g} s"
    m = "10 mm" if band_m is None else f"{1e3 * band_m:g} mm"
    rad = "0.02 rad" if band_rad is None else f"{band_rad:g} rad"
    return [
        f"from t_reg        t >= t_reg to the end (for a plant that never regulates: the last quarter, {quarter}); "
        f"--json and expect: {WINDOWS['from t_reg']}",
        f"settled           the second half of the run, {half}; --json and expect: {WINDOWS['settled']}.*",
        f"t_reg             the first time after which |e_xy| <= {m} and |e_theta| <= {rad} hold to the end "
        f"(--json regulation_time_s; scenario metrics.regulation_band_m, _rad)",
        "paper             the maxima the paper reports (section 3); it does not say over which window: read them "
        "against 'settled'",
    ]


def transient_note(results: dict, plants: tuple[str, ...]) -> list[str]:
    """A line naming, per plant, the errors whose from-t_reg maximum is more than TRANSIENT_FACTOR times its
    settled one: the end of the transient, since t_reg bounds only the position and the heading."""
    late = []
    for plant in plants:
        m = results[plant]
        if m["regulation_time_s"] is None:
            continue
        keys = [label.split()[0] for label, key in _COLUMNS
                if m["max_abs"][key] > TRANSIENT_FACTOR * m["settled"]["max_abs"][key]]
        if keys:
            late.append(f"{plant} {', '.join(keys)}")
    if not late:
        return []
    return [f"note              from t_reg still holds the end of the transient (t_reg bounds only |e_xy| and "
            f"|e_theta|): over {TRANSIENT_FACTOR:g}x the settled maximum in {'; '.join(late)}. The settled rows "
            f"are the steady state."]


_COLUMNS = (("e_x [m]", "e_x_m"), ("e_y [m]", "e_y_m"), ("e_theta [rad]", "e_theta_rad"),
            ("e_v [m/s]", "e_v_m_s"), ("e_omega [rad/s]", "e_omega_rad_s"))


def format_metrics_table(results: dict, plants: tuple[str, ...] = ("twin", "reduced"),
                         duration_s: float | None = None) -> str:
    """Both plants' maxima over the two windows (``WINDOWS``) beside the paper's simulation and laboratory
    figures, with the legend that defines the windows and t_reg. ``duration_s``: the run's, for the legend."""
    cols = _COLUMNS
    head = (
        f"{'max |error|':<36}"
        + "".join(f"{c[0]:>16}" for c in cols)
        + f"{'t_reg [s]':>11}{'mean |e_xy| [m]':>17}"
    )
    lines = [head, "-" * len(head)]
    for plant in plants:
        m = results[plant]
        t_reg = "never" if m["regulation_time_s"] is None else f"{m['regulation_time_s']:.2f}"
        lines.append(f"{plant + ', from t_reg':<36}" + "".join(f"{m['max_abs'][k]:>16.5f}" for _, k in cols)
                     + f"{t_reg:>11}{m['mean_position_error_m']:>17.5f}")
    for plant in plants:
        m = results[plant]["settled"]
        lines.append(f"{plant + ', settled':<36}" + "".join(f"{m['max_abs'][k]:>16.5f}" for _, k in cols))
    seen = False
    for plant in plants:
        frame = results[plant].get("controller_frame")
        frame = frame.as_dict() if isinstance(frame, _Record) else frame
        if frame is not None and frame != _frame_of(results[plant]):
            seen = True
            m = frame["settled"]
            t_reg = "never" if frame["regulation_time_s"] is None else f"{frame['regulation_time_s']:.2f}"
            lines.append(f"{plant + ', settled, controller frame':<36}"
                         + "".join(f"{m['max_abs'][k]:>16.5f}" for _, k in cols) + f"{t_reg:>11}")
    for name, paper in (("paper, simulation", PAPER_SIMULATION), ("paper, laboratory", PAPER_LABORATORY)):
        mean = paper.get("mean_position_error_m")
        lines.append(f"{name:<36}" + "".join(f"{paper[k]:>16.5f}" for _, k in cols)
                     + f"{paper['regulation_time_s']:>11.2f}" + (f"{mean:>17.5f}" if mean else f"{'-':>17}"))
    first = results[plants[0]]
    legend = window_legend(duration_s, first.get("regulation_band_m"), first.get("regulation_band_rad"))
    if seen:
        legend.append("controller frame  the same errors against the pose the controller was given (its odometry), "
                      "t_reg its own; --json and expect: controller_frame.*")
    lines += [""] + legend + transient_note(results, plants)
    return "\n".join(lines)


def format_navigation(metrics: Mapping) -> str:
    """The navigation metrics of one plant (a ``navigation`` block of ``--json``) as lines of text."""
    def num(value, unit: str, fmt: str = ".3f") -> str:
        return "-" if value is None else f"{value:{fmt}} {unit}".rstrip()

    m = metrics
    return "\n".join([
        "in the world (ground truth; switches as the sensors reported them, '-' where the robot has none):",
        f"  bumper presses {num(m['bumper_presses'], '', 'd')}, cliff events {num(m['cliff_events'], '', 'd')}, "
        f"wheel drops {num(m['wheel_drops'], '', 'd')}",
        f"  in contact with an obstacle {num(m['time_in_contact_s'], 's', '.2f')} "
        f"(longest {num(m['longest_contact_s'], 's', '.2f')}), closest approach "
        f"{num(None if m['closest_approach_m'] is None else 1e3 * m['closest_approach_m'], 'mm', '.1f')}",
        f"  path within x [{m['x_min_m']:.2f}, {m['x_max_m']:.2f}] m, y [{m['y_min_m']:.2f}, {m['y_max_m']:.2f}] m"])
