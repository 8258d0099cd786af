"""The consumers of a sweep's rows: the terminal summary, the plots (PNG) and the overlay recording."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from twin.io.atomic import atomic_path
from twin.io.recording import TIMELINE, recording_stream
from twin.reduced.model import DELTA_KEYS, Delta
from twin.studies.sweep_spec import STUDIES, TRACE_DIR

STUDY_LABELS = {"a_stale": "(a) stale delta", "b_reidentified": "(b) re-identified", "c_online": "(c) on-line"}


def _f(row, key):
    try:
        return float(row.get(key, "nan"))
    except (TypeError, ValueError):
        return float("nan")


def format_summary(spec, rows: list[dict]) -> str:
    fields = spec.swept_fields
    head = ("".join(f"{f:>22}" for f in fields) + f"{'d1 an.':>9}{'d1 id.':>9}{'d3 an.':>9}{'d3 id.':>9}"
            + "".join(f"{s[:1] + ' max|e_xy| mm':>16}" for s in STUDIES) + f"{'status':>8}")
    lines = [head, "-" * len(head)]
    for row in rows:
        cells = "".join(f"{_f(row, f):>22.4g}" for f in fields)
        cells += "".join(f"{_f(row, k):>9.4f}" for k in ("delta1_analytic", "delta1_identified", "delta3_analytic",
                                                           "delta3_identified"))
        cells += "".join(f"{1e3 * _f(row, s + '_max_position_error_m'):>16.3f}" for s in STUDIES)
        lines.append(cells + f"{row.get('status', ''):>8}")
        if row.get("status") == "error":
            lines.append(f"    error: {row.get('error')}")
    lines += ["", "d1, d3 an. / id.: the variant's analytic delta (its physics) and the delta re-identified on it",
              "a, b, c max|e_xy|: the maximum position error of " + ", ".join(STUDY_LABELS.values())
              + ", settled (the second half of each tracking run; results.csv *_max_position_error_m)"]
    return "\n".join(lines)


#: The delta plot's y axis (one for the four) spans at least this many percentage points, so that a 0.1 %
#: difference looks small.
MIN_PERCENT_SPAN = 2.0


def write_plots(spec, rows: list[dict], out: Path, nominal: Delta | None = None) -> list[Path]:
    """Per swept field: delta-vs-<field>.png, each delta's change in percent of the nominal robot's analytic delta
    (``nominal``; the first variant's analytic delta when not given), analytic and re-identified; and
    tracking-vs-<field>.png, the three studies' max position error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r.get("status") == "ok"]
    paths = []
    folder = out / "plots"
    if not ok:
        return paths
    if nominal is None:
        nominal = Delta(*(_f(ok[0], f"{k}_analytic") for k in DELTA_KEYS))
    base = nominal.as_dict()
    for field in spec.swept_fields:
        x = np.array([_f(r, field) for r in ok])
        order = np.argsort(x)
        # one percent scale for the four, so that their changes compare at a glance
        fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True, sharey=True)
        every = []
        for ax, key in zip(axes.ravel(), DELTA_KEYS, strict=True):
            analytic = np.array([100 * (_f(ok[i], f"{key}_analytic") / base[key] - 1) for i in order])
            identified = np.array([100 * (_f(ok[i], f"{key}_identified") / base[key] - 1) for i in order])
            ax.plot(x[order], analytic, "-", color="0.3", label="analytic (the variant's physics)")
            ax.plot(x[order], identified, "o", color="tab:orange", label="re-identified", ms=5)
            ax.axhline(0.0, color="0.6", lw=0.8)
            every += [analytic, identified]
            ax.ticklabel_format(axis="both", style="plain", useOffset=False)
            ax.set_ylabel(f"{key}: change [%]")
            ax.set_title(f"{key} (nominal {base[key]:.5g})", fontsize=9)
            ax.grid(alpha=0.3)
        values = np.concatenate(every)
        values = values[np.isfinite(values)]
        if values.size:
            mid = 0.5 * (values.min() + values.max())
            half = max(0.5 * (values.max() - values.min()) * 1.15, MIN_PERCENT_SPAN / 2)
            axes[0, 0].set_ylim(mid - half, mid + half)
        axes[0, 0].legend(fontsize=8)
        for ax in axes[1]:
            ax.set_xlabel(field)
        fig.suptitle(f"{spec.name}: delta against {field}, in percent of the nominal robot's analytic delta")
        fig.tight_layout()
        paths.append(_save(fig, folder / f"delta-vs-{field}.png", plt))
        fig, ax = plt.subplots(figsize=(7, 4))
        for study in STUDIES:
            ax.plot(x[order], [1e3 * _f(ok[i], f"{study}_max_position_error_m") for i in order], "o-",
                    label=STUDY_LABELS[study])
        ax.set_xlabel(field)
        ax.set_ylabel("max position error, settled (2nd half) [mm]")
        ax.ticklabel_format(axis="both", style="plain", useOffset=False)
        ax.grid(alpha=0.3)
        ax.legend()
        ax.set_title(f"{spec.name}: tracking against {field}")
        paths.append(_save(fig, folder / f"tracking-vs-{field}.png", plt))
    return paths


def _save(fig, target: Path, plt) -> Path:
    with atomic_path(target, suffix=".part.png") as tmp:
        fig.savefig(tmp, dpi=130, bbox_inches="tight", format="png")
    plt.close(fig)
    return target


def write_sweep_recording(spec, rows: list[dict], out: Path) -> list[Path]:
    """One .rrd overlaying every variant's paths and position errors for (a), (b), (c)."""
    import rerun as rr
    import rerun.blueprint as rrb

    traces = [(r, out / TRACE_DIR / f"{r['variant']}.npz") for r in rows if r.get("status") == "ok"]
    traces = [(r, p) for r, p in traces if p.exists()]
    if not traces:
        return []
    target = out / f"{spec.name}.rrd"
    blueprint = rrb.Blueprint(rrb.Horizontal(
        rrb.Spatial2DView(name="Paths (top view, y flipped)", origin="top_view"),
        rrb.Vertical(*(rrb.TimeSeriesView(name=f"{STUDY_LABELS[s]}: position error", origin=f"errors/{s}")
                       for s in STUDIES)),
    ), collapse_panels=True)
    with recording_stream(target, blueprint, recording_id=f"sweep-{spec.name}") as rec:
        first = True
        for row, path in traces:
            label = ", ".join(f"{f}={_f(row, f):g}" for f in spec.swept_fields)
            with np.load(path) as data:
                if first:
                    ref_x, ref_y = data["reference/x"], data["reference/y"]
                    rec.log("top_view/reference", rr.LineStrips2D([np.column_stack([ref_x, -ref_y])],
                                                                  colors=[[200, 200, 200]]), static=True)
                    first = False
                for study in STUDIES:
                    t = data[f"{study}/t"]
                    x, y = data[f"{study}/x"], data[f"{study}/y"]
                    entity = f"errors/{study}/{row['variant']}"
                    rec.log(entity, rr.SeriesLines(names=[f"{label} [m]"]), static=True)
                    rec.send_columns(entity, indexes=[rr.TimeColumn(TIMELINE, duration=t)],
                                     columns=rr.Scalars.columns(scalars=data[f"{study}/position_error"]))
                    if study == "a_stale":
                        rec.log(
                            f"top_view/{row['variant']}",
                            rr.LineStrips2D([np.column_stack([x, -y])], labels=[label]),
                            static=True,
                        )
    return [target]
