"""What `twin identify` says under its tables (docs/identification.md, "Reading the output"): the fits and what
they measure, a channel barely excited where it was held out, the starts' spread beside the statistical interval,
the Table 2 comparison with its reason, the log in words; and where it writes: a new delta file each run, the
latest under a stable name, a picture beside the recording."""

import json

import numpy as np
import pytest
import yaml

from twin.reduced.firstorder import simulate
from twin.reduced.identify import identify
from twin.reduced.model import Delta
from twin.reduced.record import VelocityRecord
from twin.studies.identification import (
    BARELY_EXCITED_VARIATION,
    command_variation,
    identify_data,
    measurement_evidence_text,
)

TRUE = Delta(0.21, 0.19, 1.17, 1.14)


def _record(v_cmd, w_cmd, t, noise=0.003, seed=0, delta=TRUE):
    rng = np.random.default_rng(seed)
    v = np.r_[0.0, simulate(t, v_cmd, delta.time_constant_v_s, 1 / delta.delta3, 0.0, "mean")]
    w = np.r_[0.0, simulate(t, w_cmd, delta.time_constant_omega_s, 1 / delta.delta4, 0.0, "mean")]
    v[1:] += rng.normal(0, noise, t.size - 1)
    w[1:] += rng.normal(0, noise, t.size - 1)
    return VelocityRecord(t, v_cmd, w_cmd, v, w, source="synthetic")


def _csv(path, rec):
    rows = np.column_stack([rec.t, rec.v_cmd, rec.omega_cmd, rec.v, rec.omega])
    path.write_text("t,v_cmd,omega_cmd,v,omega\n" + "\n".join(",".join(repr(float(x)) for x in r) for r in rows) + "\n")
    return path


@pytest.fixture(scope="module")
def steady_tail(tmp_path_factory):
    """60 s at 50 Hz with random steps in both commands, except that v holds 0.2 m/s (with a 0.1 mm/s ripple)
    from 40 s on: the held-out part (from 42 s) drives v at one speed and omega as before."""
    t = np.arange(3001) / 50.0
    rng = np.random.default_rng(1)
    levels = rng.uniform(-0.3, 0.3, 61), rng.uniform(-1.2, 1.2, 61)
    v_cmd, w_cmd = levels[0][t.astype(int)], levels[1][t.astype(int)]
    v_cmd = np.where(t >= 40.0, 0.2 + 1e-4 * np.sin(7 * t), v_cmd)
    path = _csv(tmp_path_factory.mktemp("steady") / "steady.csv", _record(v_cmd, w_cmd, t))
    return identify_data(path, starts=1, dead_time=0.0)


def test_a_held_out_part_at_one_speed_is_named_barely_excited(steady_tail):
    """delta is exact (the data are the model's) and omega's held-out fit is high, but v's held-out fit is low: its
    command held one level there, so the fit compares the model with noise. The reading says so for v, from the
    command's own variation (std over RMS), and says nothing of the kind for omega."""
    reading = steady_tail.reading()
    v, w = reading["excitation"]["v"]["held_out"], reading["excitation"]["omega"]["held_out"]
    assert v["barely_excited"] and v["variation"] < BARELY_EXCITED_VARIATION
    assert not w["barely_excited"] and not reading["excitation"]["v"]["fitted"]["barely_excited"]
    assert v["command_mean"] == pytest.approx(0.2, abs=1e-4)
    fit = reading["fit"]
    assert fit["v"]["held_out_percent"] < 50 < 90 < fit["omega"]["held_out_percent"]
    assert fit["v"]["fitted_part_percent"] > 90  # where v moved, the same delta fits
    notes = reading["notes"]
    assert any(n.startswith("warning: v is barely excited in the held-out part") for n in notes)
    assert not any(n.startswith("warning: omega is barely excited") for n in notes)
    # the JSON holds the same reading, and the text prints the same notes
    doc = steady_tail.as_dict()
    assert doc["reading"]["notes"] == notes
    assert "barely excited in the held-out part" in " ".join(steady_tail.tables().split())


def test_command_variation():
    assert command_variation(np.full(50, 0.3))["variation"] == pytest.approx(0.0, abs=1e-12)
    assert command_variation(np.full(50, 0.3))["barely_excited"]
    assert command_variation(np.sin(np.linspace(0, 20, 500)))["variation"] == pytest.approx(1.0, abs=0.02)
    assert not command_variation(0.1 + 0.05 * np.sign(np.sin(np.linspace(0, 20, 500))))["barely_excited"]
    assert command_variation(np.zeros(0)) == {"command_mean": None, "command_std": None, "command_rms": None,
                                              "variation": None, "barely_excited": False}


def test_the_reading_labels_the_spread_and_the_interval_and_gives_table2_its_reason(steady_tail):
    text = steady_tail.tables()
    flat = " ".join(text.split())
    assert "Variance across starts" in text and "95 % CI half-width (stat.)" in text
    assert "Consensus (" not in text and "None" not in text and "{'" not in text
    unc = steady_tail.reading()["uncertainty"]
    half = unc["ci95_half_width_percent"]
    assert f"95 % CI +/-{half['delta1']:.2g} %" in flat and "is not an uncertainty" in flat
    t2 = steady_tail.reading()["table2"]
    assert t2["time_constant_ratio"]["v"] == pytest.approx(3.47 / 0.87 / (TRUE.delta1 / TRUE.delta3), rel=0.02)
    line = next(n for n in steady_tail.reading()["notes"] if n.startswith("paper's Table 2"))
    assert "not a failure of this fit" in line and f"{t2['time_constant_ratio']['v']:.3g}x" in line


def test_a_csv_log_is_described_in_words(steady_tail):
    text = steady_tail.tables()
    log_line = next(line for line in text.splitlines() if line.startswith("log: "))
    assert "(CSV): columns t, v_cmd, omega_cmd, v, omega, 3001 rows" in log_line
    assert "segments: 2 (no gap of over 1 s in either stream; fitted up to 42.00 s, held out after" in text


def test_two_measurement_models_that_fit_alike_are_not_a_preference():
    assert "cannot tell them apart" in measurement_evidence_text({"mean": 200.6, "instant": 200.7})
    preferred = measurement_evidence_text({"mean": 0.2196, "instant": 0.2602})
    assert "the data prefer it" in preferred and "'mean' fits 16 % better" in preferred


def test_wide_intervals_without_correlation_are_not_called_inseparable():
    """Small, fast steps under large noise: each parameter is uncertain, but inertia and gain are not confounded
    (|corr| ~ 0.02), so the warning must not say the excitation cannot separate them."""
    t = np.arange(501) / 50.0
    rng = np.random.default_rng(2)
    u, w = (0.02 * rng.uniform(-1, 1, 11)[t.astype(int)], 0.02 * rng.uniform(-1, 1, 11)[t.astype(int)])
    result = identify(_record(u, w, t, noise=0.02, seed=3), starts=2)
    assert abs(result.correlation[0, 2]) < 0.5
    note = next(n for n in result.warnings if n.startswith(("poorly determined v", "ill-conditioned v")))
    assert note.startswith("poorly determined v channel") and "separate" not in note and "too little response" in note


def test_each_run_writes_its_own_delta_file_and_a_picture_beside_its_recording(tmp_path, monkeypatch, capsys):
    """Without --save: recordings/identified_delta-<UTC>.yaml, a new one each run (two in one second too), and the
    latest copied to recordings/identified_delta.yaml, which scenarios name; the .png beside the .rrd. With
    --save: that file alone."""
    from twin.cli import main

    monkeypatch.chdir(tmp_path)
    args = ["identify", "--duration", "5", "--starts", "1"]
    for _ in range(2):
        assert main([*args, "--json"]) == 0
    docs = [json.loads(chunk) for chunk in capsys.readouterr().out.replace("}\n{", "}\n\x00{").split("\x00")]
    files = [doc["saved"]["delta_file"] for doc in docs]
    assert len(set(files)) == 2 and all((tmp_path / f).is_file() for f in files)
    assert sorted(p.name for p in (tmp_path / "recordings").glob("identified_delta*.yaml")) == sorted(
        [*(p.rsplit("/", 1)[-1] for p in files), "identified_delta.yaml"])
    assert docs[1]["saved"]["latest"] == "recordings/identified_delta.yaml"
    assert (tmp_path / "recordings" / "identified_delta.yaml").read_text() == (tmp_path / files[1]).read_text()
    for doc in docs:
        rrd = next(p for p in doc["outputs"] if p.endswith(".rrd") and "latest" not in p)
        png = rrd[:-4] + ".png"
        assert png in doc["outputs"] and (tmp_path / png).stat().st_size > 10_000
        assert doc["provenance"]["model"].endswith("scene.xml") and doc["provenance"]["drive_profile"] == "paper"
    saved = tmp_path / "mine.yaml"
    assert main([*args, "--save", str(saved), "--no-record"]) == 0
    out = capsys.readouterr().out
    assert f"wrote {saved} (delta" in out and "latest" not in out and out.startswith("from: model ")
    assert yaml.safe_load(saved.read_text())["delta"]["delta1"] > 0
    assert len(list((tmp_path / "recordings").glob("identified_delta*.yaml"))) == 3
