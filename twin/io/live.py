"""Watching a run as it goes: the pace of a watched run, and what the live views share.

A live view is a watcher of ``twin.studies.tracking.run_tracking`` (``start(run)``, ``tick(k, t_s)``,
``close()``): it reads the run's rows and the twin's state after each tick and never writes them, so a run's
results are the same with or without it (tests/test_live.py holds them bit-identical). The views:
twin/io/mujoco_viewer.py (MuJoCo's own interactive viewer) and twin/io/foxglove_live.py (a Foxglove WebSocket
server); ``twin video`` renders a run afterwards instead (twin/io/video.py).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

#: ``real_time_factor`` of a run that is not held back (as fast as the machine goes).
AS_FAST_AS_POSSIBLE = math.inf


class Pacer:
    """Holds each tick until the wall clock has reached it: a run at ``real_time_factor`` times real time, for
    someone watching it (``AS_FAST_AS_POSSIBLE``: not held). It only waits. While ``watched()`` says no one is
    watching (the viewer's window was closed) the run is not held."""

    def __init__(self, real_time_factor: float = 1.0, watched: Callable[[], bool] = lambda: True):
        if not real_time_factor > 0.0:
            raise ValueError(f"Pacer: real_time_factor must be > 0, got {real_time_factor}")
        self.real_time_factor = real_time_factor
        self._watched = watched
        self._start = 0.0
        self.waited_s = 0.0
        """The wall time [s] the pacer held the run back, in all."""

    def start(self, run) -> None:
        self._start = time.monotonic()

    def tick(self, k: int, t_s: float) -> None:
        if math.isinf(self.real_time_factor) or not self._watched():
            return
        wait = self._start + t_s / self.real_time_factor - time.monotonic()
        if wait > 0.0:
            time.sleep(wait)
            self.waited_s += wait

    def close(self) -> None:
        pass
