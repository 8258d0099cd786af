"""``twin video`` as a Python API: a recording or a scenario rendered to an MP4 (twin/io/video.py)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from twin.io.scenario import load_scenario
from twin.io.video import QposTape, recording_scene, render_video, tape_scene
from twin.studies.tracking import run_tracking


def scenario_scene(scenario_path: str | Path, *, duration_s: float | None = None, model: str | Path | None = None):
    """Run a scenario (``model`` replacing its MJCF) with a tape of the twin's joint positions; its scene."""
    scenario = load_scenario(scenario_path)
    if model is not None:
        scenario = dataclasses.replace(scenario, model=Path(model))
    tape = QposTape()
    result = run_tracking(scenario, duration_s=duration_s, record_bodies=False, watchers=[tape])
    pose = result.plants["twin"].pose
    reference = (np.column_stack([result.reference.x, result.reference.y])
                 if scenario.controller.behaviour == "track" else np.zeros((0, 2)))
    return tape_scene(tape, result.t, np.column_stack([pose.x, pose.y, pose.theta]), reference)


def make_video(source: str | Path, out: str | Path, *, camera: str = "chase", fps: int = 30, speed: float = 1.0,
               size: tuple[int, int] = (1280, 720), duration_s: float | None = None,
               model: str | Path | None = None) -> tuple[Path, int]:
    """Render a run to ``out``: ``source`` is a tracking recording (.rrd, read back) or a scenario (run here).
    Returns the video's path and its number of frames."""
    source = Path(source)
    if source.suffix == ".rrd":
        scene = recording_scene(source)
    else:
        scene = scenario_scene(source, duration_s=duration_s, model=model)
    return render_video(scene, out, camera=camera, fps=fps, speed=speed, size=size, duration_s=duration_s)
