"""MuJoCo's own interactive viewer on a running twin (``twin run SCENARIO --view``).

``mujoco.viewer.launch_passive`` opens the viewer's window on a thread of its own; after each control tick the
watcher copies the twin's state into the viewer's copy of the model and data and calls ``sync()``. The viewer
never holds the twin's own MjModel or MjData: what a user does in its window (dragging a body with Ctrl and the
mouse, the physics settings of its panels, its reset) acts on the copy, which the next tick overwrites, so a
watched run's results are those of an unwatched one. The camera follows the base; the reference path (grey)
and the path driven so far (orange) are drawn into the viewer's user scene.

A display is checked for before the run (:func:`check_display`): GLFW is initialised and a hidden window
opened, so a missing or unusable display is one line before anything runs, rather than the viewer's thread
failing on its own while the run waits for it.
"""

from __future__ import annotations

import copy
import os
import sys
import threading

import mujoco
import numpy as np

from twin.errors import ParameterError

#: The paths' colours (RGBA), as in the Rerun recording: the reference grey, the twin orange.
REFERENCE_RGBA = np.array([0.35, 0.35, 0.35, 1.0], dtype=np.float32)
PATH_RGBA = np.array([1.0, 0.55, 0.0, 1.0], dtype=np.float32)
#: The most segments each path is drawn with, and their width [m].
MAX_SEGMENTS = 1500
LINE_WIDTH_M = 0.006
#: Heights [m] of the reference and of the driven path: apart, so that neither hides the other where they meet.
REFERENCE_HEIGHT_M, PATH_HEIGHT_M = 0.002, 0.006
#: How long [s] closing waits for the viewer's thread to end (a guard against a hang, no speed requirement).
CLOSE_TIMEOUT_S = 30.0


def check_display() -> None:
    """Refuse, in one line, where MuJoCo's viewer cannot open a window: no DISPLAY (or Wayland display), GLFW
    failing to start on it, or no OpenGL window on it."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ParameterError("view", "no display for MuJoCo's viewer (DISPLAY is not set); `twin video` renders "
                                     "a run headless")
    try:
        import glfw
    except ImportError as exc:  # the glfw wheel comes with mujoco; its C library may still be missing
        raise ParameterError("view", f"MuJoCo's viewer needs GLFW ({exc})") from None
    errors: list[str] = []
    glfw.set_error_callback(lambda code, text: errors.append(text.decode() if isinstance(text, bytes) else str(text)))
    try:
        if not glfw.init():
            raise ParameterError("view", f"no display for MuJoCo's viewer: GLFW could not start "
                                         f"({errors[-1] if errors else 'no reason given'}); `twin video` renders "
                                         f"a run headless")
        glfw.window_hint(glfw.VISIBLE, glfw.FALSE)
        window = glfw.create_window(64, 64, "twin", None, None)
        if not window:
            raise ParameterError("view", f"MuJoCo's viewer cannot open an OpenGL window on this display "
                                         f"({errors[-1] if errors else 'no reason given'})")
        glfw.destroy_window(window)
        glfw.default_window_hints()
    finally:
        glfw.set_error_callback(None)


def _decimate(points: np.ndarray, most: int) -> np.ndarray:
    step = max(1, int(np.ceil(len(points) / most)))
    return points[::step] if (len(points) - 1) % step == 0 else np.vstack([points[::step], points[-1:]])


class MujocoViewer:
    """A watcher (twin.studies.tracking.Watcher) that shows the run in MuJoCo's passive viewer."""

    def __init__(self, *, show_ui: bool = False, trail_every: int = 5):
        self.show_ui = show_ui
        self.trail_every = trail_every
        """A segment of the driven path is added every this many ticks."""
        self.handle = None
        self.ticks_shown = 0
        """How many ticks the viewer was synced on (those after its window was closed are not)."""
        self.opened = False

    def watched(self) -> bool:
        """Whether the viewer's window is open (the pacer holds the run only while it is)."""
        return self.handle is not None and self.handle.is_running()

    def start(self, run) -> None:
        import mujoco.viewer

        twin = run.twin
        self._mj, self._source = twin.mj, twin.data
        self._model = copy.copy(twin.mj)  # the viewer's own: its panels may change what they show
        self._data = mujoco.MjData(self._model)
        mujoco.mj_copyData(self._data, self._mj, self._source)
        before = set(threading.enumerate())
        self.handle = mujoco.viewer.launch_passive(self._model, self._data, show_left_ui=self.show_ui,
                                                   show_right_ui=self.show_ui)
        # The viewer's thread, joined on close: a process that exits while it still tears its window down dies
        # of a segmentation fault (measured: after the run's output was printed).
        self._threads = set(threading.enumerate()) - before
        self.opened = True
        self._logger = run.logger
        with self.handle.lock():
            cam = self.handle.cam
            cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            cam.trackbodyid = twin.model.base_body
            cam.distance, cam.elevation, cam.azimuth = 2.5, -30.0, 225.0
            scene = self.handle.user_scn
            self._capacity = scene.maxgeom
            scene.ngeom = 0
            if run.scenario.controller.behaviour == "track":  # a random walker tracks no path
                ref = np.array([(r.x, r.y) for r in run.references])
                self._polyline(_decimate(ref, min(MAX_SEGMENTS, self._capacity // 2)), REFERENCE_RGBA)
        self._last_point = None

    def _segment(self, a, b, rgba, height_m: float) -> None:
        scene = self.handle.user_scn
        if scene.ngeom >= self._capacity:
            return
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba)
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, LINE_WIDTH_M,
                             np.array([a[0], a[1], height_m]), np.array([b[0], b[1], height_m]))
        scene.ngeom += 1

    def _polyline(self, points: np.ndarray, rgba) -> None:
        for a, b in zip(points[:-1], points[1:], strict=True):
            self._segment(a, b, rgba, REFERENCE_HEIGHT_M)

    def tick(self, k: int, t_s: float) -> None:
        if not self.watched():
            return
        with self.handle.lock():
            mujoco.mj_copyData(self._data, self._mj, self._source)
            if k % self.trail_every == 0:
                x, y, _ = self._logger.latest("twin")["pose"]
                if self._last_point is not None:
                    self._segment(self._last_point, (x, y), PATH_RGBA, PATH_HEIGHT_M)
                self._last_point = (x, y)
        self.handle.sync()
        self.ticks_shown += 1

    def close(self) -> None:
        if self.handle is not None:
            self.handle.close()
            for thread in self._threads:
                thread.join(CLOSE_TIMEOUT_S)
            self.handle = None
