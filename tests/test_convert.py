"""`twin convert`: logs that are not bags (MRCLAM, CSV, TUM and motion-capture poses) to a bag or the two-stream
CSV, kinds found from content, velocities from poses, the measurement model carried to `twin identify`, bad input,
and the real MRCLAM robots against the bag route."""

import contextlib
import gzip
import io
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import error_lines, run_cli
from test_logs import MRCLAM, PIONEER

import twin.io.convert as cv
from twin import cli
from twin.errors import ConfigError
from twin.io.bags import LogSource, read_log, write_log_bag
from twin.io.mrclam import read_mrclam
from twin.reduced.events import event_grid, held_input, simulate_events
from twin.studies.identification import identify_data

T0 = 1.7e9  # Unix-like stamps, as real logs have them
MRCLAM_CMD_HEADER = ("# UTIAS Multi-Robot Cooperative Localization and Mapping Dataset\n"
                     "# Odometry Data Fomat:\n# Time [s]    forward velocity [m/s]    angular velocity[rad/s]\n")
MRCLAM_GT_HEADER = ("# UTIAS Multi-Robot Cooperative Localization and Mapping Dataset\n"
                    "# Robot Groundtruth Data Fomat:\n# Time [s]    x [m]    y [m]    orientation [rad]\n")


def _main(*argv):
    """The CLI in process: exit code and stderr."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = cli.main([str(a) for a in argv])
        except SystemExit as exc:
            code = exc.code
    return code, err.getvalue()


def _assert_refused(tmp_path, argv, *fragments):
    before = sorted(p.name for p in tmp_path.rglob("*"))
    code, err = _main("convert", *argv)
    lines = error_lines(err)
    assert code == 2, err
    assert len(lines) == 1 and "Traceback" not in err, err
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing written


def _csv(path, header, *columns):
    np.savetxt(path, np.column_stack(columns), delimiter=",", header=header, comments="", fmt="%.17g")
    return path


def _whitespace(path, header, *columns, compress=False):
    text = header + "\n".join(" \t ".join(repr(float(v)) for v in row) for row in np.column_stack(columns)) + "\n"
    if compress:
        path.write_bytes(gzip.compress(text.encode()))
    else:
        path.write_text(text)
    return path


def _arc(t, v=0.3, omega=0.5, theta0=0.3):
    """Poses of the arc at constant v and omega through (1, 2) with heading theta0 at t = 0."""
    theta = theta0 + omega * t
    x = 1.0 + v / omega * (np.sin(theta) - np.sin(theta0))
    y = 2.0 - v / omega * (np.cos(theta) - np.cos(theta0))
    return x, y, theta


def _yaw_quaternions(theta, rng):
    """(qx, qy, qz, qw) of a yaw, each with a random sign (q and -q are one rotation)."""
    sign = rng.choice([-1.0, 1.0], theta.size)
    zero = np.zeros(theta.size)
    return zero, zero, sign * np.sin(theta / 2), sign * np.cos(theta / 2)


def _commands(rng, duration_s=60.0):
    """Commands that change level each second, sent every 10 to 30 ms."""
    tc = np.cumsum(rng.uniform(0.01, 0.03, int(duration_s / 0.02)))
    tc = tc[tc < duration_s]
    hold = np.searchsorted(np.arange(0, duration_s + 2, 1.0), tc, side="right")
    return tc, rng.uniform(-0.4, 0.4, hold.max() + 1)[hold], rng.uniform(-1.5, 1.5, hold.max() + 1)[hold]


# ------------------------------------------------------------------ kinds
def test_kinds_are_found_from_content_not_names(tmp_path):
    """Every kind, each under a name that says nothing (or the wrong thing); gzip by its bytes, not its suffix."""
    t = np.arange(5) * 0.1
    z = np.zeros(5)
    files = {
        "mrclam-commands": _whitespace(tmp_path / "a.txt", MRCLAM_CMD_HEADER, t, z, z),
        "mrclam-groundtruth": _whitespace(tmp_path / "b.csv", MRCLAM_GT_HEADER, t, z, z, z, compress=True),
        "tum": _whitespace(tmp_path / "c.dat", "# timestamp tx ty tz qx qy qz qw\n", t, z, z, z, z, z, z, z + 1),
        "commands-csv": _csv(tmp_path / "d.tum", "t_cmd,v_cmd,omega_cmd", t, z, z),
        "velocities-csv": _csv(tmp_path / "e.gz", "t_s,v_m_s,omega_rad_s", t, z, z),
        "poses-csv": _csv(tmp_path / "f", "time,x_m,y_m,qx,qy,qz,qw", t, z, z, z, z, z, z + 1),
        "grid-csv": _csv(tmp_path / "g.bag", "t,v_cmd,omega_cmd,v,omega", t, z, z, z, z),
    }
    (tmp_path / "h.txt").write_text("# a comment\nstream,t,v,omega\ncommand,0,0,0\nmeasurement,0,0,0\n")
    files["streams-csv"] = tmp_path / "h.txt"
    for kind, path in files.items():
        assert cv.detect_kind(path) == kind, path
    # yaw instead of a quaternion is a pose CSV too
    assert cv.detect_kind(_csv(tmp_path / "p.csv", "t,x,y,yaw", t, z, z, z)) == "poses-csv"


@pytest.mark.parametrize("content,why", [
    (MRCLAM_GT_HEADER.replace("Robot Groundtruth", "Measurement") + "0 5 1.2 0.3\n", "MRCLAM's measurement file"),
    (MRCLAM_CMD_HEADER + "0 1 2 3\n", "4 columns where its header says it is MRCLAM's odometry file"),
    ("0 1 2 3 4\n", "5 whitespace columns"),
    ("x_m,y_m\n0,0\n", "a CSV with columns x_m, y_m"),
    ("0.0,1.0,2.0\n", "a CSV without a header row"),
    ("# only comments\n", "no data rows"),
    ("time x y\n0 1 2\n", "neither numbers nor a CSV header"),
    (b"\x89PNG\r\n\x1a\n\x00\x00", "not a text file"),
])
def test_an_unknown_kind_is_named_with_the_kinds_known(tmp_path, content, why):
    path = tmp_path / "log.dat"
    (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    with pytest.raises(ConfigError) as raised:
        cv.detect_kind(path)
    text = str(raised.value)
    assert text.startswith(f"{path}: unknown log kind (") and why in text.split(")")[0] and "\n" not in text
    assert all(kind in text for kind in cv.INPUT_KINDS)  # the kinds it knows, each by name


# ------------------------------------------------------------------ velocities from poses
def test_poses_of_a_known_arc_give_its_velocities(tmp_path):
    """An arc at 0.3 m/s and 0.5 rad/s, poses at a jittered 100 Hz, as TUM (quaternions of either sign, a height),
    as a motion-capture CSV with yaw (wrapped) and with a quaternion: omega exact but for the Unix stamps' float
    resolution (2e-14 rad/s with stamps from 0), v short by the chord's v (omega w)^2 / 24 over a window w = 0.1 s
    (measured 1.00 times that bound); all three agree. The first and last 50 ms give no velocity."""
    rng = np.random.default_rng(0)
    t = np.sort(np.arange(0, 60, 0.01) + rng.uniform(-0.002, 0.002, 6000))
    x, y, theta = _arc(t)
    tc = np.arange(0, 60, 0.02)
    cmd = _csv(tmp_path / "cmd.csv", "t,v_cmd,omega_cmd", T0 + tc, np.full(tc.size, 0.3), np.full(tc.size, 0.5))
    q = _yaw_quaternions(theta, rng)
    inputs = {
        "tum": _whitespace(tmp_path / "poses.txt", "# t x y z qx qy qz qw\n", T0 + t, x, y, np.full(t.size, 0.4), *q),
        "yaw": _csv(tmp_path / "yaw.csv", "t,x,y,yaw", T0 + t, x, y, np.angle(np.exp(1j * theta))),
        "quaternion": _csv(tmp_path / "q.csv", "t,x_m,y_m,qx,qy,qz,qw", T0 + t, x, y, *q),
    }
    logs = {}
    for name, path in inputs.items():
        converted = cv.convert([path, cmd])
        assert converted.measurement == "instant" and converted.differentiation.half_window_s == 0.05
        logs[name] = m = converted.log.measurements
        # Stamps of 1.7e9 s are floats 2.4e-7 s apart: over a 0.09-0.1 s window, up to 3e-6 of the rate
        stamps = 3e-6
        np.testing.assert_allclose(m.omega, 0.5, rtol=stamps)
        bound = 0.3 * (0.5 * 0.1) ** 2 / 24
        assert np.all(m.v <= 0.3 * (1 + stamps)) and np.all(0.3 - m.v <= 1.05 * bound + 0.3 * stamps), name
        assert m.t_s[0] >= T0 + t[0] + 0.05 and m.t_s[-1] <= T0 + t[-1] - 0.05
        assert m.n >= t.size - 12  # only the ends (5 poses each side at 100 Hz, and jitter)
        np.testing.assert_array_equal(converted.pose[0], x[np.searchsorted(T0 + t, m.t_s)])
    for name in ("yaw", "quaternion"):
        np.testing.assert_array_equal(logs[name].t_s, logs["tum"].t_s)
        np.testing.assert_allclose(logs[name].v, logs["tum"].v, atol=1e-9)


def test_the_difference_scales_pose_noise_as_stated():
    """Pose noise sigma gives velocity noise sigma sqrt(2) / (t_hi - t_lo), the window's width (as
    docs/identification.md states it): measured on 60 000 samples of an arc with 0.5 mm and 1 mrad noise, within 3 %
    of that (measured 0.04 and 0.16 %; at most 0.8 % over four seeds)."""
    from twin.io.mrclam import centred_difference

    rng = np.random.default_rng(1)
    t = np.sort(np.arange(0, 600, 0.01) + rng.uniform(-0.002, 0.002, 60000))
    x, y, theta = _arc(t)
    sx, st = 0.0005, 0.001
    centre, v, w = centred_difference(t, x + rng.normal(0, sx, t.size), y + rng.normal(0, sx, t.size),
                                      theta + rng.normal(0, st, t.size), 0.05)
    width = t[np.searchsorted(t, t[centre] + 0.05, side="right") - 1] - t[np.searchsorted(t, t[centre] - 0.05)]
    for error, sigma in ((v - 0.3, sx), (w - 0.5, st)):
        predicted = sigma * np.sqrt(2 * np.mean(1 / width**2))
        assert np.std(error) == pytest.approx(predicted, rel=0.03)


def _pose_robot(tmp_path, dead=(0.15, 0.12), duration_s=60.0):
    """PIONEER with the given dead times, its instantaneous state on a 1 ms grid integrated into poses, the poses
    at a jittered 100 Hz (motion capture), the commands at their own instants: two CSV files."""
    rng = np.random.default_rng(3)
    tc, uv, uw = _commands(rng, duration_s)
    fine = np.arange(0, duration_s + 1e-9, 0.001)
    y = {}
    for (name, u, keys), T in zip((("v", uv, ("delta1", "delta3")), ("omega", uw, ("delta2", "delta4"))), dead,
                                  strict=True):
        breaks, values = held_input(tc, u, 0.6, T)
        d_in, d_gain = getattr(PIONEER, keys[0]), getattr(PIONEER, keys[1])
        y[name] = np.r_[0.0, simulate_events(event_grid(fine, breaks, values), d_in / d_gain, 1 / d_gain, 0.0,
                                             "instant")]

    def integral(f):
        return np.r_[0.0, np.cumsum((f[1:] + f[:-1]) / 2 * 0.001)]

    theta = 0.4 + integral(y["omega"])
    x, yy = integral(y["v"] * np.cos(theta)), integral(y["v"] * np.sin(theta))
    jitter = rng.uniform(-0.002, 0.002, int(duration_s / 0.01))
    k = np.unique(np.clip(np.round((np.arange(0, duration_s, 0.01) + jitter) / 0.001).astype(int), 0, fine.size - 1))
    cmd = _csv(tmp_path / "cmd.csv", "t_cmd,v_cmd,omega_cmd", T0 + tc, uv, uw)
    poses = _csv(tmp_path / "mocap.csv", "t,x,y,yaw", T0 + fine[k], x[k], yy[k], np.angle(np.exp(1j * theta[k])))
    return cmd, poses


def test_poses_through_convert_give_the_dead_time_back_with_the_instant_model(tmp_path):
    """A robot seen by motion capture (poses at 100 Hz) with 150 and 120 ms of dead time: converted to the
    two-stream CSV, `twin identify` takes the recorded 'instant' model and finds the dead times within 2.5 ms
    (measured 0.5 and 1.8 ms) and delta within 2.5 % (measured 1.7 % on delta2: the 0.1 s window smooths the yaw
    rate's 0.2 s response). Read with 'mean' (the one-grid CSV's default) both come out about half a pose period
    early (measured 5.7 and 6.9 ms)."""
    cmd, poses = _pose_robot(tmp_path)
    code, err = _main("convert", poses, cmd, "--out", tmp_path / "robot.csv")
    assert code == 0, err
    assert "# measurement: instant" in (tmp_path / "robot.csv").read_text()
    found = identify_data(tmp_path / "robot.csv", starts=2)
    assert found.source["measurement"] == "instant" and found.source["measurement_chosen"] == "recorded in the log"
    assert found.found.dead_time_s["v"] == pytest.approx(0.15, abs=2.5e-3)
    assert found.found.dead_time_s["omega"] == pytest.approx(0.12, abs=2.5e-3)
    np.testing.assert_allclose(found.result.delta.as_array(), PIONEER.as_array(), rtol=0.025)
    mean = identify_data(tmp_path / "robot.csv", starts=2, measurement="mean")
    for name, truth in (("v", 0.15), ("omega", 0.12)):
        assert mean.found.dead_time_s[name] < truth - 4e-3, name


# ------------------------------------------------------------------ streams and outputs
def _two_streams(tmp_path):
    rng = np.random.default_rng(5)
    tc, uv, uw = _commands(rng, 30.0)
    tm = np.sort(np.arange(0.5, 30, 0.02) + rng.normal(0, 0.001, 1475))
    vm, wm = rng.normal(0, 0.1, tm.size), rng.normal(0, 0.5, tm.size)
    cmd = _csv(tmp_path / "commands.csv", "t_cmd,v_cmd,omega_cmd", T0 + tc, uv, uw)
    odom = _csv(tmp_path / "odom.csv", "t,v,omega", T0 + tm, vm, wm)
    return cmd, odom, (tc, uv, uw), (tm, vm, wm)


@pytest.mark.parametrize("suffix", [".bag", ".mcap", ".db3", ".csv"])
def test_two_csv_streams_keep_their_own_clocks_in_every_output(tmp_path, suffix):
    """Commands and odometry, each CSV on its own clock, through every output and back through read_log: every
    stamp as it was (to the bag's nanosecond), every value to the bit, nothing on one grid; odometry velocities
    read as 'mean' by default, '--measurement instant' carried through (a bag's child frame, the CSV's header)."""
    cmd, odom, (tc, uv, uw), (tm, vm, wm) = _two_streams(tmp_path)
    for measurement in (None, "instant"):
        out = tmp_path / f"log-{measurement}{suffix}"
        argv = [odom, cmd, "--out", out] + (["--measurement", measurement] if measurement else [])
        code, err = _main("convert", *argv)
        assert code == 0, err
        log = read_log(out)
        t0 = min(tc[0], tm[0])
        np.testing.assert_allclose(log.commands.t_s, tc - t0, atol=1e-6)  # float stamps of 1.7e9 s: 2e-7 s apart
        np.testing.assert_allclose(log.measurements.t_s, tm - t0, atol=1e-6)
        for got, want in ((log.commands.v, uv), (log.commands.omega, uw), (log.measurements.v, vm),
                          (log.measurements.omega, wm)):
            np.testing.assert_array_equal(got, want)
        from twin.studies.identification import default_measurement

        assert default_measurement(log) == (measurement or "mean")


def test_a_stream_csv_and_a_grid_csv_are_inputs_too(tmp_path):
    """The two-stream CSV converts to a bag with its own model unless --measurement says otherwise; the one-grid
    CSV converts with both streams on its one clock."""
    cmd, odom, _, _ = _two_streams(tmp_path)
    stream = tmp_path / "streams.csv"
    assert _main("convert", cmd, odom, "--out", stream, "--measurement", "instant")[0] == 0
    from twin.io.streamcsv import read_stream_csv

    assert read_stream_csv(stream).measurement == "instant"
    converted = cv.convert([stream])
    assert converted.measurement == "instant" and converted.measurement_reason == "the file's header"
    assert cv.convert([stream], measurement="mean").measurement == "mean"
    t = np.arange(200) * 0.02
    grid = _csv(tmp_path / "grid.csv", "t,v_cmd,omega_cmd,v,omega", t, np.sin(t), np.cos(t), np.sin(t), np.cos(t))
    both = cv.convert([grid])
    np.testing.assert_array_equal(both.log.commands.t_s, both.log.measurements.t_s)
    assert both.measurement == "mean"


def test_either_order_and_gzip_give_one_log(tmp_path):
    """MRCLAM-shaped files (repeated stamps, gzip or not, named anyhow) give the same log in either order; the first
    of each repeated stamp is kept."""
    rng = np.random.default_rng(2)
    tg = np.round(np.sort(rng.uniform(0, 20, 1300)), 3)
    x, y, theta = _arc(tg, 0.08, 0.3)
    tc = np.round(np.sort(rng.uniform(0.5, 20, 1200)), 3)
    gt = _whitespace(tmp_path / "Robot1_Groundtruth.dat", MRCLAM_GT_HEADER, T0 + tg, x, y,
                     np.angle(np.exp(1j * theta)), compress=True)
    commands = _whitespace(tmp_path / "Robot1_Odometry.dat", MRCLAM_CMD_HEADER, T0 + tc, np.full(tc.size, 0.08),
                           np.full(tc.size, 0.3))
    a, b = cv.convert([gt, commands]), cv.convert([commands, gt])
    for s, u in ((a.log.commands, b.log.commands), (a.log.measurements, b.log.measurements)):
        for name in ("t_s", "v", "omega"):
            np.testing.assert_array_equal(getattr(s, name), getattr(u, name))
    repeats = {i.kind: i.repeats for i in a.inputs}
    assert repeats == {"mrclam-groundtruth": int(np.sum(np.diff(tg) == 0)),
                       "mrclam-commands": int(np.sum(np.diff(tc) == 0))} and sum(repeats.values()) > 0
    assert np.all(np.diff(a.log.measurements.t_s) > 0)


def test_a_window_keeps_the_command_in_force_and_differentiates_first(tmp_path):
    """--start/--end count from the first command or measurement, as identify's do; the command in force at the
    start is kept; the velocities at the window's edges come from poses outside it."""
    t = np.arange(0, 30, 0.01)
    x, y, theta = _arc(t)
    gt = _csv(tmp_path / "p.csv", "t,x,y,yaw", T0 + t, x, y, theta)
    tc = np.arange(0.005, 30, 1.0)
    cmd = _csv(tmp_path / "c.csv", "t,v_cmd,omega_cmd", T0 + tc, np.full(tc.size, 0.3), np.full(tc.size, 0.5))
    whole, part = cv.convert([gt, cmd]), cv.convert([gt, cmd], start_s=10.0, end_s=20.0)
    first = min(whole.log.commands.t_s[0], whole.log.measurements.t_s[0])
    m = part.log.measurements
    assert first + 10.0 <= m.t_s[0] < first + 10.011 and first + 19.99 < m.t_s[-1] <= first + 20.0
    assert part.log.commands.t_s[0] == T0 + 10.005  # in force at the start (10 s after the first velocity, T0 + 50 ms)
    k = np.searchsorted(whole.log.measurements.t_s, m.t_s)
    np.testing.assert_array_equal(m.v, whole.log.measurements.v[k])
    assert part.pose[0].size == m.n and part.as_dict()["window_s"] == [10.0, 20.0]


# ------------------------------------------------------------------ bad input
def test_bad_inputs_are_one_line_and_write_nothing(tmp_path):
    cmd, odom, _, _ = _two_streams(tmp_path)
    out = tmp_path / "out.bag"
    t = np.arange(100) * 0.01
    z = np.zeros(t.size)
    poses = _csv(tmp_path / "poses.csv", "t,x,y,yaw", T0 + t, t, z, z)
    _assert_refused(tmp_path, [cmd, "--out", out], "no measurements among the inputs", "commands.csv (commands-csv)")
    _assert_refused(tmp_path, [odom, "--out", out], "no commands among the inputs")
    _assert_refused(tmp_path, [cmd, cmd, "--out", out], "an input named twice")
    _assert_refused(tmp_path, [cmd, odom, poses, "--out", out], "odom.csv (velocities-csv) and",
                    "poses.csv (poses-csv)", "both hold measurements")
    _assert_refused(tmp_path, [cmd, odom, "--out", odom.with_suffix(".csv")], "--out: ", "is one of the inputs")
    _assert_refused(tmp_path, [cmd, odom, "--out", out, "--half-window", "0.1"], "--half-window: differentiates poses",
                    "odom.csv (velocities-csv)")
    _assert_refused(tmp_path, [cmd, odom, "--out", out, "--start", "1000"],
                    "the window 1000..inf s holds 0 measurements")
    _assert_refused(tmp_path, [cmd, odom, "--out", out, "--start", "5", "--end", "4"], "--end: 4 s is not after")
    _assert_refused(tmp_path, [cmd, poses, "--out", out, "--half-window", "0.001"], "poses.csv: 100 poses give 0 "
                    "velocities over +/-1 ms", "widen the half window")
    lab = Path(__file__).resolve().parent.parent / "examples" / "waypoints" / "lab_loop.csv"
    _assert_refused(tmp_path, [cmd, lab, "--out", out], "lab_loop.csv: unknown log kind (a CSV with columns x_m, y_m)",
                    "twin convert knows")
    bad = {
        "back.csv": ("t,x,y,yaw\n0,0,0,0\n0.2,0,0,0\n0.1,0,0,0\n", "back.csv: line 4: the pose time 0.1 s goes "
                                                                    "backwards after 0.2 s"),
        "word.csv": ("t,v,omega\n0,0,0\n0.1,fast,0\n", "word.csv: line 3, column v: not a number ('fast')"),
        "nan.csv": ("t,v,omega\n0,0,0\n0.1,nan,0\n", "nan.csv: line 3, column v: nan"),
        "ragged.txt": ("0 0 0 0\n0.1 0 0\n", "ragged.txt: "),
        "tilted.txt": ("0 0 0 0 0.7071 0 0 0.7071\n", "tilted.txt: line 1: the body tilts 90 deg from the world's z "
                                                       "axis"),
        "zero.txt": ("0 0 0 0 0 0 0 0\n", "zero.txt: line 1: the quaternion is zero"),
    }
    for name, (text, fragment) in bad.items():
        (tmp_path / name).write_text(text)
        _assert_refused(tmp_path, [cmd, tmp_path / name, "--out", out], fragment)
    whole = gzip.compress("".join(f"{k * 0.01:.2f} {np.sin(k):.6f} 0\n" for k in range(2000)).encode())
    (tmp_path / "cut.gz").write_bytes(whole[: len(whole) // 2])
    _assert_refused(tmp_path, [tmp_path / "cut.gz", odom, "--out", out], "cut.gz: not a readable gzip file")
    late = _csv(tmp_path / "late.csv", "t,v,omega", T0 + 3600 + t, z, z)
    _assert_refused(tmp_path, [cmd, late, "--out", out], "do not overlap", "different clocks")
    early = _csv(tmp_path / "early.csv", "t,v_cmd,omega_cmd", t - 5, z, z)
    early_odom = _csv(tmp_path / "early_odom.csv", "t,v,omega", t - 5, z, z)
    _assert_refused(tmp_path, [early, early_odom, "--out", out], "times start at -5 s", "write a .csv")
    assert _main("convert", early, early_odom, "--out", tmp_path / "early_log.csv")[0] == 0  # a CSV may


def test_a_bad_stream_csv_is_named_when_read(tmp_path):
    """What read_log says of a two-stream CSV it cannot read, through `twin identify --data`."""
    cases = {
        "kind.csv": ("stream,t,v,omega\ncmd,0,0,0\n",
                     "line 2, column stream: 'cmd' is neither command nor measurement"),
        "model.csv": ("# measurement: median\nstream,t,v,omega\n", "header 'measurement: median' must be one of"),
        "repeat.csv": ("stream,t,v,omega\ncommand,0,0,0\nmeasurement,0.1,0,0\nmeasurement,0.1,0,0\n",
                       "line 4: the measurement time 0.1 s repeats"),
        "none.csv": ("stream,t,v,omega\ncommand,0,0,0\n", "0 measurement rows"),
        "column.csv": ("stream,t,v\n", "column omega is missing"),
    }
    for name, (text, fragment) in cases.items():
        (tmp_path / name).write_text(text)
        code, err = _main("identify", "--data", tmp_path / name, "--save", tmp_path / "d.yaml", "--no-record")
        assert code == 2 and len(err.strip().splitlines()) == 1, err
        assert f"{name}: {fragment}" in err, err
    assert not (tmp_path / "d.yaml").exists()


# ------------------------------------------------------------------ the real robots
@pytest.fixture(scope="module")
def mrclam():
    if not MRCLAM.is_dir():
        pytest.skip("the MRCLAM logs are not beside the project (../shared/data/mrclam or shared/data/mrclam); set "
                    "TWIN_MRCLAM_DIR to their folder")
    return MRCLAM


@pytest.mark.parametrize("robot", [1, 2, 3])
def test_real_mrclam_files_convert_to_the_logs_the_bag_route_reads(mrclam, robot):
    """The data set's two files of each robot, in either order, give read_mrclam's log: the same commands, the same
    velocities at the same instants (measured: equal to the bit), with the stamps of the files (Unix seconds)."""
    commands, truth = (mrclam / f"ds7_robot{robot}_{name}.dat.gz" for name in ("commands", "groundtruth"))
    converted = cv.convert([truth, commands])
    assert [i.kind for i in converted.inputs] == ["mrclam-groundtruth", "mrclam-commands"]
    reference = read_mrclam(mrclam, robot)
    t0 = converted.log.commands.t_s[0]
    for got, want in ((converted.log.commands, reference.commands), (converted.log.measurements,
                                                                     reference.measurements)):
        np.testing.assert_allclose(got.t_s - t0, want.t_s, atol=1e-9)
        np.testing.assert_array_equal(got.v, want.v)
        np.testing.assert_array_equal(got.omega, want.omega)
    assert converted.measurement == "instant"


def test_real_robot_dead_time_through_convert_is_the_bag_routes(mrclam, tmp_path):
    """Robot 1's files through `twin convert` to a bag, the seven minutes from 60 s after the first command that
    bench/bench_mrclam_identify.py uses: `twin identify` reads the recorded 'instant' model and finds the bag
    route's dead times, 75.6 and 95.9 ms (docs/identification.md: 76 / 96), within 1 ms; the one-grid CSV of the
    same seconds gave 54 / 72 (issue 26; measured 54.1 / 71.8 ms)."""
    commands, truth = (mrclam / f"ds7_robot1_{name}.dat.gz" for name in ("commands", "groundtruth"))
    whole = cv.convert([commands, truth])
    offset = whole.log.commands.t_s[0] - min(whole.log.commands.t_s[0], whole.log.measurements.t_s[0])
    proc = run_cli("convert", str(truth), str(commands), "--out", str(tmp_path / "robot1.bag"), "--start",
                   repr(float(60.0 + offset)), "--end", repr(float(480.0 + offset)), "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["measurement"] == "instant"
    found = identify_data(LogSource(tmp_path / "robot1.bag"), starts=1)
    assert found.source["measurement"] == "instant"
    assert found.found.dead_time_s["v"] == pytest.approx(0.0756, abs=1e-3)
    assert found.found.dead_time_s["omega"] == pytest.approx(0.0959, abs=1e-3)


def test_write_log_bag_carries_the_pose(tmp_path):
    """A converted pose log's bag holds each measurement's pose in its odometry (Foxglove draws the path)."""
    from rosbags.highlevel import AnyReader

    from twin.io.bags import _typestore
    from twin.reduced.events import RobotLog, Stream

    t = np.arange(10) * 0.1
    log = RobotLog(Stream(t, t, t), Stream(t, t, t))
    path = write_log_bag(log, tmp_path / "p.mcap", pose=(t, 2 * t, np.full(10, 0.5)))
    with AnyReader([path], default_typestore=_typestore(False)) as reader:
        odom = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages() if c.topic == "/odom"]
    np.testing.assert_allclose([m.pose.pose.position.y for m in odom], 2 * t)
    np.testing.assert_allclose([2 * np.arctan2(m.pose.pose.orientation.z, m.pose.pose.orientation.w) for m in odom],
                               0.5)
    with pytest.raises(ConfigError, match="one x, y, heading per measurement"):
        write_log_bag(log, tmp_path / "q.mcap", pose=(t, t, t[:3]))
    assert not (tmp_path / "q.mcap").exists()


def test_the_cli_states_the_converters_defaults():
    assert (cli.HALF_WINDOW_S, cli.MAX_HALF_WINDOW_S) == (cv.HALF_WINDOW_S, cv.MAX_HALF_WINDOW_S)
    assert cli.LOG_EXTENSIONS == cv.OUTPUT_SUFFIXES
