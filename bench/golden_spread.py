"""How far the goldens move across CPUs: the measurement behind tests/test_golden.py's tolerances.

    python bench/golden_spread.py [--config NAME ...] [--against-json OLD_GOLDEN.json] [--json]

Runs the golden fingerprint (tests/golden/make_golden.py: every golden scenario, the identification) and
the two sweep variants' rows (tests/golden/make_sweep_golden.py) once per configuration, each in its own
process, and reports the largest relative difference of each against this machine's default run and
against the stored goldens:

- ``default``: this machine as it is;
- ``npy-v2``: numpy's SIMD dispatch narrowed to its x86-64-v2 baseline (``NPY_DISABLE_CPU_FEATURES``; on a
  CPU with AVX-512 the AVX-512 groups are switched off too);
- ``blas-sandybridge`` / ``blas-nehalem`` / ``blas-prescott``: OpenBLAS's kernels for an older core
  (``OPENBLAS_CORETYPE``), which change the blocking and FMA use of every LAPACK call (LM, intervals,
  least squares);
- ``libm-sse2``: glibc's libm without its AVX, AVX2 and FMA variants (``GLIBC_TUNABLES``), the path of a CPU
  without FMA: sin, cos, exp, atan2 and log then differ in their last bit for some arguments, and every
  trace through MuJoCo and the controllers inherits that;
- ``narrowest``: all three narrowed together;
- ``blas-1-thread``: one OpenBLAS thread.

MuJoCo picks its own kernels at build time, so its cross-CPU part shows only between machines: run this
on every machine you can (a `device` machine when one is lent) and pass an older golden written elsewhere
with ``--against-json`` (e.g. ``git show 1325876:tests/golden/paper_profile.json > /tmp/old.json``) to
compare its numbers with this machine's.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = ROOT / "tests" / "golden"
sys.path.insert(0, str(GOLDEN))

import compare  # noqa: E402
import make_golden  # noqa: E402
import make_sweep_golden  # noqa: E402

_NARROW_NPY = "X86_V3 X86_V4 AVX512_ICL AVX512_SPR"
_NARROW_LIBM = "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX"
CONFIGS = {
    "default": {},
    "npy-v2": {"NPY_DISABLE_CPU_FEATURES": _NARROW_NPY},
    "blas-sandybridge": {"OPENBLAS_CORETYPE": "Sandybridge"},
    "blas-nehalem": {"OPENBLAS_CORETYPE": "Nehalem"},
    "blas-prescott": {"OPENBLAS_CORETYPE": "Prescott"},
    "libm-sse2": {"GLIBC_TUNABLES": _NARROW_LIBM},
    "narrowest": {"NPY_DISABLE_CPU_FEATURES": _NARROW_NPY, "OPENBLAS_CORETYPE": "Prescott",
                  "GLIBC_TUNABLES": _NARROW_LIBM},
    "blas-1-thread": {"OPENBLAS_NUM_THREADS": "1"},
}

_CHILD = """
import pickle, sys
sys.path.insert(0, {golden!r})
import make_golden, make_sweep_golden
pickle.dump({{"fingerprint": make_golden.fingerprint(), "sweep": make_sweep_golden.variant_rows()}},
            open({out!r}, "wb"))
"""


def run_config(name: str) -> dict:
    with tempfile.TemporaryDirectory(prefix="twin-spread-") as tmp:
        out = Path(tmp) / "fp.pkl"
        env = {**os.environ, **CONFIGS[name]}
        subprocess.run([sys.executable, "-c", _CHILD.format(golden=str(GOLDEN), out=str(out))], check=True,
                       env=env, cwd=ROOT)
        return pickle.loads(out.read_bytes())


def summary(run: dict, base: dict) -> dict:
    now_numbers, now_traces = make_golden.split(run["fingerprint"])
    base_numbers, base_traces = make_golden.split(base["fingerprint"])
    out = {}
    for label, diffs in (
        ("identification", compare.number_differences(now_numbers["identification"], base_numbers["identification"])),
        ("metrics", compare.number_differences(now_numbers["tracking"], base_numbers["tracking"])),
        ("traces", compare.trace_differences(now_traces, base_traces) if base_traces else []),
        ("sweep rows", compare.number_differences(make_sweep_golden.held(run["sweep"]),
                                                  make_sweep_golden.held(base["sweep"]))),
        ("unheld", compare.number_differences(_unheld(run["sweep"]), _unheld(base["sweep"]))),
    ):
        w = compare.worst(diffs)
        out[label] = {"max_relative": w.relative, "where": w.path,
                      "differing": sum(d.relative > 0 for d in diffs), "of": len(diffs)}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", nargs="+", choices=list(CONFIGS), default=list(CONFIGS))
    parser.add_argument("--against-json", type=Path, help="an older paper_profile.json (numbers only) to compare with")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    configs = ["default", *[c for c in args.config if c != "default"]]
    runs = {}
    for name in configs:
        print(f"running {name} ...", file=sys.stderr, flush=True)
        runs[name] = run_config(name)
    stored = {"fingerprint": make_golden.load(), "sweep": json.loads((GOLDEN / "sweep_variant.json").read_text())}
    report = {"cpu": _cpu(), "against_default": {n: summary(runs[n], runs["default"]) for n in configs[1:]},
              "against_stored": {n: summary(runs[n], stored) for n in configs}}
    if args.against_json:
        old = json.loads(args.against_json.read_text())
        old_fp = {"identification": old["identification"],
                  "tracking": {k: {"duration_s": v["duration_s"], "metrics": v["metrics"], "traces": {}}
                               for k, v in old["tracking"].items()}}
        report["against_old_json"] = {n: summary({"fingerprint": _numbers_only(runs[n]["fingerprint"]),
                                                  "sweep": runs[n]["sweep"]},
                                                 {"fingerprint": old_fp, "sweep": stored["sweep"]})
                                      for n in configs}
    if args.json:
        print(json.dumps(report, indent=1))
        return
    print(f"CPU: {report['cpu']}")
    for section, rows in report.items():
        if section == "cpu":
            continue
        print(f"\n{section}:")
        for config, parts in rows.items():
            cells = "  ".join(f"{label} {p['max_relative']:.2e} ({p['differing']}/{p['of']})"
                              for label, p in parts.items())
            print(f"  {config:18s} {cells}")
            for label, p in parts.items():
                if p["max_relative"] > 0:
                    print(f"  {'':18s}   worst {label}: {p['where']}")


def _unheld(rows: dict) -> dict:
    return {key: {c: v for c, v in rows[key].items() if c.startswith(prefix)}
            for key, prefix in make_sweep_golden.UNHELD.items()}


def _numbers_only(fp: dict) -> dict:
    return {"identification": fp["identification"],
            "tracking": {k: {**v, "traces": {}} for k, v in fp["tracking"].items()}}


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    import platform

    return platform.processor() or platform.machine()


if __name__ == "__main__":
    main()
