"""The batch backend (twin/batch): each variant's numbers are the unbatched path's.

The unbatched path is the reference: each variant run alone by twin.studies.sweep.run_variant, its excitation by
run_excitation, its tracking by run_tracking. The physics calls are the same per variant; the per-tick arithmetic
is numpy instead of Python's floats, in the same order. On this machine every row came out bit-identical
(docs/performance.md); the tolerance is the goldens' cross-CPU one for sweep rows (tests/test_golden.py), since
numpy's sin, cos and arctan2 may take other kernels than libm's on another CPU.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_one_line_error, run_cli

from twin.batch.lanes import TwinBatch, unbatchable
from twin.errors import PhysicsError
from twin.io.scenario import load_scenario
from twin.reduced.adaptive import MartinsAdaptive
from twin.reduced.excitation import ExcitationSpec
from twin.robot.perturb import Perturbation, perturbed_twin_model
from twin.robot.sim import build_twin
from twin.studies.batch_runs import excite, track
from twin.studies.excitation_run import run_excitation
from twin.studies.sweep import VariantTask, run_variant
from twin.studies.sweep_batch import run_batch, scenario_unbatchable
from twin.studies.tracking import run_tracking, scenario_twin

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
SWEEP_CIRCLE = str(SCENARIOS / "sweep_circle.yaml")
#: tests/test_golden.py's tolerance for sweep rows across CPUs (relative, floored at 1e-6 in SI units).
REL = 3e-7
FLOOR = 1e-6
#: One variant per perturbation kind, a 2 V battery (the wheels saturate: the exact per-step path), and one that fails
#: (identification finds no first-order response through a nanometre odometry radius).
VARIANTS = [{}, {"payload_kg": 3.0, "payload_x_m": 0.05}, {"wheel_wear_left_mm": 2.0, "wheel_wear_right_mm": 0.5},
            {"tyre_friction": 0.3}, {"viscous_friction_N_m_s": 0.02},
            {"torque_constant_scale": 0.8, "resistance_scale": 1.3}, {"battery_V": 2.0},
            {"odometry_wheel_radius_m": 0.036}, {"odometry_wheel_radius_m": 1e-9}]


def _tasks(adaptation="rls", seconds=4.0):
    nominal = tuple(perturbed_twin_model(Perturbation()).delta.as_array())
    ident = {"signal": "multisine", "validation_signal": "steps", "duration_s": seconds, "starts": 1, "seed": 0}
    return [VariantTask(f"v{i}", v, SWEEP_CIRCLE, seconds, ident, adaptation, nominal, None)
            for i, v in enumerate(VARIANTS)]


def _differences(batched: dict, alone: dict) -> dict:
    assert batched.keys() - {"seconds"} == alone.keys() - {"seconds"}
    out = {}
    for key, value in alone.items():
        if key == "seconds":
            continue
        if isinstance(value, float):
            out[key] = abs(batched[key] - value) / max(abs(value), FLOOR)
        else:
            assert batched[key] == value, key
    return out


@pytest.fixture(scope="module")
def rows():
    tasks = _tasks()
    return run_batch(tasks), [run_variant(t) for t in tasks], run_batch(tasks, threads=2)


def test_every_perturbation_kind_gives_the_unbatched_row(rows):
    batched, alone, _ = rows
    assert [r["status"] for r in alone] == ["ok"] * 8 + ["error"]
    for b, a in zip(batched, alone, strict=False):
        worst = _differences(b, a)
        assert max(worst.values()) <= REL, (a["variant"], max(worst, key=worst.get))
    assert "no start of the v channel converged" in batched[-1]["error"]


def test_threads_change_nothing(rows):
    batched, _, threaded = rows
    for b, t in zip(batched, threaded, strict=False):
        assert {k: v for k, v in b.items() if k != "seconds"} == {k: v for k, v in t.items() if k != "seconds"}


def test_excitation_records_are_the_twins_own_bit_for_bit_and_the_exact_path_runs():
    """The record's v and omega are odometry increments over the period (no sin or cos): equal on any CPU. The 2 V
    battery saturates the wheels: the twin's own exact per-step code runs inside the batch."""
    models = [perturbed_twin_model(Perturbation(**p)) for p in ({}, {"battery_V": 2.0}, {"payload_kg": 5.0})]
    spec = ExcitationSpec(kind="steps", duration_s=3.0, seed=4)
    batch = TwinBatch([build_twin(m) for m in models], period_steps=10)
    records = excite(batch, spec)
    assert batch.saturated_steps > 0 and all(batch.alive)
    for model, record in zip(models, records, strict=False):
        alone = run_excitation(build_twin(model), spec).record
        assert np.array_equal(record.v, alone.v) and np.array_equal(record.omega, alone.omega)


def test_martins_tracking_follows_the_unbatched_run():
    """Martins' adaptation chatters into a limit cycle after seconds (docs/performance.md), where a last-bit
    difference grows: 2 s of it, before the growth, at the sweep rows' tolerance."""
    scenario = load_scenario(SWEEP_CIRCLE)
    models = [perturbed_twin_model(Perturbation(**p)) for p in ({}, {"payload_kg": 4.0})]
    nominal = models[0].delta
    batch = TwinBatch([scenario_twin(scenario, m) for m in models], period_steps=10)
    results = track(batch, scenario, np.array([nominal.as_array()] * 2), "martins", duration_s=2.0)
    for model, result in zip(models, results, strict=False):
        alone = run_tracking(scenario, duration_s=2.0, twin=scenario_twin(scenario, model), controller_delta=nominal,
                             adapter=lambda name, d, period: MartinsAdaptive(d, period), plants=("twin",),
                             telemetry=False, record_bodies=False)
        for name in ("pose", "velocity", "command"):
            mine, theirs = getattr(result.plants["twin"], name).array, getattr(alone.plants["twin"], name).array
            assert np.max(np.abs(mine - theirs) / np.maximum(np.abs(theirs), FLOOR)) <= REL, name


def test_a_diverging_variant_is_masked_and_the_others_go_on():
    """A twin whose physics turns non-finite (a NaN damping in its model) stops with the unbatched path's error; the
    batch steps the rest."""
    scenario = load_scenario(SWEEP_CIRCLE)
    twins = [scenario_twin(scenario, perturbed_twin_model(Perturbation())) for _ in range(2)]
    batch = TwinBatch(twins, period_steps=10)
    batch.reset(0.0, 0.0, 0.0)
    batch.command(np.array([0.1, 0.1]), np.zeros(2))
    batch.advance()
    twins[0].mj.dof_damping[:] = math.nan
    for _ in range(3):
        batch.advance()
    assert list(batch.alive) == [False, True]
    alone = scenario_twin(scenario, perturbed_twin_model(Perturbation()))
    alone.reset(0.0, 0.0, 0.0)
    alone.command(0.1, 0.0)
    alone.step(10)
    alone.mj.dof_damping[:] = math.nan
    with pytest.raises(PhysicsError) as raised:
        alone.step(30)
    assert batch.errors[0] == str(raised.value).splitlines()[0]
    assert batch.truth[0][1] > 0.0  # the other twin drove on
    assert batch.step_count == 40


def test_what_cannot_be_batched_says_why(tmp_path):
    kobuki = build_twin(perturbed_twin_model(Perturbation()), profile=load_scenario(
        SCENARIOS / "kobuki_circle.yaml").drive.kobuki)
    assert "profile" in unbatchable(kobuki, 10)
    sweep = tmp_path / "k.yaml"
    sweep.write_text(f"name: k\nscenario: {SCENARIOS / 'kobuki_circle.yaml'}\ntracking_duration_s: 2\n"
                     "identification: {duration_s: 4, starts: 1}\ngrid: {payload_kg: [0]}\n")
    proc = run_cli("sweep", str(sweep), "--backend", "batch", "--out", str(tmp_path / "out"))
    assert_one_line_error(proc, "--backend", "batch: drive.profile is not paper", "--backend local")
    assert not (tmp_path / "out").exists()


def test_a_setting_every_variant_shares_fails_each_row_as_unbatched():
    """A tracking run shorter than one control period: the pool's rows say so, and so do the batch's."""
    tasks = [dataclasses.replace(t, tracking_duration_s=0.015) for t in _tasks(seconds=2.0)[:2]]
    batched, alone = run_batch(tasks), [run_variant(t) for t in tasks]
    assert [r["error"] for r in batched] == [r["error"] for r in alone]
    assert all("shorter than one control period" in r["error"] for r in batched)
    for b, a in zip(batched, alone, strict=True):
        assert max(_differences(b, a).values()) == 0.0


def test_a_control_rate_off_the_packets_is_refused(tmp_path):
    scenario = tmp_path / "slow.yaml"
    scenario.write_text(Path(SWEEP_CIRCLE).read_text().replace("pose_source: ground_truth",
                                                                "pose_source: ground_truth\n  rate_Hz: 25"))
    assert "controller.rate_Hz (25 Hz)" in scenario_unbatchable(load_scenario(scenario))
    assert scenario_unbatchable(load_scenario(SWEEP_CIRCLE)) is None


def test_a_command_is_not_held_past_the_command_paths_timeout():
    """The paper profile's command path zeroes a command older than its timeout, which the batch does not model: it
    refuses the period that would reach it rather than drive on a stale command."""
    twins = [build_twin(perturbed_twin_model(Perturbation()))]
    timeout = twins[0].channel.timeout
    batch = TwinBatch(twins, period_steps=10)
    batch.reset(0.0, 0.0, 0.0)
    batch.command(np.array([0.1]), np.zeros(1))
    for _ in range(timeout // 10):
        batch.advance()
    with pytest.raises(ValueError, match="timeout"):
        batch.advance()
    batch.command(np.array([0.1]), np.zeros(1))
    batch.advance()


def test_auto_batches_large_sweeps_where_the_scenario_allows_it():
    """`--backend auto` (the default): the batch from AUTO_BATCH_MIN variants per worker on, where it applies; the
    pool below that, on a scenario the batch cannot run, and for per-variant recordings."""
    from twin.studies.sweep import AUTO_BATCH_MIN, check_backend

    circle, kobuki = load_scenario(SWEEP_CIRCLE), load_scenario(SCENARIOS / "kobuki_circle.yaml")
    assert check_backend("auto", circle, False, None, AUTO_BATCH_MIN * 2, 2) == "batch"
    assert check_backend("auto", circle, False, None, AUTO_BATCH_MIN * 2 - 1, 2) == "local"
    assert check_backend("auto", circle, True, None, AUTO_BATCH_MIN * 2, 2) == "local"
    assert check_backend("auto", kobuki, False, None, AUTO_BATCH_MIN * 2, 2) == "local"
    assert check_backend("local", circle, False, None, AUTO_BATCH_MIN * 2, 2) == "local"


def test_a_base_flung_past_mujocos_limits_stops_the_variant_as_unbatched():
    """A base flung past MuJoCo's position limit within a period: mj_step warns and resets the data mid-chunk; the
    batch puts the period back and stops that twin with the unbatched path's error, at the same time."""
    scenario = load_scenario(SWEEP_CIRCLE)

    def spin(twin):
        twin.data.qpos[twin.physics.qpos_adr] = 9.99e9
        twin.data.qvel[twin.physics.root_dof] = 1e9

    twins = [scenario_twin(scenario, perturbed_twin_model(Perturbation())) for _ in range(2)]
    batch = TwinBatch(twins, period_steps=10)
    batch.reset(0.0, 0.0, 0.0)
    batch.command(np.array([0.1, 0.1]), np.zeros(2))
    batch.advance()
    spin(twins[0])
    batch.sync()
    for _ in range(3):
        batch.command(np.array([0.1, 0.1]), np.zeros(2))
        batch.advance()
    alone = scenario_twin(scenario, perturbed_twin_model(Perturbation()))
    alone.reset(0.0, 0.0, 0.0)
    alone.command(0.1, 0.0)
    alone.step(10)
    spin(alone)
    with pytest.raises(PhysicsError) as raised:
        alone.step(30)
    assert list(batch.alive) == [False, True]
    assert batch.periods_put_back == 1  # the flung twin's one period; the other twin's run natively
    assert batch.errors[0] == str(raised.value).splitlines()[0]


def test_the_screen_decides_as_the_drive_does():
    """The batch's saturation screen on arrays against PaperPD._demanded_voltage, the drive's own scalar check, on
    random wheel velocities and accelerations at a chunk's start (the end at rest): the same keep-or-rerun decision
    for every twin and draw, both decisions drawn."""
    from twin.robot.paper_drive import NEAR_LIMIT

    perturbations = ({}, {"torque_constant_scale": 0.8, "resistance_scale": 1.3}, {"battery_V": 8.0})
    twins = [build_twin(perturbed_twin_model(Perturbation(**p))) for p in perturbations]
    batch = TwinBatch(twins, period_steps=10)
    batch.reset(0.0, 0.0, 0.0)
    n, dofs = len(twins), list(twins[0].physics.wheel_dofs)
    rng = np.random.default_rng(7)
    decisions = []
    for _ in range(200):
        cmd = rng.uniform(-1.0, 1.0, (n, 2)) * (0.04, 0.2)  # at rest, a few volts
        qvel, qacc = rng.normal(0.0, 1.5, (n, 2)), rng.normal(0.0, 8.0, (n, 2))  # either side of the margin
        batch.command(cmd[:, 0], cmd[:, 1])
        start_v, start_qacc = np.zeros_like(batch._v), np.zeros_like(batch._w)
        start_v[:, dofs], start_qacc[:, dofs] = qvel, qacc
        batch._v, batch._w = np.zeros_like(batch._v), np.zeros_like(batch._w)  # the chunk's end at rest
        mine = batch._passed(np.arange(n), start_v, start_qacc)
        theirs = []
        for i, twin in enumerate(twins):
            drive, physics = twin.drive, twin.physics
            drive._cmd = tuple(cmd[i])
            physics.qvel[dofs], physics.qacc[dofs] = qvel[i], qacc[i]
            start_ok = max(map(abs, drive._demanded_voltage())) < NEAR_LIMIT * drive._battery_V
            physics.qvel[dofs], physics.qacc[dofs] = 0.0, 0.0
            end_ok = max(map(abs, drive._demanded_voltage())) < NEAR_LIMIT * drive._battery_V
            theirs.append(start_ok and end_ok)
        assert list(mine) == theirs
        decisions += theirs
    assert 0.2 < np.mean(decisions) < 0.8


def test_a_twin_on_another_integrator_runs_unbatched():
    """The drive's split first step (mj_forward + mj_implicit) is mj_step under implicitfast only: on another
    integrator the twin alone fails where a batch's mj_step would run, so the batch refuses it."""
    import mujoco

    twin = build_twin(perturbed_twin_model(Perturbation()))
    assert unbatchable(twin, 10) is None
    twin.mj.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    assert "implicitfast" in unbatchable(twin, 10)
