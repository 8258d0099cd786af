"""Sweep files (scenarios/sweeps/*.yaml) as validated data: the variants and what to run on each."""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np

from twin.errors import ConfigError
from twin.io.config import Section, read_yaml
from twin.io.expectations import parse_sweep_expectations
from twin.io.scenario import load_scenario
from twin.limits import MAX_DURATION_S, MAX_SEED, MAX_STARTS, MAX_SWEEP_VARIANTS, MIN_IDENTIFICATION_DURATION_S
from twin.reduced.excitation import KINDS, ExcitationKind
from twin.reduced.model import DELTA_KEYS
from twin.robot.build import DEFAULT_MODEL, read_spec
from twin.robot.perturb import Perturbation
from twin.schema import field_units

STUDIES = ("a_stale", "b_reidentified", "c_online")
"""The three tracking runs of every variant: (a) the nominal delta, (b) re-identified delta, (c) on-line."""
RESULTS = "results.csv"
SIDECAR = "sweep.json"
TRACE_DIR = "traces"
Adaptation = Literal["rls", "martins"]
"""Run (c)'s on-line estimator: recursive least squares or Martins' adaptive law (twin/reduced/adaptive.py)."""

METRIC_COLUMNS = ("max_position_error_m", "mean_position_error_m", "max_e_theta_rad", "rms_e_v_m_s")


def field_column(name: str) -> str:
    """CSV column of a perturbation field: its name carries its unit already (payload_kg, ...)."""
    return name


def columns(spec: SweepSpec) -> list[str]:
    cols = ["variant"] + [field_column(f) for f in spec.swept_fields + spec.fixed_fields]
    cols += [f"{k}_analytic" for k in DELTA_KEYS] + [f"{k}_identified" for k in DELTA_KEYS]
    cols += ["fit_v_percent", "fit_omega_percent"]
    cols += [f"{s}_{m}" for s in STUDIES for m in METRIC_COLUMNS]
    cols += ["status", "error", "seconds"]
    return cols


FIELD_UNITS = field_units(Perturbation)
"""Each perturbation field's unit, as declared on Perturbation's fields."""


@dataclass(frozen=True)
class IdentificationSettings:
    signal: ExcitationKind = "multisine"
    validation_signal: ExcitationKind = "steps"
    duration_s: float = 30.0
    starts: int = 2
    seed: int = 0


@dataclass(frozen=True)
class SweepSpec:
    name: str
    path: Path | None
    scenario_path: Path
    tracking_duration_s: float | None
    identification: IdentificationSettings
    adaptation: Adaptation
    variants: list[dict]
    """Each: the perturbation fields of one variant (fixed fields included)."""
    swept_fields: list[str]
    fixed_fields: list[str] = field(default_factory=list)
    record_variants: bool = False
    raw: dict = field(default_factory=dict)
    expectations: list = field(default_factory=list)
    """twin.io.expectations.Expectation over the results columns (the sweep file's ``expect:``)."""

    def settings_fingerprint(self) -> str:
        """What, besides the perturbation, decides a variant's row: scenario, durations, methods."""
        return json.dumps(
            {
                "scenario": Path(self.scenario_path).read_text(),
                "tracking_duration_s": self.tracking_duration_s,
                "identification": self.identification.__dict__,
                "adaptation": self.adaptation,
            },
            sort_keys=True,
        )

    def variant_key(self, variant: dict) -> str:
        text = json.dumps({"perturbation": variant, "settings": self.settings_fingerprint()}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _values(sec: Section, name: str) -> list[float]:
    raw = sec.get(name, kind=list)
    if not isinstance(raw, list) or not raw:
        raise ConfigError(f"{sec.key(name)}: must be a non-empty list of numbers")
    out = []
    for i, v in enumerate(raw):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"{sec.key(name)}[{i}]: must be a number, got {v!r}")
        out.append(float(v))
    return out


def parse_sweep(data: Any, *, path: Path | None = None) -> SweepSpec:
    base = path.parent if path is not None else Path.cwd()
    root = Section(data, "")
    name = root.get("name", path.stem if path else "sweep", kind=str)
    scenario_raw = root.get("scenario", kind=str)
    scenario_path = base / scenario_raw if not Path(scenario_raw).is_absolute() else Path(scenario_raw)
    if not scenario_path.is_file():
        raise ConfigError(f"scenario: {scenario_raw}: scenario file not found")
    duration = root.number("tracking_duration_s", None, 0.0, MAX_DURATION_S, low_open=True)
    ident = root.section("identification")
    settings = IdentificationSettings(
        signal=ident.choice("signal", KINDS, "multisine"),
        validation_signal=ident.choice("validation_signal", KINDS, "steps"),
        duration_s=ident.number("duration_s", 30.0, MIN_IDENTIFICATION_DURATION_S, MAX_DURATION_S),
        starts=ident.number("starts", 2, 1, MAX_STARTS, kind=int),
        seed=ident.number("seed", 0, 0, MAX_SEED, kind=int),
    )
    if settings.signal == settings.validation_signal:
        raise ConfigError("identification.validation_signal: must differ from identification.signal")
    ident.done()
    adaptation = root.choice("adaptation", get_args(Adaptation), "rls")
    fixed_raw = root.get("fixed", {}, kind=dict) or {}
    if not isinstance(fixed_raw, dict):
        raise ConfigError("fixed: must be a mapping of perturbation fields")
    Perturbation.from_mapping(fixed_raw, where="fixed")
    grid_present = "grid" in root.data
    random_present = "random" in root.data
    if grid_present == random_present:
        raise ConfigError("grid: give exactly one of grid (a list per field) or random (ranges and samples)")
    variants: list[dict] = []
    if grid_present:
        grid = root.section("grid")
        names = list(grid.data)
        if not names:
            raise ConfigError("grid: the sweep is empty (no fields to vary)")
        for n in names:
            if n not in Perturbation.field_names():
                raise ConfigError(f"grid.{n}: unknown perturbation field (expected one of: "
                                  f"{', '.join(Perturbation.field_names())})")
        lists = [_values(grid, n) for n in names]
        grid.done()
        size = int(np.prod([len(v) for v in lists]))
        if size > MAX_SWEEP_VARIANTS:
            raise ConfigError(f"grid: {size} variants is more than the {MAX_SWEEP_VARIANTS} a sweep may hold")
        for combo in itertools.product(*lists):
            variants.append({**fixed_raw, **dict(zip(names, combo, strict=True))})
    else:
        rnd = root.section("random")
        samples = rnd.get("samples", kind=int)
        if samples < 1:
            raise ConfigError(f"random.samples: the sweep is empty (samples must be >= 1, got {samples})")
        rnd.number("samples", ..., 1, MAX_SWEEP_VARIANTS, kind=int)
        seed = rnd.number("seed", 0, 0, MAX_SEED, kind=int)
        ranges = rnd.section("ranges")
        names = list(ranges.data)
        if not names:
            raise ConfigError("random.ranges: the sweep is empty (no fields to vary)")
        bounds = {}
        for n in names:
            if n not in Perturbation.field_names():
                raise ConfigError(f"random.ranges.{n}: unknown perturbation field (expected one of: "
                                  f"{', '.join(Perturbation.field_names())})")
            lo_hi = _values(ranges, n)
            if len(lo_hi) != 2 or not lo_hi[0] <= lo_hi[1]:
                raise ConfigError(f"random.ranges.{n}: must be [low, high] with low <= high")
            bounds[n] = lo_hi
        ranges.done()
        rnd.done()
        rng = np.random.default_rng(seed)
        for _ in range(samples):
            variants.append({**fixed_raw, **{n: float(rng.uniform(*bounds[n])) for n in names}})
    model = load_scenario(scenario_path).model or DEFAULT_MODEL
    robot = read_spec(Path(model))
    for i, v in enumerate(variants):
        Perturbation.from_mapping(v, where=f"variant {i}").check_model(robot, where=f"variant {i}")
    record_variants = root.get("record_variants", False, kind=bool)
    expect_raw = root.get("expect", None, kind=dict)
    root.done()
    swept = names
    fixed = [f for f in fixed_raw if f not in swept]
    spec = SweepSpec(name, path, scenario_path, duration, settings, adaptation, variants, swept, fixed,
                     record_variants, dict(data) if isinstance(data, dict) else {})
    spec.expectations.extend(parse_sweep_expectations(expect_raw, columns(spec), swept))
    return spec


def load_sweep(path: str | Path) -> SweepSpec:
    path = Path(path)
    data = read_yaml(path, "sweep")
    try:
        return parse_sweep(data, path=path)
    except ConfigError as exc:
        raise ConfigError(f"{path.name}: {exc}") from None
