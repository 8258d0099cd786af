"""Prove that the tests bite: apply deliberate errors to a copy of the package and see which tests fail.

    python bench/mutation_check.py [--only NAME ...] [--keep-going]

Each mutation replaces one piece of text in a copy of the project (twin/,
tests/, models/, scenarios/) and runs the test suite on the copy, stopping at
the first failure (``--keep-going`` runs the whole suite and lists every test
that fails). The test files that import the mutated module run first, on
their own; the rest of the suite only when they catch nothing, so a run of
every mutation takes minutes. A failed test and a test's error (a fixture
that breaks, a module that no longer imports) both count as caught. A
mutation that no test catches is a hole in the tests; the script exits 1 if
there is one. Every mutation's text must occur exactly once: all are checked
before any test runs, and the script stops there, naming each one whose code
has moved. The real-data tests find the MRCLAM logs through TWIN_MRCLAM_DIR,
which the script sets for the copies.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mrclam_data import MRCLAM

ROOT = Path(__file__).resolve().parent.parent
COPY = ("twin", "tests", "models", "scenarios", "pyproject.toml", "README.md", "docs", "examples", ".ci")
#: One suite run; the whole suite takes about 2 minutes here.
TIMEOUT_S = 600.0

#: name -> (file, original text, mutated text, what it breaks)
MUTATIONS = {
    "yaw-inertia-half": (
        "twin/robot/delta.py",
        "r**2 * plant.yaw_inertia_kg_m2 / (2.0 * d**2)",
        "r**2 * plant.yaw_inertia_kg_m2 / (d**2)",
        "drop the 1/2 in the yaw-inertia term of delta2",
    ),
    "mass-term-double": (
        "twin/robot/delta.py",
        "0.5 * plant.mass_kg * plant.wheel_radius_m**2",
        "1.0 * plant.mass_kg * plant.wheel_radius_m**2",
        "double the mass term of delta1",
    ),
    "viscous-sign": (
        "twin/robot/delta.py",
        "damping = plant.viscous_friction_N_m_s + drive.back_emf_damping_N_m_s",
        "damping = -plant.viscous_friction_N_m_s + drive.back_emf_damping_N_m_s",
        "flip the sign of the viscous friction in delta3, delta4",
    ),
    "swap-wheel-voltage": (
        "twin/robot/paper_drive.py",
        "return u_v - u_w, u_v + u_w",
        "return u_v + u_w, u_v - u_w",
        "swap the left and right wheel voltages",
    ),
    "trace-rows-column-major": (
        "twin/state.py",
        "    return flat.reshape(len(rows), width)\n",
        "    return flat.reshape((len(rows), width), order=\"F\")\n",
        "fill the traces' arrays column by column from rows read row by row (columns scrambled)",
    ),
    "instant-odometry": (
        "twin/studies/identification.py",
        '                  measurement: Measurement = "mean",\n',
        '                  measurement: Measurement = "instant",\n',
        "identify the twin's odometry as instantaneous instead of interval-mean velocity",
    ),
    "no-payload": (
        "twin/robot/perturb.py",
        "        self.check_model(spec)\n        if self.payload_kg > 0:",
        "        self.check_model(spec)\n        if False:",
        "leave the payload out of the perturbed model",
    ),
    "odometry-track": (
        "twin/robot/odometry.py",
        "dtheta = (dr - dl) / (2.0 * self.half_track_m)",
        "dtheta = (dr - dl) / self.half_track_m",
        "odometry with the half track for the track",
    ),
    "no-timeout": (
        "twin/robot/assemble.py",
        "timeout = int(round(model.drive.cmd_vel_timeout_s / dt))",
        "timeout = int(round(100 * model.drive.cmd_vel_timeout_s / dt))",
        "the command timeout fires after 60 s instead of 0.6 s",
    ),
    "white-intervals": (
        "twin/reduced/covariance.py",
        "meat = noise.sigma2 * (G.T @ G) * n / max(n - p, 1)",
        "meat = float(np.asarray(residuals) @ residuals) / max(n - p, 1) * (J.T @ J)",
        "white-noise confidence intervals",
    ),
    "mean-of-all-starts": (
        "twin/reduced/identify.py",
        "    return same\n",
        "    return list(range(len(fits)))\n",
        "average every start, diverged or not",
    ),
    "heading-read-unwrap": (
        "twin/robot/sim.py",
        "                physics.check()\n                physics.track_turns()\n",
        "                physics.check()\n",
        "count yaw turns only when ground truth is read",
    ),
    "d-gain-mapping": (
        "twin/robot/build.py",
        "forward.armature = 2.0 * ka_over_R * drive.kDT / r",
        "forward.armature = ka_over_R * drive.kDT / r",
        "half the D gain in the native loop",
    ),
    "encoding-negative-radius": (
        "twin/robot/kobuki.py",
        "speed = (radius + half) * omega_rad_s if radius > 0.0 else (radius - half) * omega_rad_s",
        "speed = (radius + half) * omega_rad_s",
        "send the inner wheel's speed on arcs with a negative radius",
    ),
    "pid-integral-per-second": (
        "twin/robot/kobuki.py",
        "ki_V_per_m=self.ki * self.rate_Hz * volts_per_count_m_s",
        "ki_V_per_m=self.ki * volts_per_count_m_s",
        "map the firmware's per-tick integral gain as if it were per second",
    ),
    "gyro-no-calibration": (
        "twin/robot/sensors/imu.py",
        "self.gyro.scale = 1.0 / float(physics.data.site_xmat[self._site][8])",
        "self.gyro.scale = 1.0",
        "leave out the gyro's scale calibration for the chassis's tilt",
    ),
    "packet-wait-skipped": (
        "twin/robot/channel.py",
        "        self._host = (v, omega)\n        if self.forward_on_packet:\n            return False\n",
        "        self._host = (v, omega)\n",
        "forward commands to the firmware at once instead of on the next sensor packet",
    ),
    "calibration-dead-time-sign": (
        "twin/studies/log_replay.py",
        "steps = np.round((c.t_s + dead_time_s - t0) / physics_step_s).astype(np.int64)",
        "steps = np.round((c.t_s - dead_time_s - t0) / physics_step_s).astype(np.int64)",
        "shift the log's commands the wrong way by the dead time in the calibration's rollouts",
    ),
    "calibration-kdr-untied": (
        "twin/robot/tunable.py",
        "    _numeric(\"kDR\")(spec, tied_kDR(nominal, value), nominal)\n",
        "",
        "let a calibrated k_DT leave k_DR behind",
    ),
    "calibration-separability-off": (
        "twin/studies/separability.py",
        "SEPARABLE_CORRELATION = 0.98",
        "SEPARABLE_CORRELATION = 0.9999",
        "report tangled parameter pairs as fitted",
    ),
    "one-compile-no-rebuild": (
        "twin/robot/build.py",
        "    if plant.half_track_m != half_track:\n",
        "    if False:\n",
        "keep a drive built on the spec's track when the compiled track differs (wheels placed through a frame)",
    ),
    "sensor-chunks-on-packets-only": (
        "twin/robot/sim.py",
        "self._periods = tuple(sorted({packet_steps} | {p for _, p in self._sampled}))",
        "self._periods = (packet_steps,)",
        "end the twin's chunks on the sensor packets only, not on every sensor's own samples",
    ),
    "channel-one-delay": (
        "twin/robot/channel.py",
        "        for queue, delay, component in zip(self._queues, self.delay, value, strict=True):\n"
        "            queue.append((now + delay, component))",
        "        for queue, component in zip(self._queues, value, strict=True):\n"
        "            queue.append((now + self.delay[0], component))",
        "delay both components of a command by the first component's delay",
    ),
    "warnings-unchecked": (
        "twin/robot/physics.py",
        "        if any(self._warnings.tolist()):",
        "        if False:",
        "go on from the state MuJoCo reset after a warning",
    ),
    "rls-gain-swapped": (
        "twin/reduced/adaptive.py",
        "        q1 = p10 * dyf + p11 * yf",
        "        q1 = p10 * yf + p11 * dyf",
        "mix the regressor's two entries in the RLS's covariance product",
    ),
    "reduced-forced-w": (
        "twin/reduced/model.py",
        "        forced_w = (1.0 - aw) * w_d / delta.delta4",
        "        forced_w = (1.0 - aw) * w_d / delta.delta3",
        "drive the reduced plant's yaw channel with delta3 instead of delta4",
    ),
    "held-timeout-unshifted": (
        "twin/reduced/events.py",
        "    ends = t_cmd + timeout_s + delay_s",
        "    ends = t_cmd + timeout_s",
        "let a held command's timeout reach the robot without the dead time",
    ),
    "calibration-weights-swapped": (
        "twin/studies/calibration.py",
        "    sv, sw = d.scales",
        "    sw, sv = d.scales",
        "weigh the calibration's v residuals by omega's spread and omega's by v's",
    ),
    "dead-time-refine-above-only": (
        "twin/reduced/logfit.py",
        "lo, hi = max(center - DEAD_TIME_GRID_S, 0.0), min(center + DEAD_TIME_GRID_S, top)",
        "lo, hi = center, min(center + DEAD_TIME_GRID_S, top)",
        "refine the dead time only above the best grid point",
    ),
    "twin-lane-shares-commands": (
        "twin/control/loop.py",
        "            previous[name] = out.command",
        "            previous = dict.fromkeys(previous, out.command)",
        "hand every plant's estimator the last plant's previous command",
    ),
    "safety-left-spins-left": (
        "twin/control/behaviours.py",
        "return (-s.backoff_m_s, -s.spin_rad_s)",
        "return (-s.backoff_m_s, s.spin_rad_s)",
        "back off from a left bump turning left, into the obstacle",
    ),
    "safety-mux-never-times-out": (
        "twin/control/behaviours.py",
        "if t_s - self._last_sent_s < self.settings.mux_timeout_s - 1e-9:",
        "if t_s - self._last_sent_s < 1e9:",
        "the cmd_vel mux never hands the base back once the safety controller has spoken",
    ),
    "walker-retriggers-on-held-press": (
        "twin/control/behaviours.py",
        "            if now and not was:\n                self._change = True",
        "            if now:\n                self._change = True",
        "start a new turn on every spin a bumper stays pressed, not on its press",
    ),
    "guard-from-base-not-front": (
        "twin/control/behaviours.py",
        "self.clearance_m = float(x[ahead].min()) - self._front_x if ahead.any() else math.inf",
        "self.clearance_m = float(x[ahead].min()) if ahead.any() else math.inf",
        "measure the scan guard's clearance from the base's origin, not the robot's front",
    ),
    "contact-stretch-not-reset": (
        "twin/control/metrics.py",
        "run = run + step if flag else 0.0",
        "run = run + step if flag else run",
        "let the longest contact run on across breaks in contact",
    ),
    "bumper-sides-swapped": (
        "twin/robot/sensors/bumpers.py",
        "    if CENTRE_HALF_WIDTH_RAD < bearing_rad <= SIDE_END_RAD:\n        return 0",
        "    if CENTRE_HALF_WIDTH_RAD < bearing_rad <= SIDE_END_RAD:\n        return 2",
        "a contact on the left presses the right bumper",
    ),
    "cliff-threshold-inverted": (
        "twin/robot/sensors/cliffs.py",
        "return CliffReading(float(left > CLIFF_DISTANCE_M), float(centre > CLIFF_DISTANCE_M),",
        "return CliffReading(float(left < CLIFF_DISTANCE_M), float(centre > CLIFF_DISTANCE_M),",
        "the left cliff sensor reports a cliff over the floor and the floor over a cliff",
    ),
    "scan-noise-doubled": (
        "twin/robot/sensors/scan.py",
        "dist += spec.noise_std_m * self._rng.standard_normal(dist.size)",
        "dist += 2.0 * spec.noise_std_m * self._rng.standard_normal(dist.size)",
        "the scan's range noise twice its noise_std_m",
    ),
    "lockstep-does-not-wait": (
        "twin/ros/session.py",
        "if self._answered_once and len(self._answers) >= max(expected, 1):",
        "if self._answered_once:",
        "a lock-stepped base goes on before the controllers have answered",
    ),
    "step-ignores-its-count": (
        "twin/ros/session.py",
        "        left = request.steps\n",
        "        left = self._packet\n",
        "the step service advances one packet whatever it is asked",
    ),
    "resume-off-the-packet-grid": (
        "twin/ros/session.py",
        "twin.step(self._packet - twin.step_count % self._packet)",
        "twin.step(self._packet)",
        "after a step the base's ticks leave the sensor packets' grid",
    ),
    "reset-odometry-does-nothing": (
        "twin/robot/sim.py",
        "                rezero(self.physics, self.time_s)",
        "                pass",
        "reset_odometry leaves the odometry where it was",
    ),
    "ros2-humble-gid-16-bytes": (
        "twin/ros2/dds.py",
        'GID_SIZE = {"humble": 24, "jazzy": 16}',
        'GID_SIZE = {"humble": 16, "jazzy": 16}',
        "Humble's discovery GIDs are not padded to its 24 bytes",
    ),
    "ros2-service-header-swapped": (
        "twin/ros2/dds.py",
        'update({"client_id": idl.uint64, "sequence": idl.int64})',
        'update({"sequence": idl.int64, "client_id": idl.uint64})',
        "the service header's client id and sequence number in the wrong order",
    ),
    "ros2-scan-reliable": (
        "twin/ros2/base.py",
        '"wheel_drops": QosProfile(100), "scan": SENSOR_DATA}',
        '"wheel_drops": QosProfile(100), "scan": QosProfile(100)}',
        "the scan published reliable, not with ROS 2's sensor-data QoS",
    ),
    "batch-odometry-one-wheel": (
        "twin/batch/lanes.py",
        "self.odometry.update(self._q[:, wl], self._q[:, wr], self.step_count * self.dt)",
        "self.odometry.update(self._q[:, wr], self._q[:, wr], self.step_count * self.dt)",
        "the batch's odometry reads the right wheel's angle for both wheels",
    ),
    "batch-no-put-back": (
        "twin/batch/lanes.py",
        "        if put_back:",
        "        if False:",
        "a period rerun through the drive starts from the failed native attempt's end, not the period's start",
    ),
    "batch-no-start-screen": (
        "twin/batch/lanes.py",
        "for qvel, qacc in ((start_qvel, start_qacc), (v, w)):",
        "for qvel, qacc in ((v, w),):",
        "the batch screens the demanded voltage at the chunk's end only",
    ),
    "batch-rls-ignores-floor": (
        "twin/batch/numerics.py",
        "on = ~(np.abs(dyf) + np.abs(yf) < s.excitation_floor)",
        "on = np.ones_like(yf, dtype=bool)",
        "the batch's RLS updates below the excitation floor",
    ),
    "batch-odometry-half-period": (
        "twin/batch/numerics.py",
        "period = time_s - self.time_s",
        "period = 2.0 * (time_s - self.time_s)",
        "the batch's odometry twist over twice the period",
    ),
    "ros2-no-type-hash": (
        "twin/ros2/dds.py",
        'text = prefix + (f"typehash={digest};" if digest else "")',
        'text = prefix',
        "Jazzy endpoints without their RIHS01 type hash in USER_DATA",
    ),
    "wheel-drop-one-side": (
        "twin/robot/sensors/wheel_drops.py",
        "return WheelDropReading(float(left > TRAVEL_M), float(right > TRAVEL_M))",
        "return WheelDropReading(float(left > TRAVEL_M), float(left > TRAVEL_M))",
        "the right wheel-drop switch reads the left wheel",
    ),
    "events-state-inverted": (
        "twin/io/kobuki_msgs.py",
        '"state": states[on[ticks, which].astype(int)]}',
        '"state": states[1 - on[ticks, which].astype(int)]}',
        "every bumper, cliff and wheel-drop event reports the opposite state",
    ),
    "world-surface-ignored": (
        "twin/robot/world.py",
        "points.append([x, y, top - dist] if geom >= 0 else [x, y, np.nan])",
        "points.append([x, y, 0.0] if geom >= 0 else [x, y, np.nan])",
        "place the robot at the floor's height whatever lies under it",
    ),
    "convert-poses-read-as-mean": (
        "twin/io/convert.py",
        'chosen, reason = "instant", "velocities from poses',
        'chosen, reason = "mean", "velocities from poses',
        "velocities from poses recorded as interval means: the dead time half a pose period short"),
    "convert-velocity-stamped-late": (
        "twin/io/convert.py",
        "velocities = Stream(p.t_s[centre], v, w)",
        "velocities = Stream(p.t_s[centre] + h / 2, v, w)",
        "a centred difference stamped at the window's three-quarter point: every velocity h/2 late"),
    "convert-keeps-the-last-repeat": (
        "twin/io/convert.py",
        "keep = np.r_[True, np.diff(t) > 0]",
        "keep = np.r_[np.diff(t) > 0, True]",
        "a repeated stamp keeps its last row, not its first (as read_mrclam)"),
    "streamcsv-header-ignored": (
        "twin/io/streamcsv.py",
        'measurement = header.get("measurement")',
        "measurement = None",
        "the two-stream CSV's recorded measurement model ignored"),
}


def make_copy(dest: Path) -> None:
    for name in COPY:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(src, dest / name)


def check_texts(names: list[str]) -> None:
    """Every mutation's text occurs exactly once where it says: checked for all before any test runs."""
    moved = []
    for name in names:
        file, old, _, _ = MUTATIONS[name]
        count = (ROOT / file).read_text().count(old)
        if count != 1:
            moved.append(f"{name} ({file}: its text occurs {count} times, expected once)")
    if moved:
        raise SystemExit("mutations whose code has moved (update their text): " + "; ".join(moved))


def mutate(root: Path, file: str, old: str, new: str) -> None:
    path = root / file
    path.write_text(path.read_text().replace(old, new))


#: The golden test catches any change of the paper profile's results at all; it is left out so that the table
#: shows which physics test catches each error.
SKIPPED = ("test_golden.py",)


#: Among the covering files these run first, so that the table names the test that guards the quantity (the
#: calibration and scenario tests catch most errors too, as a side effect, and slowly).
PHYSICS_FIRST = ("test_composition.py", "test_delta.py", "test_model.py", "test_twin_physics.py", "test_identify.py",
                 "test_identify_twin.py", "test_perturb_sweep.py", "test_tracking.py", "test_session.py")


def covering(root: Path, file: str) -> list[str]:
    """The test files that import the mutated module (by its dotted name), the physics tests first."""
    module = file.removesuffix(".py").replace("/", ".")
    parent, leaf = module.rsplit(".", 1)
    # `import twin.ros2.dds`, `from twin.ros2.dds import x` and `from twin.ros2 import dds, types` all cover it
    pattern = re.compile(rf"{re.escape(module)}\b|from {re.escape(parent)} import [^\n]*\b{re.escape(leaf)}\b")
    found = [p for p in (root / "tests").glob("test_*.py")
             if p.name not in SKIPPED and pattern.search(p.read_text())]
    rank = {name: i for i, name in enumerate(PHYSICS_FIRST)}
    return [str(p.relative_to(root)) for p in sorted(found, key=lambda p: (rank.get(p.name, len(rank)), p.name))]


def _pytest(root: Path, files: list[str], keep_going: bool) -> tuple[int, list[str]]:
    env = dict(os.environ, PYTHONPATH=str(root), PYTHONDONTWRITEBYTECODE="1")
    if MRCLAM is not None:
        env["TWIN_MRCLAM_DIR"] = str(MRCLAM)
    args = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rfE", *([] if keep_going else ["-x"]),
            *files]
    proc = subprocess.run(args, cwd=root, env=env, capture_output=True, text=True, timeout=TIMEOUT_S)
    # A failed test and an erroring one (a fixture, a collection) are both the code's fault.
    caught = re.findall(r"^(?:FAILED|ERROR) (\S+)", proc.stdout, flags=re.M)
    if proc.returncode == 2 and not caught:  # interrupted during collection: an import that broke
        caught = [f"(collection: {line})" for line in proc.stdout.splitlines() if "Error" in line][:1] or [
            "(collection error)"]
    return proc.returncode, caught


def run_tests(root: Path, file: str, keep_going: bool) -> tuple[int, list[str], float]:
    first = covering(root, file)
    rest = sorted(str(p.relative_to(root)) for p in (root / "tests").glob("test_*.py")
                  if str(p.relative_to(root)) not in first and p.name not in SKIPPED)
    tic = time.perf_counter()
    code, caught = 0, []
    try:
        for files in (first, rest):
            if files and (keep_going or not caught):
                c, got = _pytest(root, files, keep_going)
                code, caught = max(code, c), caught + got
    except subprocess.TimeoutExpired:
        return -1, [f"(the suite ran past {TIMEOUT_S:g} s: a hang, not a caught error)"], time.perf_counter() - tic
    return code, caught, time.perf_counter() - tic


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", choices=sorted(MUTATIONS), help="run only these mutations")
    parser.add_argument("--keep-going", action="store_true", help="run the whole suite per mutation")
    args = parser.parse_args()
    names = args.only or list(MUTATIONS)
    check_texts(names)
    if MRCLAM is None:
        print("note: the MRCLAM logs are not found (TWIN_MRCLAM_DIR, shared/data/mrclam): the real-data tests skip",
              file=sys.stderr)
    rows, survivors = [], []
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "pristine"
        make_copy(base)
        probe = subprocess.run([sys.executable, "-c", "import twin; print(twin.__file__)"], cwd=base,
                               env=dict(os.environ, PYTHONPATH=str(base)), capture_output=True, text=True)
        if not probe.stdout.strip().startswith(str(base)):
            raise SystemExit(f"the copy's package is not the one imported ({probe.stdout.strip()})")
        for name in names:
            file, old, new, what = MUTATIONS[name]
            work = Path(tmp) / name
            shutil.copytree(base, work)
            mutate(work, file, old, new)
            code, failed, seconds = run_tests(work, file, args.keep_going)
            caught = code > 0 and bool(failed)
            if not caught:
                survivors.append(name)
            rows.append((name, what, "caught" if caught else "SURVIVED", failed, seconds))
            print(f"{name:<22} {'caught' if caught else 'SURVIVED':<9} {seconds:6.1f} s  "
                  f"{', '.join(failed[:3]) or '-'}", flush=True)
            shutil.rmtree(work)
    print("\n| mutation | what it breaks | result | first failing test |\n|---|---|---|---|")
    for name, what, result, failed, _ in rows:
        print(f"| `{name}` | {what} | {result} | {('`' + failed[0] + '`') if failed else '-'} |")
    if survivors:
        raise SystemExit(f"mutations no test caught: {', '.join(survivors)}")


if __name__ == "__main__":
    main()
