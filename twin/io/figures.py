"""Figures like the paper's (Figs. 5-6, 8-9) from a saved run (.npz), with matplotlib, for reports."""

from __future__ import annotations

from pathlib import Path

from twin.io.atomic import atomic_path
from twin.io.results import load_npz

COLORS = {"reference": "0.5", "twin": "tab:orange", "reduced": "tab:blue", "odometry": "tab:green"}


def write_figures(result_path: str | Path, out_dir: str | Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = load_npz(result_path)
    out = Path(out_dir)
    name = run.meta.get("scenario", Path(result_path).stem)
    t, ref = run["t"], run.signals("reference")
    paths = []

    def save(fig, stem):
        target = out / f"{name}-{stem}.png"
        with atomic_path(target, suffix=".part.png") as tmp:
            fig.savefig(tmp, dpi=150, bbox_inches="tight", format="png")
        plt.close(fig)
        paths.append(target)

    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(ref.x, ref.y, color=COLORS["reference"], lw=2, label="reference")
    for plant in ("twin", "reduced"):
        pose = run.signals(f"{plant}/pose")
        ax.plot(pose.x, pose.y, color=COLORS[plant], lw=1, label=plant)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    ax.legend()
    ax.set_title(f"{name}: reference and actual paths")
    save(fig, "paths")

    pose_rows = (("e_x_m", "e_x [m]"), ("e_y_m", "e_y [m]"), ("e_theta_rad", "e_theta [rad]"))
    velocity_rows = (("e_v_m_s", "e_v [m/s]"), ("e_omega_rad_s", "e_omega [rad/s]"))
    for stem, rows, title in (("pose-errors", pose_rows, "pose errors"),
                              ("velocity-errors", velocity_rows, "velocity errors")):
        fig, axes = plt.subplots(len(rows), 1, figsize=(8, 2.2 * len(rows)), sharex=True)
        for axis, (col, label) in zip(axes, rows, strict=True):
            for plant in ("twin", "reduced"):
                axis.plot(t, run.signals(f"{plant}/errors")[col], color=COLORS[plant], lw=1, label=plant)
            axis.set_ylabel(label)
            axis.grid(alpha=0.3)
        axes[0].legend()
        axes[0].set_title(f"{name}: {title}")
        axes[-1].set_xlabel("t [s]")
        save(fig, stem)
    return paths
