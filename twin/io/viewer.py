"""Opening recordings in the Rerun viewer, and headless snapshots through the same viewer.

Snapshots run Rerun's own viewer headless with software Vulkan (Debian's
mesa-vulkan-drivers: llvmpipe), bound to 127.0.0.1 on a free port, and ask it
for a screenshot at a given time through ``rerun.experimental.ViewerClient``.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

from twin.errors import ConfigError
from twin.io.atomic import atomic_path

TIMELINE = "sim_time"


def rerun_executable() -> str:
    beside = Path(sys.executable).with_name("rerun")
    if beside.is_file():
        return str(beside)
    found = shutil.which("rerun")
    if found is None:
        raise ConfigError("the Rerun viewer is not installed (no `rerun` executable; pip install rerun-sdk)")
    return found


def latest_recording(folder: str | Path = "recordings") -> Path:
    folder = Path(folder)
    candidates = sorted((p for p in folder.glob("*.rrd") if not p.name.endswith("-latest.rrd")),
                        key=lambda p: p.stat().st_mtime)
    if not candidates:
        raise ConfigError(f"{folder}: no recording (.rrd) to open; run `twin run SCENARIO.yaml` first")
    return candidates[-1]


def view(path: str | Path) -> None:
    """Open the viewer on a recording (needs a display)."""

    path = check_recording(path)
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) and sys.platform.startswith("linux"):
        raise ConfigError("no display for the viewer (DISPLAY is not set); use `twin snapshot` for a headless PNG")
    subprocess.run([rerun_executable(), str(path)], check=False)


def vulkan_available() -> bool:
    """Whether a Vulkan driver (e.g. Debian's mesa-vulkan-drivers) is installed."""
    icd_dirs = ["/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d"]
    return any(Path(d).is_dir() and any(Path(d).glob("*.json")) for d in icd_dirs)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def snapshot(path: str | Path, out: str | Path, *, at_s: float | None = None, width: int = 1600,
             height: int = 900, timeout_s: float = 60.0) -> Path:
    """Render the recording's default layout at ``at_s`` (default: the end) to a PNG."""
    import rerun.experimental as rx


    path = check_recording(path)
    if not vulkan_available():
        raise ConfigError("no Vulkan driver for the headless viewer (install Debian's mesa-vulkan-drivers)")
    port = _free_port()
    env = dict(os.environ, WGPU_BACKEND="vulkan", RERUN_ANALYTICS="0")
    # A session of its own: `rerun` is a launcher that starts the viewer binary as a
    # child, and only killing the whole group stops both (terminating the launcher
    # alone left the viewer running, measured).
    proc = subprocess.Popen([rerun_executable(), "--headless", "--bind", "127.0.0.1", "--port", str(port),
                             "--window-size", f"{width}x{height}", "--hide-welcome-screen"],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        client = None
        deadline = time.monotonic() + timeout_s
        while client is None:
            if proc.poll() is not None:
                raise ConfigError(f"the headless viewer exited ({proc.stderr.read().strip().splitlines()[-1:]})")
            try:
                client = rx.ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
            except Exception:
                if time.monotonic() > deadline:
                    raise ConfigError("the headless viewer did not start in time") from None
                time.sleep(0.1)
        client.open(str(path.resolve()))
        if at_s is None:
            at_s = _end_time(path)
        client.set_time(TIMELINE, duration=float(at_s), play_state="paused")
        # The viewer fetches chunks on demand after open(), and its start-up
        # notices fade after a few seconds: wait until two frames agree.
        png, previous = b"", None
        while png != previous:
            if time.monotonic() > deadline:
                break
            previous = png
            time.sleep(1.0)
            png = client.take_screenshot()
        if not png:
            raise ConfigError("the viewer returned an empty screenshot")
        with atomic_path(out, suffix=".part.png") as tmp:
            tmp.write_bytes(png)
        return Path(out)
    finally:
        _stop_group(proc)


def _stop_group(proc: subprocess.Popen) -> None:
    """SIGTERM the viewer's process group, then SIGKILL what is left after 10 s."""
    import signal

    for sig, wait in ((signal.SIGTERM, 10.0), (signal.SIGKILL, 5.0)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(wait)
            # the launcher is gone; make sure its children are too
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            return
        except subprocess.TimeoutExpired:
            continue


def _end_time(path: Path) -> float:
    from rerun.chunk import RrdReader

    end = 0.0
    for chunk in RrdReader(str(path)).stream().filter(has_timeline=TIMELINE, is_static=False).to_chunks():
        column = chunk.to_record_batch().column(TIMELINE)
        if len(column):
            end = max(end, column.cast("int64").to_numpy().max() / 1e9)
    return end


def check_recording(path: str | Path) -> Path:
    """Refuse a missing, non-.rrd or incomplete file with a one-line reason."""
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"{path}: recording not found")
    if path.suffix != ".rrd":
        raise ConfigError(f"{path}: not a Rerun recording (expected a .rrd file)")
    # `rerun rrd verify` decodes every message and needs the footer that a
    # closed stream writes: a killed or truncated run fails it.
    proc = subprocess.run([rerun_executable(), "rrd", "verify", str(path)], capture_output=True, text=True)
    if proc.returncode != 0:
        lines = [line.strip() for line in (proc.stderr or proc.stdout).splitlines() if line.strip()]
        reason = lines[-1] if lines else f"exit code {proc.returncode}"
        raise ConfigError(
            f"{path}: recording is incomplete or corrupt: the run that wrote it did not finish ({reason[:160]})"
        )
    return path
