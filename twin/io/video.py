"""A run as a video (``twin video``), rendered headless by MuJoCo's own renderer and encoded with PyAV.

Two sources, one renderer:

- a Rerun recording (.rrd) of a run: it holds every body's world pose at every tick (``world/twin/<body>``) and
  the shapes of the robot's and the world's geoms in their bodies' frames (``world/twin/<body>/<geom>``,
  ``world/scene/<geom>``), so :class:`RecordingScene` rebuilds the scene from the recording alone, each body a
  mocap body moved to its recorded pose: no model file is needed and a run on a ``--model`` of its own shows as
  it was. What the recording leaves out is not shown: the wheels' collision spheres, the body's collision
  outline and the floor planes (a floor as models/scene.xml's stands in for them). Poses are Rerun's float32.
- a scenario: twin.studies.video runs it (the run is deterministic) with a :class:`QposTape` watching, which
  copies the twin's joint positions at each tick, and :class:`TapeScene` shows them on the twin's own model
  (its materials, floor and lights).

Frames are taken at ``fps`` of video time; frame j shows the tick nearest to simulated time j * speed / fps.
The chase camera follows the base from behind and above; the top camera looks straight down on the whole
run's extent. The reference path (grey) and the path driven so far (orange) are drawn into each frame.
MuJoCo renders through EGL by default (``MUJOCO_GL=egl``; ``osmesa`` also works), on a GPU or on Mesa's
software rasteriser.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from twin.errors import ConfigError, ParameterError
from twin.io.atomic import atomic_path

CAMERAS = ("chase", "top")
REFERENCE_RGBA = np.array([0.35, 0.35, 0.35, 1.0], dtype=np.float32)
PATH_RGBA = np.array([1.0, 0.4, 0.0, 1.0], dtype=np.float32)
#: The most segments each path is drawn with, and their width [px]: GL lines (capsules, measured, cost ten
#: times a frame's rendering on Mesa's software rasteriser).
MAX_SEGMENTS = 400
LINE_WIDTH_PX = 3.0
#: Heights [m] of the reference and of the driven path above the floor: apart, so that the driven path is not
#: hidden in the reference where the two coincide (at one height, the one drawn first won the depth test).
REFERENCE_HEIGHT_M, PATH_HEIGHT_M = 0.002, 0.006
#: The chase camera: distance [m] from a point above the base, elevation [deg], that point's height [m].
CHASE = (1.8, -22.0, 0.25)
#: Margin [m] around the run's extent in the top view.
TOP_MARGIN_M = 0.6

#: The floor, sky and lights a scene rebuilt from a recording stands on: models/scene.xml's.
STAGE_XML = """
<mujoco model="recording">
  <statistic center="0 0 0.2" extent="1.5"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>
  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.2"/>
  </asset>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane" contype="0" conaffinity="0"/>
  </worldbody>
</mujoco>
"""


@dataclass
class Scene:
    """What a video is rendered from: a model, the ticks' times [s], a function that puts tick i into a
    MjData of the model, the base's planar pose (x, y, yaw) at each tick, and the reference path (x, y)."""

    model: mujoco.MjModel
    t: np.ndarray
    pose: Callable[[mujoco.MjData, int], None]
    base: np.ndarray
    """(n, 3): x, y [m] and yaw [rad] of the base at each tick."""
    reference: np.ndarray
    """(m, 2) points of the reference path (empty: none)."""


# ------------------------------------------------------------------ a scene from a recording
def _rgba(packed: int) -> list[float]:
    """Rerun's packed 0xRRGGBBAA colour as MuJoCo's four floats."""
    return [((packed >> shift) & 0xFF) / 255.0 for shift in (24, 16, 8, 0)]


def _wxyz(xyzw) -> list[float]:
    x, y, z, w = xyzw
    return [w, x, y, z]


def _first(batch, column):
    return batch.column(column).to_pylist()[0][0] if column in batch.schema.names else None


def _geom_of(fields: dict) -> dict | None:
    """MuJoCo geom attributes (type, size, rgba) from a recorded shape's components."""
    if "Boxes3D:half_sizes" in fields:
        return {"type": mujoco.mjtGeom.mjGEOM_BOX, "size": fields["Boxes3D:half_sizes"],
                "rgba": _rgba(fields.get("Boxes3D:colors", 0xFFFFFFFF))}
    if "Cylinders3D:radii" in fields:
        return {"type": mujoco.mjtGeom.mjGEOM_CYLINDER,
                "size": [fields["Cylinders3D:radii"], fields["Cylinders3D:lengths"] / 2, 0.0],
                "rgba": _rgba(fields.get("Cylinders3D:colors", 0xFFFFFFFF))}
    if "Capsules3D:radii" in fields:
        return {"type": mujoco.mjtGeom.mjGEOM_CAPSULE,
                "size": [fields["Capsules3D:radii"], fields["Capsules3D:lengths"] / 2, 0.0],
                "rgba": _rgba(fields.get("Capsules3D:colors", 0xFFFFFFFF))}
    if "Ellipsoids3D:half_sizes" in fields:
        half = fields["Ellipsoids3D:half_sizes"]
        kind = mujoco.mjtGeom.mjGEOM_SPHERE if max(half) - min(half) < 1e-9 else mujoco.mjtGeom.mjGEOM_ELLIPSOID
        return {"type": kind, "size": half, "rgba": _rgba(fields.get("Ellipsoids3D:colors", 0xFFFFFFFF))}
    return None


def _static_shapes(path: Path) -> tuple[dict[str, dict], np.ndarray]:
    """Every static entity's first value of each component, by entity path; and the reference path's points."""
    from rerun.chunk import RrdReader

    shapes: dict[str, dict] = {}
    reference = np.zeros((0, 2))
    for chunk in RrdReader(str(path)).stream().filter(is_static=True).to_chunks():
        entity = chunk.entity_path
        batch = chunk.to_record_batch()
        if entity == "/world/paths/reference" and "LineStrips3D:strips" in batch.schema.names:
            reference = np.array(batch.column("LineStrips3D:strips").to_pylist()[0][0], dtype=float)[:, :2]
            continue
        if not entity.startswith(("/world/twin/", "/world/scene/")):
            continue
        fields = shapes.setdefault(entity, {})
        for name in batch.schema.names:
            if ":" in name and not name.startswith("rerun."):
                fields[name] = _first(batch, name)
    return shapes, reference


def _body_tracks(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The recorded ticks' times [s] and each body's (n, 7) poses (x, y, z, qw, qx, qy, qz), by entity path."""
    from rerun.chunk import RrdReader

    rows: dict[str, list] = {}
    for chunk in RrdReader(str(path)).stream().filter(is_static=False).to_chunks():
        batch = chunk.to_record_batch()
        if not chunk.entity_path.startswith("/world/twin/") or "Transform3D:translation" not in batch.schema.names:
            continue
        xyz = np.array([v[0] for v in batch.column("Transform3D:translation").to_pylist()], dtype=float)
        quat = np.array([_wxyz(v[0]) for v in batch.column("Transform3D:quaternion").to_pylist()], dtype=float)
        rows.setdefault(chunk.entity_path, []).append((batch.column("sim_time").cast("int64").to_numpy(),
                                                       np.hstack([xyz, quat])))
    if not rows:
        raise ConfigError(f"{path}: no body poses in the recording (is it a `twin run` recording?)")
    times, tracks = None, {}
    for entity, parts in rows.items():
        t = np.concatenate([p[0] for p in parts]) / 1e9
        order = np.argsort(t, kind="stable")
        t, poses = t[order], np.concatenate([p[1] for p in parts])[order]
        if times is None:
            times = t
        elif t.shape != times.shape or np.any(t != times):
            raise ConfigError(f"{path}: {entity}'s poses are not at the other bodies' ticks")
        tracks[entity] = poses
    return times, tracks


def recording_scene(path: str | Path) -> Scene:
    """The scene of a tracking recording (twin/io/recording.py's), rebuilt from the recording alone. Its geoms
    are named by their entity paths less ``/world/``: ``twin/<body>/<geom>``, ``scene/<geom>``."""
    path = Path(path)
    shapes, reference = _static_shapes(path)
    t, tracks = _body_tracks(path)
    spec = mujoco.MjSpec.from_string(STAGE_XML)
    bodies = sorted(tracks, key=len, reverse=True)  # the longest prefix first: a body's own, not its parent's
    mocap = {entity: spec.worldbody.add_body(name=entity.removeprefix("/world/"), mocap=True) for entity in tracks}
    for entity, fields in sorted(shapes.items()):
        geom = _geom_of(fields)
        if geom is None:
            continue
        if entity.startswith("/world/scene/"):
            parent = spec.worldbody
        else:
            parent = next((mocap[b] for b in bodies if entity.startswith(b + "/")), None)
            if parent is None:
                continue
        parent.add_geom(name=entity.removeprefix("/world/"), pos=fields.get("Transform3D:translation", [0.0] * 3),
                        quat=_wxyz(fields.get("Transform3D:quaternion", [0.0, 0.0, 0.0, 1.0])), contype=0,
                        conaffinity=0, **geom)
    if not any(entity.startswith("/world/twin/") for entity in shapes):
        raise ConfigError(f"{path}: the recording holds no robot geometry (is it a `twin run` recording?)")
    model = spec.compile()
    order = [model.body(entity.removeprefix("/world/")).mocapid[0] for entity in mocap]
    poses = np.stack([tracks[entity] for entity in mocap], axis=1)  # (n, bodies, 7)

    def pose(data: mujoco.MjData, i: int) -> None:
        data.mocap_pos[order] = poses[i, :, :3]
        data.mocap_quat[order] = poses[i, :, 3:]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)

    base = tracks.get("/world/twin/base", poses[:, 0])
    return Scene(model, t, pose, _planar(base), reference)


def _planar(poses: np.ndarray) -> np.ndarray:
    """(n, 3) x, y, yaw of (n, 7) poses (x, y, z, qw, qx, qy, qz)."""
    w, x, y, z = poses[:, 3], poses[:, 4], poses[:, 5], poses[:, 6]
    return np.column_stack([poses[:, 0], poses[:, 1], np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))])


# ------------------------------------------------------------------ a scene from a run
class QposTape:
    """A watcher (twin.studies.tracking.Watcher) that copies the twin's joint positions at every tick."""

    def __init__(self):
        self.rows: list[np.ndarray] = []

    def start(self, run) -> None:
        self._data = run.twin.data
        self.model = run.twin.mj
        self.base_body = run.twin.model.base_body

    def tick(self, k: int, t_s: float) -> None:
        self.rows.append(self._data.qpos.copy())

    def close(self) -> None:
        pass


def tape_scene(tape: QposTape, t: np.ndarray, base: np.ndarray, reference: np.ndarray) -> Scene:
    """The twin's own model (a copy: the renderer sets its offscreen size) at the taped joint positions."""
    model = copy.copy(tape.model)
    qpos = np.array(tape.rows)
    if qpos.shape[0] != t.size:
        raise ValueError(f"tape_scene: {qpos.shape[0]} taped ticks for {t.size} times")

    def pose(data: mujoco.MjData, i: int) -> None:
        data.qpos[:] = qpos[i]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)

    return Scene(model, t, pose, base, reference)


# ------------------------------------------------------------------ frames
def frame_ticks(t: np.ndarray, fps: int, speed: float, duration_s: float | None = None) -> np.ndarray:
    """The tick shown in each frame: frame j shows the tick nearest to simulated time j * speed / fps, up to the
    end of the run (or ``duration_s``)."""
    end = float(t[-1]) if duration_s is None else min(float(t[-1]), duration_s)
    count = int(math.floor(end / speed * fps + 1e-9)) + 1
    times = np.arange(count) * speed / fps
    return np.clip(np.rint(np.interp(times, t, np.arange(t.size))).astype(int), 0, t.size - 1)


def _decimate(points: np.ndarray, most: int) -> np.ndarray:
    if len(points) <= most + 1:
        return points
    step = math.ceil(len(points) / most)
    return np.vstack([points[::step], points[-1:]])


def _add_polyline(scene: mujoco.MjvScene, points: np.ndarray, rgba: np.ndarray, height_m: float) -> None:
    for a, b in zip(points[:-1], points[1:], strict=True):
        if scene.ngeom >= scene.maxgeom:
            return
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba)
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_LINE, LINE_WIDTH_PX,
                             np.array([a[0], a[1], height_m]), np.array([b[0], b[1], height_m]))
        scene.ngeom += 1


def _top_camera(model: mujoco.MjModel, points: np.ndarray, aspect: float) -> mujoco.MjvCamera:
    """Straight down on the extent of ``points`` (x, y), image up along +y."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    low, high = points.min(axis=0) - TOP_MARGIN_M, points.max(axis=0) + TOP_MARGIN_M
    cam.lookat[:] = [(low[0] + high[0]) / 2, (low[1] + high[1]) / 2, 0.0]
    half_h = max((high[1] - low[1]) / 2, (high[0] - low[0]) / 2 / aspect)
    cam.distance = half_h / math.tan(math.radians(model.vis.global_.fovy) / 2)
    cam.elevation, cam.azimuth = -90.0, 90.0
    return cam


def _chase(cam: mujoco.MjvCamera, base: np.ndarray) -> None:
    distance, elevation, height = CHASE
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = [base[0], base[1], height]
    cam.distance, cam.elevation, cam.azimuth = distance, elevation, math.degrees(base[2])


def check_size(size: tuple[int, int]) -> tuple[int, int]:
    """(width, height) in pixels: even numbers (the encoder's 4:2:0 chroma) from 64 to 3840."""
    width, height = size
    if not all(isinstance(side, int) and 64 <= side <= 3840 and side % 2 == 0 for side in (width, height)):
        raise ParameterError("size", f"each side must be even, from 64 to 3840 pixels, got {width}x{height}")
    return width, height


def _renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # the GL backend (MUJOCO_GL) could not start
        import os

        backend = os.environ.get("MUJOCO_GL", "")
        raise ConfigError(f"MuJoCo's renderer could not start with MUJOCO_GL={backend or 'default'} "
                          f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__}); install Debian's "
                          f"libegl1 and libegl-mesa0 (egl) or libosmesa6 (MUJOCO_GL=osmesa)") from None


def render_video(scene: Scene, out: str | Path, *, camera: str = "chase", fps: int = 30, speed: float = 1.0,
                 size: tuple[int, int] = (1280, 720), duration_s: float | None = None) -> tuple[Path, int]:
    """Render the scene's run to an H.264 MP4 at ``out`` (written under a temporary name and renamed). Returns
    the path and the number of frames."""
    if camera not in CAMERAS:
        raise ParameterError("camera", f"must be one of {', '.join(CAMERAS)}, got {camera!r}")
    if not (isinstance(fps, int) and 1 <= fps <= 120):
        raise ParameterError("fps", f"must be an integer from 1 to 120, got {fps!r}")
    if not (speed > 0 and math.isfinite(speed)):
        raise ParameterError("speed", f"must be a positive number, got {speed!r}")
    width, height = check_size(size)
    av = _av()
    out = Path(out)
    ticks = frame_ticks(scene.t, fps, speed, duration_s)
    model = scene.model
    data = mujoco.MjData(model)
    shown = scene.base[: ticks[-1] + 1, :2]
    reference = _decimate(scene.reference, MAX_SEGMENTS) if len(scene.reference) else scene.reference
    stride = max(1, math.ceil(len(scene.t) / MAX_SEGMENTS))
    cam = _top_camera(model, np.vstack([shown, reference]) if len(reference) else shown, width / height) \
        if camera == "top" else mujoco.MjvCamera()
    with _renderer(model, width, height) as renderer, atomic_path(out, suffix=".part.mp4") as tmp:
        container = av.open(str(tmp), mode="w", format="mp4")
        try:
            stream = container.add_stream("libx264", rate=fps)
            stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
            stream.options = {"crf": "20"}
            for i in ticks.tolist():
                scene.pose(data, i)
                if camera == "chase":
                    _chase(cam, scene.base[i])
                renderer.update_scene(data, cam)
                if len(reference):
                    _add_polyline(renderer.scene, reference, REFERENCE_RGBA, REFERENCE_HEIGHT_M)
                trail = np.vstack([scene.base[:i + 1:stride, :2], scene.base[i:i + 1, :2]])
                _add_polyline(renderer.scene, trail, PATH_RGBA, PATH_HEIGHT_M)
                frame = av.VideoFrame.from_ndarray(renderer.render(), format="rgb24")
                for packet in stream.encode(frame):
                    container.mux(packet)
            for packet in stream.encode():
                container.mux(packet)
        finally:
            container.close()
    return out, int(ticks.size)


def _av():
    try:
        import av
    except ImportError:
        raise ConfigError("encoding a video needs the video extra: pip install -e '.[video]' (PyAV, which "
                          "carries FFmpeg's libraries)") from None
    return av
