"""Every option of every command, walked through a bad value: one line on stderr, exit code 2, no output.

The table must name every option the parser has (a new option without a bad case fails the last test).
"""

import argparse
import contextlib
import io
from pathlib import Path

import pytest
from conftest import error_lines

from twin import cli, limits
from twin.reduced.excitation import KINDS

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = str(ROOT / "scenarios" / "paper_circle.yaml")
SWEEP = str(ROOT / "scenarios" / "sweeps" / "payload.yaml")
#: Any existing .csv: the calibrate cases fail before the log is read.
CSV = str(ROOT / "examples" / "waypoints" / "lab_loop.csv")


def run(argv, tmp_path):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = cli.main(argv)
        except SystemExit as exc:
            code = exc.code
    return code, err.getvalue()


# (command, option, argv with the bad value, fragment of the message); {tmp} is a temporary folder
CASES = [
    ("model", "--model", ["model", "--model", "{tmp}/none.xml"], "file not found"),
    ("model", "--model", ["model", "--model", "{tmp}"], "is a folder"),
    ("model", "--json", ["model", "--json=yes"], "ignored explicit argument"),
    ("model", "--world", ["model", "--world", "roomy"], "world: 'roomy' is not a built-in world"),
    ("model", "--world", ["model", "--world", "{tmp}/none.xml"], "world file not found"),
    ("identify", "--model", ["identify", "--model", "{tmp}/none.xml"], "file not found"),
    ("identify", "--data", ["identify", "--data", "{tmp}"], "a ROS 2 bag folder needs its metadata.yaml"),
    ("identify", "--data", ["identify", "--data", "{tmp}/none.bag"], "log not found"),
    ("identify", "--cmd-topic", ["identify", "--cmd-topic", "/cmd_vel"], "--cmd-topic: only with --data"),
    ("identify", "--odom-topic", ["identify", "--odom-topic", "/odom"], "--odom-topic: only with --data"),
    ("identify", "--time", ["identify", "--time", "gps"], "invalid choice"),
    ("identify", "--form", ["identify", "--form", "eq7"], "invalid choice"),
    ("identify", "--command-timeout", ["identify", "--data", CSV, "--command-timeout", "forever"],
     "--command-timeout: must be a number"),
    ("identify", "--start", ["identify", "--start", "-1"], "--start: must be in [0, 1e+06]"),
    ("identify", "--end", ["identify", "--end", "0"], "--end: must be in (0, 1e+06]"),
    ("identify", "--end", ["identify", "--data", CSV, "--start", "5", "--end", "3"],
     "--end: 3 s is not after the window's start (5 s)"),
    ("identify", "--cmd-topic", ["identify", "--data", CSV, "--cmd-topic", "/cmd_vel"],
     "--cmd-topic: a CSV log has no topics"),
    ("identify", "--time", ["identify", "--data", CSV, "--time", "receive"], "--time: a CSV log has no topics"),
    ("identify", "--dead-time", ["identify", "--dead-time", "soon"], "--dead-time: must be a number"),
    ("identify", "--dead-time", ["identify", "--dead-time", "2"], "--dead-time: must be in [0, 1]"),
    ("identify", "--dead-time", ["identify", "--dead-time", "0.2", "--save", "{tmp}/d.yaml"],
     "--dead-time: the twin has no transport delay"),
    ("identify", "--bag", ["identify", "--bag", "{tmp}/x.zip"], "unknown bag extension"),
    ("identify", "--bag", ["identify", "--bag", "{tmp}/nowhere/x.mcap"], "does not exist"),
    ("identify", "--starts", ["identify", "--starts", "0"], "--starts: must be in [1, 1000]"),
    ("identify", "--starts", ["identify", "--starts", "2.5"], "must be an integer"),
    ("identify", "--seed", ["identify", "--seed", "-1"], "--seed: must be in [0, 2147483647]"),
    ("identify", "--duration", ["identify", "--duration", "inf"], "--duration: must be in [2, 3600]"),
    ("identify", "--duration", ["identify", "--duration", "1e9"], "--duration: must be in [2, 3600]"),
    ("identify", "--duration", ["identify", "--duration", "0.001"], "--duration: must be in [2, 3600]"),
    ("identify", "--signal", ["identify", "--signal", "noise"], "invalid choice"),
    ("identify", "--scenario", ["identify", "--scenario", "{tmp}/none.yaml"], "file not found"),
    ("identify", "--scenario", ["identify", "--scenario", SCENARIO, "--data", SCENARIO],
     "--scenario: describes a twin to excite"),
    ("identify", "--validation-signal", ["identify", "--validation-signal", "multisine", "--save", "{tmp}/d.yaml"],
     "--validation-signal: must differ"),
    ("identify", "--measurement", ["identify", "--measurement", "median"], "invalid choice"),
    ("identify", "--save", ["identify", "--save", "{tmp}"], "is a folder"),
    ("identify", "--json", ["identify", "--json=1"], "ignored explicit argument"),
    ("identify", "--no-record", ["identify", "--no-record=1"], "ignored explicit argument"),
    ("calibrate", "log", ["calibrate", "{tmp}/none.bag"], "log not found"),
    ("calibrate", "--params", ["calibrate", CSV, "--params", "mass_kg,foo"], "--params: foo: unknown parameter"),
    ("calibrate", "--params", ["calibrate", CSV, "--params", "wheel_radius_m"], "no calibratable parameter"),
    ("calibrate", "--params", ["calibrate", CSV, "--params", "kDR"], "--params: kDR: set with kDT"),
    ("calibrate", "--params", ["calibrate", CSV, "--params", "kDT,kDT"], "names a parameter twice"),
    ("calibrate", "--model", ["calibrate", CSV, "--model", "{tmp}/none.xml"], "file not found"),
    ("calibrate", "--out", ["calibrate", CSV, "--out", SCENARIO], "is a file, expected a folder"),
    ("calibrate", "--out", ["calibrate", CSV, "--out", SCENARIO + "/sub"], "--out"),
    ("calibrate", "--dead-time", ["calibrate", CSV, "--dead-time", "-1"], "--dead-time: must be in [0, 1]"),
    ("calibrate", "--starts", ["calibrate", CSV, "--starts", "0"], "--starts: must be in [1, 20]"),
    ("calibrate", "--seed", ["calibrate", CSV, "--seed", "-1"], "--seed: must be in"),
    ("calibrate", "--workers", ["calibrate", CSV, "--workers", "0"], "--workers: must be in [1, 256]"),
    ("calibrate", "--cmd-topic", ["calibrate", CSV, "--cmd-topic", "/cmd_vel"], "--cmd-topic: a CSV log has no"),
    ("calibrate", "--odom-topic", ["calibrate", CSV, "--odom-topic", "/odom"], "--odom-topic: a CSV log has no"),
    ("calibrate", "--time", ["calibrate", CSV, "--time", "gps"], "invalid choice"),
    ("calibrate", "--command-timeout", ["calibrate", CSV, "--command-timeout", "-1"],
     "--command-timeout: must be in (0, 3600]"),
    ("calibrate", "--json", ["calibrate", CSV, "--json=1"], "ignored explicit argument"),
    ("calibrate", "--no-record", ["calibrate", CSV, "--no-record=1"], "ignored explicit argument"),
    ("convert", "inputs", ["convert", "{tmp}/none.dat", "--out", "{tmp}/o.bag"], "file not found"),
    ("convert", "inputs", ["convert", CSV, "--out", "{tmp}/o.bag"], "lab_loop.csv: unknown log kind"),
    ("convert", "inputs", ["convert", "--out", "{tmp}/o.bag"], "the following arguments are required: INPUT"),
    ("convert", "--out", ["convert", CSV, "--out", "{tmp}/o.zip"], "unknown log extension"),
    ("convert", "--out", ["convert", CSV, "--out", "{tmp}/no/o.mcap"], "does not exist"),
    ("convert", "--out", ["convert", CSV, "--out", "{tmp}"], "unknown log extension"),
    ("convert", "--out", ["convert", CSV, "--out", CSV], "--out: " + CSV + ": is one of the inputs"),
    ("convert", "--measurement", ["convert", CSV, "--out", "{tmp}/o.csv", "--measurement", "median"],
     "invalid choice"),
    ("convert", "--half-window", ["convert", CSV, "--out", "{tmp}/o.csv", "--half-window", "0"],
     "--half-window: must be in (0, 1]"),
    ("convert", "--half-window", ["convert", CSV, "--out", "{tmp}/o.csv", "--half-window", "soon"],
     "--half-window: must be a number"),
    ("convert", "--start", ["convert", CSV, "--out", "{tmp}/o.csv", "--start", "-1"], "--start: must be in [0, 1e+06]"),
    ("convert", "--end", ["convert", CSV, "--out", "{tmp}/o.csv", "--end", "0"], "--end: must be in (0, 1e+06]"),
    ("convert", "--end", ["convert", CSV, "--out", "{tmp}/o.csv", "--start", "5", "--end", "3"],
     "--end: 3 s is not after the window's start (5 s)"),
    ("convert", "--json", ["convert", CSV, "--out", "{tmp}/o.csv", "--json=1"], "ignored explicit argument"),
    ("run", "--model", ["run", SCENARIO, "--model", "{tmp}/none.xml"], "file not found"),
    ("sweep", "--model", ["sweep", SWEEP, "--model", "{tmp}"], "is a folder"),
    ("run", "scenario", ["run", "{tmp}/none.yaml"], "file not found"),
    ("run", "--out", ["run", SCENARIO, "--out", SCENARIO], "is a file, expected a folder"),
    ("run", "--duration", ["run", SCENARIO, "--duration", "-3"], "--duration: must be in (0, 3600]"),
    ("run", "--duration", ["run", SCENARIO, "--duration", "0.001", "--out", "{tmp}"],
     "--duration: 0.001 s is shorter than one control period"),
    ("run", "--json", ["run", SCENARIO, "--json=1"], "ignored explicit argument"),
    ("run", "--bag", ["run", SCENARIO, "--bag", "{tmp}/run.txt"], "unknown bag extension"),
    ("run", "--no-expect", ["run", SCENARIO, "--no-expect=1"], "ignored explicit argument"),
    ("run", "--junit", ["run", SCENARIO, "--junit", "{tmp}"], "is a folder"),
    ("run", "--bag", ["run", SCENARIO, "--bag", "{tmp}/nowhere/run.mcap"], "does not exist"),
    ("run", "--no-record", ["run", SCENARIO, "--no-record=1"], "ignored explicit argument"),
    ("run", "--view", ["run", SCENARIO, "--view=1"], "ignored explicit argument"),
    ("run", "--foxglove", ["run", SCENARIO, "--foxglove", "70000"], "--foxglove: must be in [0, 65535]"),
    ("run", "--foxglove", ["run", SCENARIO, "--foxglove", "any"], "--foxglove: must be an integer"),
    ("run", "--wait-for-client", ["run", SCENARIO, "--wait-for-client", "--out", "{tmp}/o"],
     "--wait-for-client: only with --foxglove"),
    ("run", "--real-time-factor", ["run", SCENARIO, "--real-time-factor", "2", "--out", "{tmp}/o"],
     "--real-time-factor: only with --view or --foxglove"),
    ("run", "--real-time-factor", ["run", SCENARIO, "--view", "--real-time-factor", "0"],
     "--real-time-factor: must be in (0, 100]"),
    ("run", "--real-time-factor", ["run", SCENARIO, "--view", "--real-time-factor", "fast"],
     "--real-time-factor: must be a number"),
    ("run", "--view", ["run", str(ROOT / "scenarios" / "payload_step.yaml"), "--foxglove", "0", "--out", "{tmp}/o"],
     "--foxglove: a payload-step study is several runs"),
    ("sweep", "sweep", ["sweep", "{tmp}"], "is a folder"),
    ("sweep", "--workers", ["sweep", SWEEP, "--workers", "0"], "--workers: must be in [1, 256]"),
    ("sweep", "--threads", ["sweep", SWEEP, "--threads", "2"], "--threads: only with the batch backend"),
    ("sweep", "--backend", ["sweep", SWEEP, "--backend", "slurm"], "invalid choice"),
    ("sweep", "--ray-address", ["sweep", SWEEP, "--ray-address", "nohost", "--out", "{tmp}/o"],
     "--ray-address: only with the ray backend"),
    ("sweep", "--resume", ["sweep", SWEEP, "--resume=1"], "ignored explicit argument"),
    ("sweep", "--out", ["sweep", SWEEP, "--out", SCENARIO], "is a file, expected a folder"),
    ("sweep", "--json", ["sweep", SWEEP, "--json=1"], "ignored explicit argument"),
    ("sweep", "--no-expect", ["sweep", SWEEP, "--no-expect=1"], "ignored explicit argument"),
    ("sweep", "--junit", ["sweep", SWEEP, "--junit", "{tmp}/no/r.xml"], "does not exist"),
    ("check", "targets", ["check", "{tmp}/none"], "no such scenario file or folder"),
    ("check", "--out", ["check", SCENARIO, "--out", SCENARIO], "is a file, expected a folder"),
    ("check", "--junit", ["check", SCENARIO, "--junit", "{tmp}"], "is a folder"),
    ("check", "--workers", ["check", SCENARIO, "--workers", "0"], "--workers: must be in [1, 256]"),
    ("check", "--json", ["check", SCENARIO, "--json=1"], "ignored explicit argument"),
    ("ros", "ros_command", ["ros"], "the following arguments are required: NODE"),
    ("ros", "ros_command", ["ros", "bridge"], "invalid choice"),
    ("ros base", "--model", ["ros", "base", "--model", "{tmp}/none.xml"], "file not found"),
    ("ros base", "--scenario", ["ros", "base", "--scenario", "{tmp}/none.yaml"], "file not found"),
    ("ros base", "--real-time-factor", ["ros", "base", "--sim-time", "--real-time-factor", "0"],
     "--real-time-factor: must be in (0, 100]"),
    ("ros base", "--real-time-factor", ["ros", "base", "--sim-time", "--real-time-factor", "101"],
     "--real-time-factor: must be in (0, 100]"),
    ("ros base", "--real-time-factor", ["ros", "base", "--real-time-factor", "5"], "only with --sim-time"),
    ("ros base", "--sim-time", ["ros", "base", "--sim-time=1"], "ignored explicit argument"),
    ("ros base", "--duration", ["ros", "base", "--duration", "-1"], "--duration: must be in (0, 3600]"),
    ("ros base", "--record", ["ros", "base", "--record", "{tmp}"], "is a folder"),
    ("ros base", "--lockstep", ["ros", "base", "--lockstep=1"], "ignored explicit argument"),
    ("ros base", "--lockstep-timeout", ["ros", "base", "--lockstep", "--lockstep-timeout", "0"],
     "--lockstep-timeout: must be in (0, 60]"),
    ("ros base", "--lockstep-timeout", ["ros", "base", "--lockstep-timeout", "2"], "only with --lockstep"),
    ("ros base", "--paused", ["ros", "base", "--paused=1"], "ignored explicit argument"),
    ("ros controller", "--lockstep", ["ros", "controller", SCENARIO, "--lockstep=1"], "ignored explicit argument"),
    ("ros2", "ros_command", ["ros2"], "the following arguments are required: NODE"),
    ("ros2", "ros_command", ["ros2", "bridge"], "invalid choice"),
    ("ros2 base", "--model", ["ros2", "base", "--model", "{tmp}/none.xml"], "file not found"),
    ("ros2 base", "--scenario", ["ros2", "base", "--scenario", "{tmp}/none.yaml"], "file not found"),
    ("ros2 base", "--real-time-factor", ["ros2", "base", "--real-time-factor", "5"], "only with --sim-time"),
    ("ros2 base", "--sim-time", ["ros2", "base", "--sim-time=1"], "ignored explicit argument"),
    ("ros2 base", "--lockstep", ["ros2", "base", "--lockstep=1"], "ignored explicit argument"),
    ("ros2 base", "--lockstep-timeout", ["ros2", "base", "--lockstep-timeout", "1"], "only with --lockstep"),
    ("ros2 base", "--paused", ["ros2", "base", "--paused=1"], "ignored explicit argument"),
    ("ros2 base", "--duration", ["ros2", "base", "--duration", "0"], "--duration: must be in (0, 3600]"),
    ("ros2 base", "--record", ["ros2", "base", "--record", "{tmp}"], "is a folder"),
    ("ros2 base", "--domain-id", ["ros2", "base", "--domain-id", "233"], "--domain-id: must be in [0, 232]"),
    ("ros2 base", "--namespace", ["ros2", "base", "--namespace", "1robot"], "--namespace: '1robot' is not"),
    ("ros2 base", "--distro", ["ros2", "base", "--distro", "noetic"], "invalid choice"),
    ("ros2 controller", "scenario", ["ros2", "controller", "{tmp}/none.yaml"], "file not found"),
    ("ros2 controller", "--duration", ["ros2", "controller", SCENARIO, "--duration", "-1"],
     "--duration: must be in (0, 3600]"),
    ("ros2 controller", "--lockstep", ["ros2", "controller", SCENARIO, "--lockstep=1"], "ignored explicit argument"),
    ("ros2 controller", "--domain-id", ["ros2", "controller", SCENARIO, "--domain-id", "x"], "must be an integer"),
    ("ros2 controller", "--namespace", ["ros2", "controller", SCENARIO, "--namespace", "a//b-c"],
     "--namespace: 'a//b-c' is not"),
    ("ros2 controller", "--distro", ["ros2", "controller", SCENARIO, "--distro", "iron"], "invalid choice"),
    ("ros2 controller", "--model", ["ros2", "controller", SCENARIO, "--model", "{tmp}"], "is a folder"),
    ("ros2 controller", "--json", ["ros2", "controller", SCENARIO, "--json=1"], "ignored explicit argument"),
    ("ros controller", "scenario", ["ros", "controller", "{tmp}/none.yaml"], "file not found"),
    ("ros controller", "--duration", ["ros", "controller", SCENARIO, "--duration", "1e9"],
     "--duration: must be in (0, 3600]"),
    ("ros controller", "--model", ["ros", "controller", SCENARIO, "--model", "{tmp}"], "is a folder"),
    ("ros controller", "--json", ["ros", "controller", SCENARIO, "--json=1"], "ignored explicit argument"),
    ("view", "recording", ["view", "{tmp}/none.rrd"], "file not found"),
    ("snapshot", "recording", ["snapshot", "{tmp}/none.rrd", "--out", "{tmp}/a.png"], "file not found"),
    ("snapshot", "--at", ["snapshot", SCENARIO, "--at", "-1", "--out", "{tmp}/a.png"], "--at: must be in [0, 3600]"),
    ("snapshot", "--out", ["snapshot", SCENARIO, "--out", "{tmp}"], "is a folder"),
    ("video", "source", ["video", "{tmp}/none.rrd", "--out", "{tmp}/v.mp4"], "file not found"),
    ("video", "source", ["video", CSV, "--out", "{tmp}/v.mp4"], "expected a recording (.rrd) or a scenario"),
    ("video", "--out", ["video", SCENARIO, "--out", "{tmp}/v.avi"], "the video is an MP4"),
    ("video", "--out", ["video", SCENARIO, "--out", "{tmp}"], "is a folder"),
    ("video", "--camera", ["video", SCENARIO, "--out", "{tmp}/v.mp4", "--camera", "side"], "invalid choice"),
    ("video", "--speed", ["video", SCENARIO, "--out", "{tmp}/v.mp4", "--speed", "0"], "--speed: must be in (0, 100]"),
    ("video", "--fps", ["video", SCENARIO, "--out", "{tmp}/v.mp4", "--fps", "0"], "--fps: must be in [1, 120]"),
    ("video", "--fps", ["video", SCENARIO, "--out", "{tmp}/v.mp4", "--fps", "29.97"], "--fps: must be an integer"),
    ("video", "--size", ["video", SCENARIO, "--out", "{tmp}/v.mp4", "--size", "321x240"], "each side must be even"),
    ("video", "--size", ["video", SCENARIO, "--out", "{tmp}/v.mp4", "--size", "big"], "must be WIDTHxHEIGHT"),
    ("video", "--duration", ["video", SCENARIO, "--out", "{tmp}/v.mp4", "--duration", "-1"],
     "--duration: must be in (0, 3600]"),
    ("video", "--model", ["video", SCENARIO, "--out", "{tmp}/v.mp4", "--model", "{tmp}/none.xml"], "file not found"),
    ("figures", "result", ["figures", "{tmp}/none.npz", "--out", "{tmp}"], "file not found"),
    ("figures", "--out", ["figures", SCENARIO, "--out", SCENARIO], "is a file, expected a folder"),
]


@pytest.mark.parametrize("command,option,argv,fragment", CASES, ids=[f"{c[0]} {c[1]} {c[2][-1]}" for c in CASES])
def test_bad_option_value(tmp_path, command, option, argv, fragment):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    before = sorted(p.name for p in tmp_path.rglob("*"))
    code, err = run(argv, tmp_path)
    lines = error_lines(err)
    assert code == 2, err
    assert len(lines) == 1 and "Traceback" not in err, err
    assert fragment in lines[0], lines[0]
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing written


def _options(parser, prefix=""):
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, p in sub.choices.items():
        for action in p._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            if isinstance(action, argparse._SubParsersAction):  # `twin ros base`: its own options, walked too
                yield prefix + name, action.dest
                yield from _options(p, prefix=f"{prefix}{name} ")
                continue
            yield prefix + name, action.option_strings[0] if action.option_strings else action.dest


def test_every_option_has_a_bad_case():
    covered = {(c[0], c[1]) for c in CASES}
    missing = [f"{cmd} {opt}" for cmd, opt in _options(cli._parser()) if (cmd, opt) not in covered]
    assert not missing, missing


def test_the_cli_states_the_library_limits():
    """The bounds the CLI enforces and prints are the library's; its list of signals (written out, since
    the excitation module imports numpy) is the excitation module's."""
    assert (cli.MAX_DURATION_S, cli.MIN_IDENTIFICATION_DURATION_S, cli.MAX_SEED, cli.MAX_STARTS, cli.MAX_WORKERS) == (
        limits.MAX_DURATION_S, limits.MIN_IDENTIFICATION_DURATION_S, limits.MAX_SEED, limits.MAX_STARTS,
        limits.MAX_WORKERS)
    assert tuple(cli.SIGNALS) == KINDS


def test_the_flag_table_names_the_parsers_flags():
    """cli.FLAGS is the one map from the library's parameter names to flags: each flag in it is one the parser
    has, and each field of twin.io.bags.LogSource is in it and is the dest of an option of `identify` and of
    `calibrate` (the CLI builds the record from those dests)."""
    import dataclasses

    from twin.io.bags import LogSource

    parser = cli._parser()
    assert set(cli.FLAGS.values()) <= {option for _, option in _options(parser)}
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    fields = {f.name for f in dataclasses.fields(LogSource)} - {"path"}
    assert fields <= set(cli.FLAGS)
    assert fields <= {a.dest for a in sub.choices["identify"]._actions}
    assert fields <= set(vars(sub.choices["calibrate"].parse_args([CSV])))


def test_the_library_names_its_parameters_and_the_cli_its_flags():
    from twin.errors import ParameterError
    from twin.io.bags import LogSource
    from twin.robot.build import load_twin
    from twin.studies.calibration import check_params

    with pytest.raises(ParameterError) as raised:
        LogSource(CSV, odom_topic="/odom")
    assert str(raised.value).startswith("odom_topic: a CSV log has no topics")
    assert cli._message(raised.value).startswith("--odom-topic: a CSV log has no topics")
    with pytest.raises(ParameterError) as raised:
        check_params(("kDT", "foo"), load_twin())
    assert str(raised.value).startswith("params: foo: unknown parameter")
    assert cli._message(raised.value).startswith("--params: foo: unknown parameter")
