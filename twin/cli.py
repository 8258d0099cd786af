"""The ``twin`` command: a thin shell over the Python API.

Arguments are parsed before any heavy import, so ``twin --help`` is fast.
Bad input ends with one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import math
import os
import sys
from pathlib import Path

# Pure constants, no numerics: importing them keeps `twin --help` fast.
from twin.limits import (
    KOBUKI_COMMAND_TIMEOUT_S,
    KOBUKI_OMEGA_MAX_RAD_S,
    KOBUKI_V_MAX_M_S,
    MAX_COMMAND_TIMEOUT_S,
    MAX_DURATION_S,
    MAX_SEED,
    MAX_STARTS,
    MAX_WORKERS,
    MIN_IDENTIFICATION_DURATION_S,
)

EXIT_BAD_INPUT = 2
EXIT_EXPECTATION_FAILED = 1
MAX_FIXED_DEAD_TIME_S = 1.0
MAX_REAL_TIME_FACTOR = 100.0
FOXGLOVE_PORT = 8765  # twin.io.foxglove_live.DEFAULT_PORT, written out: that module imports numpy (a test checks)
# twin.reduced.excitation.KINDS, written out because that module imports numpy, which would slow `twin --help`
# (a test checks they agree).
SIGNALS = ["steps", "prbs", "multisine", "chirp"]


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad arguments in one line, like every other bad input."""

    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def _number(low: float, high: float, *, integer: bool = False, low_open: bool = False):
    """An argparse type: a finite number in [low, high] ((low, high] with low_open)."""
    def parse(text: str):
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"must be {'an integer' if integer else 'a number'}, got {text!r}"
            ) from None
        ok = math.isfinite(value) and (value > low if low_open else value >= low) and value <= high
        if not ok:
            shown = (f"{low}, {high}" if integer else f"{low:g}, {high:g}")
            raise argparse.ArgumentTypeError(f"must be in {'(' if low_open else '['}{shown}], got {text}")
        return value
    return parse


def _timeout(text: str) -> float | None:
    """An argparse type: a command timeout in seconds, or ``none`` (held until the next command)."""
    if text.strip().lower() == "none":
        return None
    return _number(0.0, MAX_COMMAND_TIMEOUT_S, low_open=True)(text)


def _existing_file(text: str) -> str:
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a folder, expected a file")
    if not path.exists():
        raise argparse.ArgumentTypeError(f"{text}: file not found")
    return text


def _output_file(text: str) -> str:
    path = Path(text)
    if path.is_dir() or text.endswith(("/", "\\")):
        raise argparse.ArgumentTypeError(f"{text}: is a folder, expected a file name")
    if path.parent.exists() and not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: {path.parent} is not a folder")
    return text


def _existing_log(text: str) -> str:
    """A log: a file (.csv, .bag, .mcap, .db3) or a ROS 2 bag folder."""
    if not Path(text).exists():
        raise argparse.ArgumentTypeError(f"{text}: log not found")
    return text


def _existing_target(text: str) -> str:
    if not Path(text).exists():
        raise argparse.ArgumentTypeError(f"{text}: no such scenario file or folder")
    return text


BAG_EXTENSIONS = (".bag", ".mcap", ".db3")


def _file_output(text: str, extensions: tuple[str, ...], kind: str) -> str:
    """A file to write of one of ``extensions``, not a folder, in an existing folder."""
    path = Path(text)
    if path.suffix not in extensions:
        raise argparse.ArgumentTypeError(f"{text}: unknown {kind} extension (expected {', '.join(extensions)})")
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a folder, expected a {kind} file name")
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: folder {path.parent} does not exist")
    return text


def _bag_output(text: str) -> str:
    return _file_output(text, BAG_EXTENSIONS, "bag")


LOG_EXTENSIONS = (*BAG_EXTENSIONS, ".csv")
#: twin.io.convert's defaults and bounds, written out (that module imports numpy; a test checks they agree).
HALF_WINDOW_S, MAX_HALF_WINDOW_S = 0.05, 1.0


def _log_output(text: str) -> str:
    """A log to write: a bag file (.bag, .mcap, .db3) or the two-stream CSV (.csv), in an existing folder."""
    return _file_output(text, LOG_EXTENSIONS, "log")


def _junit_output(text: str) -> str:
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a folder, expected a JUnit file name")
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: folder {path.parent} does not exist")
    return text


def _pace(text: str) -> float:
    """A real-time factor, or ``max``: not held back."""
    if text.strip().lower() == "max":
        return math.inf
    return _number(0.0, MAX_REAL_TIME_FACTOR, low_open=True)(text)


def _dead_time(text: str):
    if text == "auto":
        return text
    return _number(0.0, MAX_FIXED_DEAD_TIME_S)(text)


VIDEO_SOURCES = (".rrd", ".yaml", ".yml")


def _video_source(text: str) -> str:
    text = _existing_file(text)
    if Path(text).suffix not in VIDEO_SOURCES:
        raise argparse.ArgumentTypeError(f"{text}: expected a recording (.rrd) or a scenario (.yaml)")
    return text


def _video_output(text: str) -> str:
    text = _output_file(text)
    if Path(text).suffix != ".mp4":
        raise argparse.ArgumentTypeError(f"{text}: the video is an MP4: name it .mp4")
    return text


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be WIDTHxHEIGHT, such as 1280x720, got {text!r}") from None
    if not all(64 <= side <= 3840 and side % 2 == 0 for side in (width, height)):
        raise argparse.ArgumentTypeError(f"each side must be even, from 64 to 3840 pixels, got {text}")
    return width, height


def _output_folder(text: str) -> str:
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a file, expected a folder")
    return text


# ------------------------------------------------------------------ options shared by several commands
MODEL_HELP = "MJCF scene (default: models/scene.xml)"


def _model_option(p, help: str = MODEL_HELP) -> None:
    p.add_argument("--model", metavar="PATH", type=_existing_file, help=help)


def _json_option(p, then: str) -> None:
    """``then``: what follows "print one JSON object" in the help (" instead of the table")."""
    p.add_argument("--json", action="store_true", help=f"print one JSON object{then}")


def _out_folder_option(p, default: str) -> None:
    p.add_argument("--out", metavar="DIR", type=_output_folder, help=f"output folder (default {default})")


def _no_record_option(p, picture: bool = False) -> None:
    p.add_argument("--no-record", action="store_true",
                   help="skip the Rerun recording (.rrd)" + (" and its picture (.png)" if picture else ""))


def _junit_option(p, help: str = "write the expectations' results as a JUnit XML report") -> None:
    p.add_argument("--junit", metavar="PATH.xml", type=_junit_output, help=help)


def _expectation_options(p, what: str) -> None:
    """`twin run` and `twin sweep`: skip the file's expect: block, or report it as JUnit."""
    p.add_argument("--no-expect", action="store_true", help=f"run without checking the {what}'s expect: block")
    _junit_option(p)


def _seed_option(p, of: str) -> None:
    p.add_argument("--seed", type=_number(0, MAX_SEED, integer=True), default=0, metavar="S",
                   help=f"seed of {of}, 0 to {MAX_SEED}")


def _workers_option(p, default: int | None, help: str) -> None:
    p.add_argument("--workers", type=_number(1, MAX_WORKERS, integer=True), default=default, metavar="N", help=help)


def _dead_time_option(p, help: str) -> None:
    p.add_argument("--dead-time", type=_dead_time, metavar="auto|SECONDS", help=help)


def _log_source_options(p, title: str, *, window: bool) -> None:
    """What names a robot's log: the fields of twin.io.bags.LogSource, each in the dest of its own name
    (_log_source builds the record from them). Without ``window`` the log is read whole."""
    g = p.add_argument_group(title)
    g.add_argument("--cmd-topic", metavar="TOPIC",
                   help="the Twist or TwistStamped topic (default /mobile_base/commands/velocity, else /cmd_vel, "
                        "else the only one)")
    g.add_argument("--odom-topic", metavar="TOPIC",
                   help="the nav_msgs/Odometry topic (default /odom, else the only one)")
    g.add_argument("--time", dest="time_source", choices=["auto", "header", "receive"], default="auto",
                   help="header stamps or the bag's receive times (default: header where a message has one)")
    g.add_argument("--command-timeout", dest="command_timeout_s", type=_timeout, default=KOBUKI_COMMAND_TIMEOUT_S,
                   metavar="SECONDS|none",
                   help="how long the robot holds a command without a new one (default %(default)s s, the "
                        "Kobuki's; none: until the next, as a robot without a timeout)")
    if window:
        g.add_argument("--start", dest="start_s", type=_number(0.0, 1e6), metavar="SECONDS",
                       help="start of the window (seconds into the log)")
        g.add_argument("--end", dest="end_s", type=_number(0.0, 1e6, low_open=True), metavar="SECONDS",
                       help="end of the window (seconds into the log)")
    else:
        p.set_defaults(start_s=None, end_s=None)


# ------------------------------------------------------------------ one function per command
def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="twin",
        description="MuJoCo digital twin of the TurtleBot 2: physics, identification of the "
                    "reduced model's delta1..delta4, and trajectory tracking (Siwek et al. 2022).")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in (_model_parser, _identify_parser, _calibrate_parser, _convert_parser, _run_parser, _sweep_parser,
                _check_parser, _ros_parser, _ros2_parser, _view_parser, _snapshot_parser, _video_parser,
                _figures_parser):
        add(sub)
    return parser


def _model_parser(sub) -> None:
    p = sub.add_parser("model", help="print the physical parameters and the analytic delta",
                       description="Print the twin's physical parameters (SI, as seen at the wheel) and "
                                   "the delta1..delta4 that its physics implies.")
    _model_option(p)
    p.add_argument("--world", metavar="NAME|PATH",
                   help="attach a world: a built-in one (models/worlds/README.md) or an MJCF file")
    _json_option(p, " instead of a table")
    p.set_defaults(handler=_cmd_model)


def _identify_parser(sub) -> None:
    p = sub.add_parser("identify", help="identify delta1..delta4 by Levenberg-Marquardt (the paper's Table 2)",
                       description="Identify delta1..delta4 of the reduced model by Levenberg-Marquardt from "
                                   "random starts, from an excitation run on the twin or from a robot's log "
                                   "(--data: a ROS 1 or ROS 2 bag, or a CSV: the two-stream stream,t,v,omega of "
                                   "twin convert, or t,v_cmd,omega_cmd,v,omega, in s, m/s, rad/s).")
    _model_option(p)
    p.add_argument("--scenario", metavar="SCENARIO.yaml", type=_existing_file,
                   help="excite the twin this scenario describes: its model, odometry and drive profile "
                        "(drive.profile: kobuki identifies the real base's command path)")
    p.add_argument("--data", metavar="LOG", type=_existing_log,
                   help="identify from a robot's log instead of the twin: a ROS 1 .bag, a ROS 2 bag (a folder with "
                        "metadata.yaml, or one .mcap or .db3 file) or a CSV (stream,t,v,omega as twin convert "
                        "writes it, or t,v_cmd,omega_cmd,v,omega)")
    p.add_argument("--form", choices=["eq21", "eq5"], default="eq21",
                   help="how to print delta beside the paper's Table 2: eq21, delta2 dw/dt = -delta4 w + w_d (the "
                        "project's), or eq5 as the paper prints it, dw/dt = -delta4 w + w_d/delta2 (docs/model.md)")
    _dead_time_option(p, f"input delay of the model: 'auto' searches 0 to 0.5 s (the default with --data); a number "
                         f"(0 to {MAX_FIXED_DEAD_TIME_S:g} s) fixes it; the twin has none (default 0 without --data)")
    p.add_argument("--bag", metavar="PATH", type=_bag_output,
                   help="also write the fitted excitation as a bag (.mcap, .db3 or .bag by extension), and the "
                        "held-out one beside it with a -validation suffix")
    p.add_argument("--starts", type=_number(1, MAX_STARTS, integer=True), default=4, metavar="N",
                   help=f"random starts, 1 to {MAX_STARTS} (default 4, as in the paper)")
    _seed_option(p, "the starts and the excitation")
    p.add_argument("--duration", type=_number(MIN_IDENTIFICATION_DURATION_S, MAX_DURATION_S), default=60.0,
                   metavar="SECONDS",
                   help=f"length of each twin excitation, {MIN_IDENTIFICATION_DURATION_S:g} to {MAX_DURATION_S:g} s "
                        f"(default 60)")
    # twin.reduced.excitation.KINDS, written out: importing it (scipy) would slow `twin --help`.
    p.add_argument("--signal", default="multisine", choices=SIGNALS, help="excitation to fit on (default multisine)")
    p.add_argument("--validation-signal", default="steps", choices=SIGNALS,
                   help="held-out excitation, with seed S+1 (default steps)")
    p.add_argument("--measurement", default=None, choices=["mean", "instant"],
                   help="how v, omega were measured: 'mean' over the last period, as the Kobuki's odometry reports "
                        "them (the default for the twin and for odometry with child frame base_footprint), or "
                        "'instant' (the default for other logs)")
    p.add_argument("--save", metavar="PATH.yaml", type=_output_file,
                   help="write the identified delta here (default: a new recordings/identified_delta-<UTC>.yaml "
                        "each run, copied to recordings/identified_delta.yaml, the latest)")
    _json_option(p, " instead of tables")
    _no_record_option(p, picture=True)
    _log_source_options(p, "reading the log (with --data)", window=True)
    p.set_defaults(handler=_cmd_identify)


def _calibrate_parser(sub) -> None:
    p = sub.add_parser("calibrate", help="fit the twin's physical parameters to a robot's log",
                       description="Fit physical parameters of the MJCF and the firmware (the keys of twin model "
                                   "--json) so that the full MuJoCo twin, driven by the log's commands, reproduces "
                                   "the log's odometry. Writes a calibrated model that --model accepts everywhere, "
                                   "a report with intervals, and a Rerun recording. See docs/calibration.md.")
    p.add_argument("log", metavar="LOG", type=_existing_log,
                   help="any log that twin identify --data reads: a ROS 1 .bag, a ROS 2 bag or a CSV (twin convert "
                        "makes one of other logs)")
    p.add_argument("--params", metavar="NAME,...",
                   help="parameters to fit (default kDT,viscous_friction_N_m_s, what a command-plus-odometry log "
                        "identifies); also kPT, kPR, battery_V, resistance_ohm, mass_kg, yaw_inertia_kg_m2")
    _model_option(p, "MJCF to start from (default models/scene.xml)")
    _out_folder_option(p, "recordings/calibration")
    _dead_time_option(p, f"the commands' delay: 'auto' (default) takes the reduced model's search on the log; a "
                         f"number (0 to {MAX_FIXED_DEAD_TIME_S:g} s) fixes it")
    p.add_argument("--starts", type=_number(1, 20, integer=True), default=3, metavar="N",
                   help="fits from N starts: the log's delta, the nominal robot, random ones (1 to 20, default 3)")
    _seed_option(p, "the random starts")
    _workers_option(p, 2, f"processes for the Jacobian's rollouts, 1 to {MAX_WORKERS} (default 2)")
    _json_option(p, " instead of the report")
    _no_record_option(p, picture=True)
    _log_source_options(p, "reading the log", window=False)
    p.set_defaults(handler=_cmd_calibrate)


def _convert_parser(sub) -> None:
    p = sub.add_parser("convert", help="convert a robot's logs that are not bags (MRCLAM, CSV, TUM or motion-capture "
                                       "poses) to a bag or the two-stream CSV",
                       description="Convert a robot's commands and its measured motion, one file of each (or one "
                                   "file with both) in either order, to a log that twin identify --data and twin "
                                   "calibrate read. Each input's kind is found from its content: MRCLAM's commands "
                                   "and ground truth (.gz too), TUM poses, a CSV of commands (t,v_cmd,omega_cmd), of "
                                   "velocities (t,v,omega), of poses (t,x,y,yaw or a quaternion), the two-stream CSV "
                                   "(stream,t,v,omega) or the one-grid CSV. Poses become body-frame velocities by a "
                                   "centred difference, recorded as the 'instant' measurement model. Each stream "
                                   "keeps its own timestamps. See docs/identification.md, \"Your own logs\".")
    p.add_argument("inputs", nargs="+", metavar="INPUT", type=_existing_file,
                   help="the files: commands and measured motion (poses or velocities), in either order")
    p.add_argument("--out", required=True, metavar="LOG", type=_log_output,
                   help="the log to write: a ROS 1 .bag, a ROS 2 .mcap or .db3, or the two-stream .csv")
    p.add_argument("--measurement", default=None, choices=["mean", "instant"],
                   help="how the velocities were measured, recorded for twin identify (default: 'instant' for "
                        "velocities from poses, the file's own for a two-stream CSV, 'mean' for other velocities, "
                        "as odometry reports them)")
    p.add_argument("--half-window", dest="half_window_s", default=None, metavar="SECONDS",
                   type=_number(0.0, MAX_HALF_WINDOW_S, low_open=True),
                   help=f"half the centred difference's window for poses, (0, {MAX_HALF_WINDOW_S:g}] s (default "
                        f"{HALF_WINDOW_S:g})")
    p.add_argument("--start", dest="start_s", type=_number(0.0, 1e6), metavar="SECONDS",
                   help="start of the window kept (seconds from the first command or measurement, as twin identify "
                        "--start counts them)")
    p.add_argument("--end", dest="end_s", type=_number(0.0, 1e6, low_open=True), metavar="SECONDS",
                   help="end of the window kept (the same seconds)")
    _json_option(p, " instead of the summary")
    p.set_defaults(handler=_cmd_convert)


def _run_parser(sub) -> None:
    p = sub.add_parser("run", help="run a tracking scenario on the twin and the reduced model",
                       description="Run a scenario (scenarios/*.yaml): the paper's kinematic and dynamic "
                                   "controllers drive the MuJoCo twin and the reduced model in the same run. "
                                   "Prints both plants' tracking metrics beside the paper's.")
    p.add_argument("scenario", metavar="SCENARIO.yaml", type=_existing_file)
    _model_option(p, "MJCF instead of the scenario's model (a `twin calibrate` model, say)")
    _out_folder_option(p, "recordings/")
    p.add_argument("--duration", type=_number(0.0, MAX_DURATION_S, low_open=True), metavar="SECONDS",
                   help=f"override the scenario's duration_s, (0, {MAX_DURATION_S:g}] s and at least one control "
                        f"period")
    p.add_argument("--bag", metavar="PATH", type=_bag_output,
                   help="also write the run as a bag (.mcap, .db3 or .bag by extension): commands, /odom, /tf, "
                        "/joint_states, /ground_truth, /reference, /clock")
    _expectation_options(p, "scenario")
    _json_option(p, " instead of the table")
    _no_record_option(p)
    _live_options(p)
    p.set_defaults(handler=_cmd_run)


def _live_options(p) -> None:
    """`twin run`: watch the run as it goes (twin/io/live.py), paced for the watcher; results unchanged."""
    g = p.add_argument_group("watching the run live (docs/recording.md, \"Watching a run\")")
    g.add_argument("--view", action="store_true",
                   help="show the run in MuJoCo's interactive viewer (needs a display)")
    g.add_argument("--foxglove", nargs="?", const=FOXGLOVE_PORT, type=_number(0, 65535, integer=True),
                   metavar="PORT", help=f"serve the run to Foxglove on ws://127.0.0.1:PORT (default "
                                        f"{FOXGLOVE_PORT}; 0: a free port); needs pip install -e '.[foxglove]'")
    g.add_argument("--wait-for-client", action="store_true",
                   help="with --foxglove: start the run only once a client has subscribed")
    g.add_argument("--real-time-factor", type=_pace, metavar="X|max",
                   help=f"with --view or --foxglove: run X times faster than real time, (0, "
                        f"{MAX_REAL_TIME_FACTOR:g}] (default 1), or max: as fast as it goes")


def _sweep_parser(sub) -> None:
    p = sub.add_parser("sweep", help="perturbation sweep: delta and tracking against payload, wear, motors...",
                       description="Run a perturbation sweep (scenarios/sweeps/*.yaml): for each variant, the "
                                   "analytic and re-identified delta, and tracking with (a) the nominal delta, "
                                   "(b) re-identified delta, (c) on-line adaptation. Resumable.")
    p.add_argument("sweep", metavar="SWEEP.yaml", type=_existing_file)
    _model_option(p, "MJCF every variant perturbs, instead of the scenario's model (a `twin calibrate` model, say)")
    _workers_option(p, None, f"parallel variants, 1 to {MAX_WORKERS} (default: every core)")
    p.add_argument("--backend", choices=["auto", "local", "batch", "ray"], default="auto",
                   help="auto (default): batch where the scenario allows it with 100 variants or more per worker, "
                        "else local; local: one variant per worker process; batch: variants stepped together in "
                        "each worker (twin/batch; the same rows, 1.46x faster on 1000 variants on a 2-core machine: "
                        "docs/performance.md); ray: a Ray cluster")
    p.add_argument("--threads", type=_number(1, MAX_WORKERS, integer=True), default=1, metavar="N",
                   help="physics threads in each batch (the batch backend; default 1)")
    p.add_argument("--ray-address", metavar="ADDR", help="host:port of a Ray cluster (default: a local Ray)")
    p.add_argument("--resume", action="store_true", help="continue a sweep in --out, skipping finished variants")
    _out_folder_option(p, "recordings/sweeps/<name>")
    _json_option(p, " (progress stays on stderr)")
    _expectation_options(p, "sweep")
    p.set_defaults(handler=_cmd_sweep)


def _check_parser(sub) -> None:
    p = sub.add_parser("check", help="run scenarios and sweeps as CI checks: expectations, exit codes, JUnit",
                       description="Run every scenario and sweep file named (and those directly inside the folders "
                                   "named), check each file's expect: block, print a summary and write one JUnit "
                                   "report. Exit code 0 when every expectation holds, 1 when one fails or a run "
                                   "breaks, 2 for bad input (every file is validated before anything runs).")
    p.add_argument("targets", nargs="+", metavar="DIR|FILE", type=_existing_target)
    _out_folder_option(p, "recordings/check")
    _junit_option(p, "write one JUnit XML report")
    _workers_option(p, 1, f"files run in parallel, 1 to {MAX_WORKERS} (default 1)")
    _json_option(p, " instead of the summary")
    p.set_defaults(handler=_cmd_check)


def _ros_parser(sub) -> None:
    p = sub.add_parser("ros", help="ROS 1: the twin as the Kobuki base on a live master, the controller as a node",
                       description="ROS 1 nodes (rospy: Debian's /usr/bin/python3, see the README's ROS 1 section).")
    ros = p.add_subparsers(dest="ros_command", required=True, metavar="NODE")
    _ros_base_parser(ros, 1)
    _ros_controller_parser(ros, 1)


def _ros2_parser(sub) -> None:
    p = sub.add_parser("ros2", help="ROS 2 over DDS: the twin as kobuki_ros's node, the controller as a node",
                       description="ROS 2 nodes spoken over DDS with the cyclonedds binding, no ROS 2 install "
                                   "needed (pip install 'twin[ros2]'; docs/ros2.md).")
    ros = p.add_subparsers(dest="ros_command", required=True, metavar="NODE")
    _ros_base_parser(ros, 2)
    _ros_controller_parser(ros, 2)


def _dds_options(q) -> None:
    q.add_argument("--domain-id", type=_number(0, 232, integer=True), metavar="N",
                   help="the DDS domain (default: ROS_DOMAIN_ID, else 0)")
    q.add_argument("--namespace", metavar="NS", default="", help="the node's namespace (default: none, /)")
    q.add_argument("--distro", choices=("humble", "jazzy"), default="jazzy",
                   help="the ROS 2 distribution's wire conventions: its GID size and type hashes (default jazzy)")


def _ros_base_parser(ros, version: int) -> None:
    if version == 1:
        q = ros.add_parser("base", help="the twin as the mobile_base node (kobuki_node's topics)",
                           description="Run the twin as the ROS 1 node mobile_base: it takes Twist commands on "
                                       "/mobile_base/commands/velocity and /cmd_vel and publishes /odom, /tf, "
                                       "/tf_static, /joint_states, /mobile_base/sensors/imu_data and /ground_truth "
                                       "at 50 Hz, and with a scenario's sensors the Kobuki's bumper, cliff and "
                                       "wheel-drop events, /mobile_base/sensors/core and /scan. Services "
                                       "~pause_physics, ~unpause_physics, ~reset_simulation, ~step.")
    else:
        q = ros.add_parser("base", help="the twin as kobuki_ros's node (its topics, QoS and parameters)",
                           description="Run the twin as kobuki_ros's ROS 2 node over DDS: it takes Twist "
                                       "commands on commands/velocity and cmd_vel and publishes odom, tf, "
                                       "tf_static, joint_states, sensors/imu_data, ground_truth and, with a "
                                       "scenario's sensors, the Kobuki's events, sensors/core and scan. Services "
                                       "~/pause_physics, ~/unpause_physics, ~/reset_simulation, ~/step.")
        _dds_options(q)
    _model_option(q)
    q.add_argument("--scenario", metavar="SCENARIO.yaml", type=_existing_file,
                   help="take the initial pose, the model and the command latency from this scenario")
    q.add_argument("--real-time-factor", type=_number(0.0, MAX_REAL_TIME_FACTOR, low_open=True), default=None,
                   metavar="F", help=f"with --sim-time: run F times faster than real time (0 to "
                                     f"{MAX_REAL_TIME_FACTOR:g}; default 1); with --lockstep: at most F times "
                                     f"(default: as fast as the controllers answer)")
    q.add_argument("--sim-time", action="store_true", help="publish /clock and stamp messages in simulated time")
    q.add_argument("--lockstep", action="store_true",
                   help="advance a period only when every controller has answered the last odometry (implies "
                        "--sim-time)")
    q.add_argument("--lockstep-timeout", type=_number(0.0, 60.0, low_open=True), default=None, metavar="SECONDS",
                   help="with --lockstep: wall-clock time to wait for an answer, then go on and count a timeout "
                        "(default 1)")
    q.add_argument("--paused", action="store_true", help="start paused (unpause or step it through the services)")
    q.add_argument("--duration", type=_number(0.0, MAX_DURATION_S, low_open=True), metavar="SECONDS",
                   help="stop after this much simulated time (default: until SIGINT or SIGTERM)")
    q.add_argument("--record", metavar="PATH.rrd", type=_output_file,
                   help="write a Rerun recording of the session when the node ends")
    q.set_defaults(handler=functools.partial(_cmd_ros_base, version=version))


def _ros_controller_parser(ros, version: int) -> None:
    topic = "/mobile_base/commands/velocity" if version == 1 else "commands/velocity"
    q = ros.add_parser("controller", help="the paper's controller stack as a node (for the twin or a robot)",
                       description=f"Track a scenario's reference over ROS {version}: subscribe to odometry, "
                                   f"publish {topic} at the controller rate, with the scenario's "
                                   f"laws, gains and delta. Limits every command to the Kobuki's "
                                   f"{KOBUKI_V_MAX_M_S:g} m/s and {KOBUKI_OMEGA_MAX_RAD_S:.3g} rad/s and stops on "
                                   "lost odometry. Prints the paper-style metrics at the end.")
    q.add_argument("scenario", metavar="SCENARIO.yaml", type=_existing_file)
    q.add_argument("--duration", type=_number(0.0, MAX_DURATION_S, low_open=True), metavar="SECONDS",
                   help="override the scenario's duration_s")
    q.add_argument("--lockstep", action="store_true",
                   help="answer every odometry message (for a base run with --lockstep)")
    if version == 2:
        _dds_options(q)
    _model_option(q, "the model whose analytic delta a scenario with delta source analytic uses")
    _json_option(q, ", as twin run --json")
    q.set_defaults(handler=functools.partial(_cmd_ros_controller, version=version))


def _view_parser(sub) -> None:
    p = sub.add_parser("view", help="open a recording in the Rerun viewer",
                       description="Open a recording (.rrd) in the Rerun viewer: the latest in recordings/ by default.")
    p.add_argument("recording", nargs="?", metavar="RECORDING", type=_existing_file,
                   help="a .rrd file (default: the newest in recordings/)")
    p.set_defaults(handler=_cmd_view)


def _snapshot_parser(sub) -> None:
    p = sub.add_parser("snapshot", help="render a recording to a PNG, headless, in Rerun's own viewer",
                       description="Render a recording's default layout to a PNG with Rerun's viewer running headless "
                                   "on software Vulkan (Debian: mesa-vulkan-drivers), bound to 127.0.0.1.")
    p.add_argument("recording", metavar="RECORDING", type=_existing_file)
    p.add_argument("--at", type=_number(0.0, MAX_DURATION_S), metavar="SECONDS",
                   help=f"time to show, 0 to {MAX_DURATION_S:g} s (default: the end of the run)")
    p.add_argument("--out", required=True, metavar="PNG", type=_output_file)
    p.set_defaults(handler=_cmd_snapshot)


def _video_parser(sub) -> None:
    p = sub.add_parser("video", help="render a run to an MP4, headless, with MuJoCo's renderer",
                       description="Render a run to an H.264 MP4 with MuJoCo's own renderer (headless: MUJOCO_GL=egl "
                                   "by default, or osmesa), from a `twin run` recording (.rrd: the bodies' recorded "
                                   "poses) or a scenario (run here). Needs pip install -e '.[video]' (PyAV).")
    p.add_argument("source", metavar="RECORDING.rrd|SCENARIO.yaml", type=_video_source)
    p.add_argument("--out", required=True, metavar="VIDEO.mp4", type=_video_output)
    p.add_argument("--camera", choices=["chase", "top"], default="chase",
                   help="chase: behind and above the robot; top: straight down on the whole run (default chase)")
    p.add_argument("--speed", type=_number(0.0, MAX_REAL_TIME_FACTOR, low_open=True), default=1.0, metavar="X",
                   help=f"simulated seconds per second of video, (0, {MAX_REAL_TIME_FACTOR:g}] (default 1: real "
                        f"speed)")
    p.add_argument("--fps", type=_number(1, 120, integer=True), default=30, metavar="N",
                   help="frames per second of video, 1 to 120 (default 30)")
    p.add_argument("--size", type=_size, default=(1280, 720), metavar="WxH",
                   help="frame size in pixels, even numbers from 64 to 3840 (default 1280x720)")
    p.add_argument("--duration", type=_number(0.0, MAX_DURATION_S, low_open=True), metavar="SECONDS",
                   help="only the run's first SECONDS (a scenario is run only that long)")
    _model_option(p, "MJCF instead of the scenario's model (a scenario only)")
    p.set_defaults(handler=_cmd_video)


def _figures_parser(sub) -> None:
    p = sub.add_parser("figures", help="paper-style figures (PNG) of a run, with matplotlib",
                       description="Write the paths, pose errors and velocity errors of a saved run (.npz from "
                                   "`twin run`) as PNG figures like the paper's Figs. 5-6.")
    p.add_argument("result", metavar="RESULT.npz", type=_existing_file)
    p.add_argument("--out", required=True, metavar="DIR", type=_output_folder)
    p.set_defaults(handler=_cmd_figures)


def _cmd_model(args) -> int:
    from twin.robot.build import load_twin
    from twin.robot.summary import format_summary, model_summary
    from twin.robot.world import resolve_world

    world = resolve_world(args.world, Path.cwd()) if args.world is not None else None
    summary = model_summary(load_twin(args.model, world=world))
    print(json.dumps(summary, indent=2) if args.json else format_summary(summary))
    return 0


def _log_source(args, path: str):
    """The twin.io.bags.LogSource that the log-source options name (their dests are its fields)."""
    from twin.io.bags import LogSource

    return LogSource(path, **{f.name: getattr(args, f.name) for f in dataclasses.fields(LogSource)
                              if f.name != "path"})


def _identify_log(args):
    from twin.errors import ConfigError
    from twin.studies.identification import identify_data

    if args.scenario:
        raise ConfigError("--scenario: describes a twin to excite; with --data the log is identified instead")
    if args.bag:
        raise ConfigError("--bag: writes the twin's excitation; with --data there is none to write")
    return identify_data(_log_source(args, args.data), starts=args.starts, seed=args.seed,
                         measurement=args.measurement, dead_time=args.dead_time or "auto")


def _identify_twin(args):
    from twin.errors import ConfigError
    from twin.io.bags import LogSource
    from twin.studies.identification import identify_twin

    given = [f.name for f in dataclasses.fields(LogSource) if f.name != "path" and getattr(args, f.name) != f.default]
    if given:
        raise ConfigError(f"{FLAGS[given[0]]}: only with --data")
    if args.dead_time not in (None, 0.0):
        raise ConfigError("--dead-time: the twin has no transport delay; only with --data")
    twin = None
    if args.scenario:
        from twin.io.scenario import load_scenario
        from twin.robot.build import load_twin
        from twin.studies.tracking import scenario_twin

        scenario = load_scenario(args.scenario)
        twin = scenario_twin(scenario, load_twin(args.model or scenario.model, world=scenario.world))
    return identify_twin(args.model, starts=args.starts, seed=args.seed, duration_s=args.duration,
                         signal=args.signal, validation_signal=args.validation_signal,
                         measurement=args.measurement or "mean", twin=twin, scenario=args.scenario)


def _cmd_identify(args) -> int:
    from twin.io.atomic import write_text
    from twin.io.datafiles import LATEST_DELTA_FILE, save_delta, unused_path
    from twin.io.progress import Progress
    from twin.studies.run import utc_stamp

    progress = Progress("twin identify")
    if not args.data:  # a log is read (and refused, as bad input, in one line) before anything is said
        progress.stage("the twin's excitation runs and the fit")
    report = _identify_log(args) if args.data else _identify_twin(args)
    progress.stage("fitted: the files, the recording and the figure" if not args.no_record else "fitted: the files")
    report.form = args.form  # a way of printing: the saved delta stays eq21, the form every scenario reads
    stamp = utc_stamp()
    # Each run its own file; without --save also copied to the latest's stable name, which scenarios may name.
    target = Path(args.save) if args.save else unused_path(
        LATEST_DELTA_FILE.with_name(f"{LATEST_DELTA_FILE.stem}-{stamp}{LATEST_DELTA_FILE.suffix}"))
    path = save_delta(target, report.result.delta, source=report.source, ci95=report.result.ci95,
                      validation=report.validation.as_dict(), dead_time_s=report.result.dead_time_s)
    saved = {"delta_file": str(path), "latest": None}
    outputs = [path]
    if not args.save:
        write_text(LATEST_DELTA_FILE, path.read_text())
        saved["latest"] = str(LATEST_DELTA_FILE)
        outputs.append(LATEST_DELTA_FILE)
    if args.bag:
        from twin.io.bags import write_excitation_bag

        bag = Path(args.bag)
        outputs.append(write_excitation_bag(report.excitation_runs["fit"], bag))
        outputs.append(write_excitation_bag(report.excitation_runs["validation"],
                                            bag.with_name(f"{bag.stem}-validation{bag.suffix}")))
    if not args.no_record:
        from twin.io.figures import write_identification_figure
        from twin.io.recording import write_identification_recording

        rrd = unused_path(path.parent / f"identify-{stamp}.rrd")
        outputs += write_identification_recording(report, rrd)
        outputs.append(write_identification_figure(report, rrd.with_suffix(".png")))
    if args.json:
        out = report.as_dict()
        out["saved"] = saved
        out["outputs"] = [str(p) for p in outputs]
        print(json.dumps(out, indent=2))
    else:
        print(report.provenance_text())
        print(report.tables())
        for p in outputs:
            note = ""
            if str(p) == saved["delta_file"]:
                note = " (delta; a scenario names it as delta: {source: file, path: ...})"
            elif str(p) == saved["latest"]:
                note = " (the same, under the latest's name)"
            print(f"wrote {p}{note}")
    return 0


def _cmd_convert(args) -> int:
    from twin.io.convert import convert_files

    converted, path = convert_files(args.inputs, args.out, measurement=args.measurement,
                                    half_window_s=args.half_window_s, start_s=args.start_s, end_s=args.end_s)
    doc = {**converted.as_dict(), "out": str(path)}
    if args.json:
        print(json.dumps(doc, indent=2))
        return 0
    for i in converted.inputs:
        repeats = f", {i.repeats} repeated stamps dropped" if i.repeats else ""
        print(f"{i.path}: {i.kind}, {i.rows} rows ({' and '.join(i.holds)}{repeats})")
    d = converted.differentiation
    if d is not None:
        print(f"velocities from {d.poses} poses: {d.velocities}, by a {d.method}")
    print(f"{doc['commands']} commands and {doc['measurements']} measurements over {doc['span_s']:.1f} s, each on its "
          f"own clock; measurement model {converted.measurement} ({converted.measurement_reason})")
    print(f"wrote {path}")
    return 0


def _outcome_dict(o) -> dict:
    return {"name": o.expectation.name, "value": o.value, "bound": o.expectation.bound.text(), "passed": o.passed}


def _cmd_calibrate(args) -> int:
    from twin.io.progress import Progress
    from twin.studies.calibration import calibrate, parse_params
    from twin.studies.calibration_result import format_report

    out = Path(args.out or "recordings/calibration")
    result = calibrate(_log_source(args, args.log), params=parse_params(args.params), model_path=args.model,
                       out_dir=out, starts=args.starts, seed=args.seed, dead_time=args.dead_time or "auto",
                       workers=args.workers, progress=Progress("twin calibrate"))
    outputs = [result.model_path]
    if not args.no_record:
        from twin.io.figures import write_calibration_figure
        from twin.io.recording import write_calibration_recording

        outputs += write_calibration_recording(result.series, result.costs, out / "calibration.rrd",
                                               title=f"twin calibrate {args.log}")
        outputs.append(write_calibration_figure(result, out / "calibration.png"))
    from twin.io.atomic import write_text

    doc = result.as_dict()
    outputs.append(write_text(out / "calibration.json", json.dumps(doc, indent=2) + "\n"))
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        print(format_report(result))
        for path in outputs:
            if path is not None:
                print(f"wrote {path}")
    if not result.passed:
        failed = [c for c in result.checks if not c.passed]
        print(f"twin calibrate: the calibration fails {len(failed)} of its own checks, so no model was written: "
              f"{failed[0].name}: {failed[0].detail}", file=sys.stderr)
        return 1
    return 0


def _cmd_run(args) -> int:
    from twin.control.metrics import format_metrics_table, format_navigation
    from twin.io.expectations import evaluate
    from twin.io.scenario import load_scenario
    from twin.studies.run import run_scenario

    scenario = load_scenario(args.scenario)
    live = _live_views(args, scenario)
    if scenario.payload_step is not None:
        return _run_payload_study(args, scenario)

    recorders = ()
    if not args.no_record:
        from twin.io.recording import write_tracking_recording

        recorders = (lambda result, stem: write_tracking_recording(result, stem.with_suffix(".rrd")),)
    if args.bag:
        from twin.io.bags import write_run_bag

        recorders = (*recorders, lambda result, stem: [write_run_bag(result, args.bag)])
    outputs = run_scenario(scenario, out_dir=args.out, duration_s=args.duration, recorders=recorders,
                           model=args.model, watchers=live.watchers)
    r = outputs.result
    outcomes = [] if args.no_expect else evaluate(r.scenario.expectations, r.results_dict())
    from twin.io.provenance import provenance_line

    text = [f"scenario {r.scenario.name}: {r.t[-1]:.0f} s simulated in {r.wall_s:.2f} s "
            f"({r.t[-1] / r.wall_s:.0f}x real time)", provenance_line(r.provenance()),
            format_metrics_table(r.results_dict(), duration_s=float(r.t[-1]))]
    if r.scenario.controller.behaviour == "random_walker":
        text[2] = ("the random walker tracks no path: the tracking errors against the scenario's trajectory say "
                   "nothing (twin run --json has them); its run is the navigation figures below")
    navigation = r.results_dict()["twin"].get("navigation")
    if navigation is not None:
        text.append(format_navigation(navigation))
    as_dict = outputs.as_dict
    if live.watchers:
        text.append(live.summary())
        as_dict = lambda: {**outputs.as_dict(), "live": live.as_dict()}  # noqa: E731
    return _report_checked_run(args, r.scenario.name, outcomes, as_dict, text, outputs.paths)


@dataclasses.dataclass
class _Live:
    """What watches a `twin run`: the views, and the pacer in front of them."""

    viewer: object = None
    foxglove: object = None
    pacer: object = None

    @property
    def watchers(self) -> list:
        return [w for w in (self.pacer, self.viewer, self.foxglove) if w is not None]

    def as_dict(self) -> dict:
        doc = {"real_time_factor": None if math.isinf(self.pacer.real_time_factor) else self.pacer.real_time_factor,
               "held_s": self.pacer.waited_s}
        if self.viewer is not None:
            doc["viewer"] = {"opened": self.viewer.opened, "ticks_shown": self.viewer.ticks_shown}
        if self.foxglove is not None:
            doc["foxglove"] = {"url": self.foxglove.url, "messages": self.foxglove.messages}
        return doc

    def summary(self) -> str:
        parts = []
        if self.viewer is not None:
            parts.append(f"{self.viewer.ticks_shown} ticks shown in MuJoCo's viewer")
        if self.foxglove is not None:
            parts.append(f"{self.foxglove.messages} messages served to Foxglove on {self.foxglove.url}")
        return "watched live: " + "; ".join(parts)


def _live_views(args, scenario) -> _Live:
    """The live views `twin run` was asked for, checked and started before the run: a missing display or a port
    in use is one line before anything runs. The Foxglove address goes to stderr, so that --json stays JSON."""
    from twin.errors import ParameterError

    if args.real_time_factor is not None and not (args.view or args.foxglove is not None):
        raise ParameterError("real_time_factor", "only with --view or --foxglove")
    if args.wait_for_client and args.foxglove is None:
        raise ParameterError("wait_for_client", "only with --foxglove")
    live = _Live()
    if not (args.view or args.foxglove is not None):
        return live
    if scenario.payload_step is not None:
        raise ParameterError("view" if args.view else "foxglove",
                             "a payload-step study is several runs, which are not shown live")
    from twin.io.live import Pacer

    if args.view:
        from twin.io.mujoco_viewer import MujocoViewer, check_display

        check_display()
        live.viewer = MujocoViewer()
    if args.foxglove is not None:
        from twin.io.foxglove_live import FoxgloveLive

        live.foxglove = FoxgloveLive(args.foxglove, wait_for_subscriptions=1 if args.wait_for_client else 0)
        url = live.foxglove.serve()
        waiting = "; waiting for a client" if args.wait_for_client else ""
        print(f"twin run: serving the run to Foxglove on {url} (open a Foxglove WebSocket connection to it, or "
              f"{live.foxglove.app_url()}){waiting}", file=sys.stderr, flush=True)
    live.pacer = Pacer(1.0 if args.real_time_factor is None else args.real_time_factor,
                       watched=lambda: live.foxglove is not None or live.viewer.watched())
    return live


def _cmd_sweep(args) -> int:
    from twin.io.expectations import evaluate_sweep
    from twin.io.progress import Progress
    from twin.studies.sweep import run_sweep
    from twin.studies.sweep_report import format_summary
    from twin.studies.sweep_spec import load_sweep

    spec = load_sweep(args.sweep)
    out = args.out or f"recordings/sweeps/{spec.name}"
    outcome = run_sweep(spec, out, workers=args.workers, backend=args.backend, ray_address=args.ray_address,
                        resume=args.resume, progress=Progress("twin sweep"), model_path=args.model,
                        threads=args.threads)
    outcomes = [] if args.no_expect else evaluate_sweep(spec.expectations, outcome.rows)
    from twin.io.provenance import provenance_line

    text = [f"sweep {spec.name}: {len(outcome.rows)} variants ({outcome.ran} run, {outcome.skipped} already "
            f"done) in {outcome.wall_s:.1f} s", provenance_line(outcome.provenance), format_summary(spec, outcome.rows)]
    return _report_checked_run(args, spec.name, outcomes, outcome.as_dict, text, outcome.outputs)


def _report_checked_run(args, name: str, outcomes, as_dict, text: list[str], paths) -> int:
    """The end of `twin run` and `twin sweep`: the JUnit report, then JSON (with the expectations) or the text
    and the expectations' table, and the exit code the expectations give."""
    from twin.io.expectations import format_outcomes, write_junit

    if args.junit:
        write_junit(args.junit, [(name, outcomes, None)])
    if args.json:
        doc = as_dict()
        doc["expectations"] = [_outcome_dict(o) for o in outcomes]
        print(json.dumps(doc, indent=2))
    else:
        print("\n".join(text))
        if outcomes:
            print()
            print(format_outcomes(outcomes))
        for path in paths:
            print(f"wrote {path}")
    return EXIT_EXPECTATION_FAILED if any(not o.passed for o in outcomes) else 0


def _cmd_ros_base(args, version: int) -> int:
    from twin.errors import ConfigError
    from twin.io.scenario import load_scenario
    from twin.ros.session import LockStep, base_from_scenario, write_session_recording

    # The user's input is checked before the ROS libraries are looked for, so a typo reads the same everywhere.
    if args.real_time_factor is not None and not (args.sim_time or args.lockstep):
        raise ConfigError("--real-time-factor: only with --sim-time or --lockstep (in wall-clock time the base runs "
                          "at 1)")
    if args.lockstep_timeout is not None and not args.lockstep:
        raise ConfigError("--lockstep-timeout: only with --lockstep")
    rtf = args.real_time_factor if args.real_time_factor is not None or args.lockstep else 1.0
    scenario = load_scenario(args.scenario) if args.scenario else None
    lockstep = LockStep(args.lockstep_timeout or 1.0) if args.lockstep else None
    kwargs = {} if version == 1 else {"graph": _graph(args)}
    if version == 1:
        from twin.ros.runtime import require_rospy

        require_rospy()
        from twin.ros.base import BaseNode
    else:
        from twin.ros2.runtime import require_cyclonedds

        require_cyclonedds()
        from twin.ros2.base import BaseNode
    twin, pose = base_from_scenario(scenario, args.model)
    node = BaseNode(twin, real_time_factor=rtf, sim_time=args.sim_time, duration_s=args.duration,
                    initial_pose=pose, lockstep=lockstep, paused=args.paused, **kwargs)
    report = node.run()
    if args.record:
        write_session_recording(node, args.record)
    print(json.dumps(report.as_dict()))
    if report.error:
        print(f"twin ros{'' if version == 1 else '2'} base: error: {report.error}", file=sys.stderr)
        return 1
    return 0


def _graph(args):
    """A ROS 2 node's graph from the options, checked before the DDS binding is looked for."""
    from twin.ros2.graph import graph_options

    return graph_options(args.domain_id, args.namespace, args.distro)


def _cmd_ros_controller(args, version: int) -> int:
    from twin.control.metrics import format_metrics_table
    from twin.io.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    if version == 1:
        from twin.ros.runtime import require_rospy

        require_rospy()
        from twin.ros.controller import ControllerNode

        node = ControllerNode(scenario, duration_s=args.duration, model=args.model, lockstep=args.lockstep)
    else:
        graph = _graph(args)
        from twin.ros2.runtime import require_cyclonedds

        require_cyclonedds()
        from twin.ros2.controller import ControllerNode

        node = ControllerNode(scenario, duration_s=args.duration, model=args.model, lockstep=args.lockstep,
                              graph=graph)
    from twin.ros.tracker import NodeStopped

    try:
        report = node.run()
    except NodeStopped as exc:  # the robot was stopped: a run that ended early, not bad input
        print(f"twin ros{'' if version == 1 else '2'} controller: {exc}", file=sys.stderr)
        return 1
    doc = report.as_dict(scenario.name)
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        print(f"scenario {scenario.name} over ROS {version}: errors against "
              f"{'the ground truth' if report.plant == 'twin' else 'the odometry (no ground truth)'}")
        print(format_metrics_table(doc["results"], plants=(report.plant,)))
    return 0


def _cmd_check(args) -> int:
    from twin.io.expectations import write_junit
    from twin.io.progress import Progress
    from twin.studies.check import format_check, run_check

    results = run_check(args.targets, out_dir=args.out or "recordings/check", workers=args.workers,
                        progress=Progress("twin check"))
    if args.junit:
        write_junit(args.junit, [(r.name, r.outcomes, r.error) for r in results])
    if args.json:
        print(json.dumps({"files": [{"file": r.file, "name": r.name, "kind": r.kind, "passed": r.passed,
                                     "error": r.error, "seconds": r.seconds, "outputs": r.outputs,
                                     "expectations": [_outcome_dict(o) for o in r.outcomes]} for r in results],
                          "passed": all(r.passed for r in results)}, indent=2))
    else:
        for r in results:
            if r.outcomes and not r.passed:
                from twin.io.expectations import format_outcomes

                print(format_outcomes(r.outcomes, r.name))
                print()
        print(format_check(results))
    return 0 if all(r.passed for r in results) else EXIT_EXPECTATION_FAILED


def _run_payload_study(args, scenario) -> int:
    from twin.io.atomic import write_text
    from twin.studies.payload_step import format_payload_study, run_payload_study
    from twin.studies.run import utc_stamp

    study = run_payload_study(scenario, duration_s=args.duration)
    out = Path(args.out or "recordings") / f"{scenario.name}-{utc_stamp()}.json"
    doc = {"scenario": scenario.name, "payload_study": study.as_dict(), "outputs": [str(out)]}
    write_text(out, json.dumps(doc, indent=2) + "\n")
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        print(format_payload_study(study))
        print(f"wrote {out}")
    return 0


def _cmd_view(args) -> int:
    from twin.io.viewer import latest_recording, view

    view(args.recording or latest_recording())
    return 0


def _cmd_snapshot(args) -> int:
    from twin.io.viewer import snapshot

    out = snapshot(args.recording, args.out, at_s=args.at)
    print(f"wrote {out}")
    return 0


#: The GL backends `twin video` renders with (MUJOCO_GL): headless EGL or OSMesa, or GLFW on a display.
VIDEO_GL = ("egl", "osmesa", "glfw")


def _cmd_video(args) -> int:
    from twin.errors import ConfigError, ParameterError

    if os.environ["MUJOCO_GL"].strip().lower() not in VIDEO_GL:
        raise ConfigError(f"MUJOCO_GL={os.environ['MUJOCO_GL']}: twin video renders with MUJOCO_GL=egl (the default), "
                          f"osmesa or glfw")
    from twin.studies.video import make_video

    if args.model is not None and Path(args.source).suffix == ".rrd":
        raise ParameterError("model", "only with a scenario: a recording's scene is the one recorded")
    if Path(args.source).suffix == ".rrd":
        from twin.io.viewer import check_recording

        check_recording(args.source)
    out, frames = make_video(args.source, args.out, camera=args.camera, fps=args.fps, speed=args.speed,
                             size=args.size, duration_s=args.duration, model=args.model)
    print(f"wrote {out} ({frames} frames, {args.size[0]}x{args.size[1]}, {args.fps} fps, {args.speed:g}x)")
    return 0


def _cmd_figures(args) -> int:
    from twin.io.figures import write_figures

    for path in write_figures(args.result, args.out):
        print(f"wrote {path}")
    return 0


#: The Python API's parameter names and the flags that set them: the one place where a library error's
#: parameter (twin.errors.ParameterError) becomes the flag the user typed. The library never names a flag.
FLAGS = {"duration_s": "--duration", "starts": "--starts", "seed": "--seed", "workers": "--workers",
         "at_s": "--at", "ray_address": "--ray-address", "backend": "--backend", "out_dir": "--out",
         "threads": "--threads",
         "validation_signal": "--validation-signal", "params": "--params", "dead_time_s": "--dead-time",
         "resume": "--resume",
         # twin.io.bags.LogSource's fields
         "cmd_topic": "--cmd-topic", "odom_topic": "--odom-topic", "time_source": "--time", "start_s": "--start",
         "end_s": "--end", "command_timeout_s": "--command-timeout",
         # twin.io.convert.convert's
         "out": "--out", "half_window_s": "--half-window", "measurement": "--measurement",
         # twin.ros2.graph.graph_options'
         "namespace": "--namespace", "distro": "--distro",
         # twin run's live views, twin video's options
         "view": "--view", "foxglove": "--foxglove", "real_time_factor": "--real-time-factor",
         "wait_for_client": "--wait-for-client", "camera": "--camera", "size": "--size", "speed": "--speed",
         "fps": "--fps", "model": "--model"}


def _message(exc) -> str:
    """The error's one line, with a library parameter's name replaced by the flag that set it."""
    parameter = getattr(exc, "parameter", None)
    if parameter in FLAGS:
        return f"{FLAGS[parameter]}: {exc.detail}"
    return str(exc).splitlines()[0] if str(exc) else type(exc).__name__


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    # Only `twin video` (headless: EGL) and `twin run --view` (GLFW) render through MuJoCo's OpenGL (snapshots use
    # Rerun's viewer): for the others, without a GL backend `import mujoco` skips loading glfw, a quarter of its
    # import time. A user's own MUJOCO_GL wins; ours is taken back at the end, so that a process calling main()
    # more than once (the tests) does not hand one command's backend to the next or to its subprocesses.
    own_gl = "MUJOCO_GL" not in os.environ
    os.environ.setdefault("MUJOCO_GL", "egl" if args.command == "video" else
                          "glfw" if getattr(args, "view", False) else "disable")
    from twin.errors import TwinError

    command = " ".join(filter(None, (args.command, getattr(args, "ros_command", None))))  # `twin ros base`
    try:
        return args.handler(args)
    except TwinError as exc:
        print(f"twin {command}: error: {_message(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"twin {command}: interrupted", file=sys.stderr)
        return 130
    finally:
        if own_gl:
            os.environ.pop("MUJOCO_GL", None)


if __name__ == "__main__":
    sys.exit(main())
