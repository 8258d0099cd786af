"""Figures (PNG, matplotlib) for reports: a saved run's like the paper's Figs. 5-6 (`twin figures`), and the
pictures `twin identify` and `twin calibrate` write beside their recordings.

Every figure draws the twin solid and wide and the reduced model dashed and narrow over it, so that where the
two agree both still show; the errors are drawn twice, over the whole run and over the settled window (the run's
second half, the window the table's `settled` rows use) in millimetres and milliradians, where the steady state
the table reports can be read.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from twin.io.atomic import atomic_path
from twin.io.provenance import shown as shown_path
from twin.io.results import load_npz

COLORS = {"reference": "0.5", "twin": "tab:orange", "reduced": "tab:blue", "odometry": "tab:green",
          "command": "0.55", "difference": "tab:red"}
#: How each plant is drawn: the twin wide and solid, the reduced model narrow and dashed on top of it.
STYLES = {"twin": {"color": COLORS["twin"], "lw": 2.2, "ls": "-", "zorder": 2},
          "reduced": {"color": COLORS["reduced"], "lw": 1.1, "ls": (0, (4, 2)), "zorder": 3}}
#: (column, label, unit over the whole run, scale and unit over the settled window)
POSE_ROWS = (("e_x_m", "e_x", "m", 1e3, "mm"), ("e_y_m", "e_y", "m", 1e3, "mm"),
             ("e_theta_rad", "e_theta", "rad", 1e3, "mrad"))
#: The most of a part (fitted, held out) `twin identify`'s picture shows [s]: enough transients to judge by eye.
SHOWN_S = 30.0
#: Position errors below this [mm] are drawn at it on the log scale (the reduced plant reaches 1e-12 mm).
FLOOR_MM = 1e-6
VELOCITY_ROWS = (("e_v_m_s", "e_v", "m/s", 1e3, "mm/s"), ("e_omega_rad_s", "e_omega", "rad/s", 1e3, "mrad/s"))


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, target: Path, plt, dpi: int = 130) -> Path:
    with atomic_path(target, suffix=".part.png") as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format="png")
    plt.close(fig)
    return target


def _plain(ax) -> None:
    """Numbers on the axes as they are: no offset or scale text over a label."""
    ax.ticklabel_format(axis="both", style="plain", useOffset=False)


def write_figures(result_path: str | Path, out_dir: str | Path) -> list[Path]:
    """`twin figures RESULT.npz --out DIR`: DIR/<scenario>-paths.png, -pose-errors.png, -velocity-errors.png."""
    plt = _pyplot()
    run = load_npz(result_path)
    out = Path(out_dir)
    name = run.meta.get("scenario", Path(result_path).stem)
    t, ref = run["t"], run.signals("reference")
    plants = [p for p in ("twin", "reduced") if f"{p}/pose" in run.arrays]
    results = run.meta.get("results", {})
    settled = t >= t[0] + 0.5 * (t[-1] - t[0])
    paths = []

    t_reg = results.get("twin", {}).get("regulation_time_s")
    both = len(plants) == 2
    fig = plt.figure(figsize=(13, 6.2))
    grid = fig.add_gridspec(2 if both else 1, 2, width_ratios=[1, 1.2])
    top = fig.add_subplot(grid[:, 0])
    top.plot(ref.x, ref.y, color=COLORS["reference"], lw=4, alpha=0.45, label="reference", zorder=1)
    for plant in plants:
        pose = run.signals(f"{plant}/pose")
        top.plot(pose.x, pose.y, label=plant, **STYLES[plant])
    top.plot(ref.x[0], ref.y[0], "o", color=COLORS["reference"], ms=5, label="reference at t = 0")
    top.set_xlabel("x [m]")
    top.set_ylabel("y [m]")
    top.set_aspect("equal", adjustable="datalim")
    top.legend(fontsize=8, loc="best")
    top.set_title("reference and actual paths (ground truth)", fontsize=10)
    _plain(top)
    gap = fig.add_subplot(grid[0, 1])
    for plant in plants:
        pose = run.signals(f"{plant}/pose")
        gap.semilogy(t, np.maximum(1e3 * np.hypot(ref.x - pose.x, ref.y - pose.y), FLOOR_MM), label=plant,
                     **STYLES[plant])
    gap.set_ylabel("|e_xy| [mm], log")
    gap.set_title(f"position error from the reference (below {FLOOR_MM:g} mm drawn at it)", fontsize=10)
    panels = [gap]
    if both:
        diff = fig.add_subplot(grid[1, 1], sharex=gap)
        a, b = run.signals("twin/pose"), run.signals("reduced/pose")
        diff.plot(t, 1e3 * np.hypot(a.x - b.x, a.y - b.y), color=COLORS["difference"], lw=1.2)
        diff.set_ylabel("distance [mm]")
        diff.set_title("twin - reduced: distance between the two plants' positions", fontsize=10)
        panels.append(diff)
        _plain(diff)
    for ax in panels:
        if t_reg is not None:
            ax.axvline(t_reg, color="0.3", ls=":", lw=1, label=f"twin's t_reg {t_reg:.2f} s")
        ax.axvspan(t[settled][0], t[-1], color="0.92", zorder=0, label="settled (second half)")
        ax.grid(alpha=0.3)
    gap.legend(fontsize=8, loc="upper right", ncol=2)
    panels[-1].set_xlabel("t [s]")
    fig.suptitle(f"{name}: paths")
    fig.tight_layout()
    paths.append(_save(fig, out / f"{name}-paths.png", plt, dpi=150))

    for stem, rows, title in (("pose-errors", POSE_ROWS, "pose errors"),
                              ("velocity-errors", VELOCITY_ROWS, "velocity errors")):
        fig, axes = plt.subplots(len(rows), 2, figsize=(12, 2.4 * len(rows)), sharex="col", squeeze=False)
        for (whole, late), (col, label, unit, scale, late_unit) in zip(axes, rows, strict=True):
            for plant in plants:
                e = run.signals(f"{plant}/errors")[col]
                whole.plot(t, e, label=plant, **STYLES[plant])
                # narrower in the zoom, where the twin's odometry noise would fill a wide line
                late.plot(t[settled], scale * e[settled], label=plant, **{**STYLES[plant], "lw": 0.9})
            if t_reg is not None:
                whole.axvline(t_reg, color="0.3", ls=":", lw=1, label="twin's t_reg")
            whole.axvspan(t[settled][0], t[-1], color="0.9", zorder=0)
            whole.set_ylabel(f"{label} [{unit}]")
            late.set_ylabel(f"{label} [{late_unit}]")
            for ax in (whole, late):
                ax.grid(alpha=0.3)
                _plain(ax)
        axes[0, 0].set_title("whole run (grey: the settled window)", fontsize=10)
        late_units = ", ".join(dict.fromkeys(r[4] for r in rows))
        axes[0, 1].set_title(f"settled window, t >= {t[settled][0]:g} s, zoomed ({late_units})", fontsize=10)
        axes[0, 0].legend(fontsize=8, loc="upper right")
        axes[0, 1].legend(fontsize=8, loc="upper right")
        axes[-1, 0].set_xlabel("t [s]")
        axes[-1, 1].set_xlabel("t [s]")
        fig.suptitle(f"{name}: {title} (reference minus actual, against ground truth)")
        fig.tight_layout()
        paths.append(_save(fig, out / f"{name}-{stem}.png", plt, dpi=150))
    return paths


def write_identification_figure(report, target: str | Path) -> Path:
    """`twin identify`'s picture: per channel (v, omega), the fitted part and the held-out part, each with the
    command, the measurement and the reduced model's prediction, its fit in the title."""
    plt = _pyplot()
    series = report.series()
    reading = report.reading()
    fig, axes = plt.subplots(2, 2, figsize=(13, 6.5), squeeze=False)
    units = {"v": "m/s", "omega": "rad/s"}
    for col, part in enumerate(("fit", "validation")):
        for row, channel in enumerate(("v", "omega")):
            ax = axes[row, col]
            data = series.get(part, {}).get(channel)
            if data is None:
                ax.set_axis_off()
                continue
            t_meas, measured = data["measured"]
            t_pred, predicted = data["predicted"]
            t_cmd, command = data["command"]
            lo, end = float(t_meas[0]), float(t_meas[-1])
            hi = min(end, lo + SHOWN_S)  # a long log's samples would fill the panel: its first SHOWN_S seconds
            shown = (f", its first {SHOWN_S:g} s of {end - lo:.0f} s shown" if hi < end else "")
            for tt, yy, style in ((t_cmd, command, dict(color=COLORS["command"], lw=1.0, label="command",
                                                        drawstyle="steps-post", zorder=1)),
                                  (t_meas, measured, dict(color=COLORS["odometry"], lw=1.4, alpha=0.75,
                                                          label="measured", zorder=2)),
                                  (t_pred, predicted, dict(color=COLORS["reduced"], lw=1.0, ls=(0, (4, 2)),
                                                           label="reduced model, identified delta", zorder=3))):
                keep = (tt >= lo) & (tt <= hi)
                ax.plot(tt[keep], np.asarray(yy)[keep], **style)
            fit = reading["fit"][channel]["fitted_part_percent" if part == "fit" else "held_out_percent"]
            which = "fitted part" if part == "fit" else "held out"
            # the text's warning: a held-out part whose command holds one level makes its fit say little
            excitation = reading["excitation"][channel]["held_out"]
            barely = (f" (barely excited: the command varies {100 * excitation['variation']:.1f} % about its level)"
                      if part == "validation" and excitation["barely_excited"] else "")
            ax.set_title(f"{channel}, {which}: fit {fit:.1f} %{barely}{shown}", fontsize=10,
                         color="tab:red" if barely else "black")
            ax.set_ylabel(f"{channel} [{units[channel]}]")
            ax.grid(alpha=0.3)
            _plain(ax)
        axes[-1, col].set_xlabel("t [s]")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=9, frameon=False)
    prov = report.provenance()
    where = "; ".join(f"{k.replace('_', ' ')} {prov[k]}" for k in ("log", "scenario", "model", "drive_profile")
                      if prov.get(k))
    fig.suptitle(f"twin identify: delta {prov['delta_source']}\n{where}", fontsize=10)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return _save(fig, Path(target), plt)


def write_calibration_figure(result, target: str | Path) -> Path:
    """`twin calibrate`'s picture: the held-out part of the log (v and omega; its first SHOWN_S seconds), the
    robot's odometry beside the nominal and the calibrated twin, their held-out fits in the titles."""
    plt = _pyplot()
    v = result.validation
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    shown = ""
    for ax, channel, unit in ((axes[0], "v", "m/s"), (axes[1], "omega", "rad/s")):
        t, _ = result.series[f"velocity/log/{channel}"]
        start = result.fit_end_s if result.fit_end_s is not None else float(t[0] + 0.7 * (t[-1] - t[0]))
        end = min(float(t[-1]), start + SHOWN_S)
        keep = (t > start) & (t <= end)
        if end < t[-1]:
            shown = f" (its first {SHOWN_S:g} s of {t[-1] - start:.0f} s shown)"
        for who, style in (("log", dict(color=COLORS["odometry"], lw=2.2, alpha=0.6, label="robot's odometry")),
                           ("nominal", dict(color="0.4", lw=1.0, ls=(0, (4, 2)), label="nominal twin")),
                           ("calibrated", dict(color=COLORS["twin"], lw=1.0, label="calibrated twin"))):
            tt, values = result.series[f"velocity/{who}/{channel}"]
            ax.plot(tt[keep], np.asarray(values)[keep], **style)
        ax.set_ylabel(f"{channel} [{unit}]")
        ax.set_title(f"held-out {channel}: fit calibrated {v[f'fit_{channel}_percent']:.1f} %, nominal "
                     f"{v[f'nominal_fit_{channel}_percent']:.1f} %, the log's own delta "
                     f"{v[f'identified_delta_fit_{channel}_percent']:.1f} %", fontsize=9)
        ax.grid(alpha=0.3)
        _plain(ax)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=9, frameon=False)
    axes[1].set_xlabel("t [s] (the log's clock)")
    prov = result.provenance()
    written = (shown_path(result.model_path) if result.model_path is not None
               else "not written" + ("" if result.passed else " (a check failed)"))
    fig.suptitle(f"twin calibrate: the held-out part of {prov['log']}{shown}\nnominal model {prov['model']}; "
                 f"calibrated model {written}", fontsize=10)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return _save(fig, Path(target), plt)
