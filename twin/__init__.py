"""twin: a MuJoCo digital twin of the TurtleBot 2 for the method of Siwek et al. (2022).

The notebook API:

    from twin import Twin, load_twin
    tw = Twin.load()                 # models/scene.xml, drive from its <custom> numerics
    tw.model.delta                   # analytic delta1..delta4
    tw.command(0.2, 0.1); tw.advance(2.0)
    tw.ground_truth(), tw.odometry(), tw.drive_state()

Imports are lazy so that ``import twin`` (and ``twin --help``) stays fast.
"""

from __future__ import annotations

__version__ = "0.1.0"

_LAZY = {
    "Twin": "twin.robot.sim",
    "build_twin": "twin.robot.sim",
    "DriveState": "twin.robot.drive",
    "load_twin": "twin.robot.build",
    "TwinModel": "twin.robot.build",
    "Delta": "twin.reduced.model",
    "ReducedPlant": "twin.reduced.model",
    "PAPER_TABLE2_DELTA": "twin.reduced.model",
    "analytic_delta": "twin.robot.delta",
    "PlantParams": "twin.robot.params",
    "DriveParams": "twin.robot.params",
    "TwinError": "twin.errors",
    "ConfigError": "twin.errors",
    "PhysicsError": "twin.errors",
    "IdentificationError": "twin.errors",
    "PlanarState": "twin.state",
    "Signals": "twin.state",
    "Perturbation": "twin.robot.perturb",
    "load_scenario": "twin.io.scenario",
    "run_tracking": "twin.studies.tracking",
    "identify_twin": "twin.studies.identification",
    "identify_data": "twin.studies.identification",
    "calibrate": "twin.studies.calibration",
    "KobukiProfile": "twin.robot.kobuki",
}

#: The flat module names of version 0.1, kept as aliases of where each module lives now, so that
#: ``from twin.sim import Twin`` and pickles that name ``twin.sweep.VariantTask`` keep working. They
#: resolve lazily: nothing is imported until an old name is.
MOVED = {
    "twin.params": "twin.robot.params", "twin.delta": "twin.robot.delta", "twin.odometry": "twin.robot.odometry",
    "twin.build": "twin.robot.build", "twin.sim": "twin.robot.sim", "twin.perturb": "twin.robot.perturb",
    "twin.summary": "twin.robot.summary", "twin.firstorder": "twin.reduced.firstorder",
    "twin.identify": "twin.reduced.identify", "twin.adaptive": "twin.reduced.adaptive",
    "twin.excitation": "twin.reduced.excitation", "twin.velocity_record": "twin.reduced.record",
    "twin.trajectory": "twin.control.trajectory", "twin.controllers": "twin.control.laws",
    "twin.metrics": "twin.control.metrics", "twin.config": "twin.io.config", "twin.scenario": "twin.io.scenario",
    "twin.atomic": "twin.io.atomic", "twin.data_io": "twin.io.datafiles", "twin.results_io": "twin.io.results",
    "twin.recording": "twin.io.recording", "twin.viewer": "twin.io.viewer", "twin.figures": "twin.io.figures",
    "twin.experiment": "twin.studies.excitation_run", "twin.identification": "twin.studies.identification",
    "twin.tracking": "twin.studies.tracking", "twin.run": "twin.studies.run", "twin.sweep": "twin.studies.sweep",
    "twin.sweep_spec": "twin.studies.sweep_spec", "twin.sweep_report": "twin.studies.sweep_report",
    "twin.payload_study": "twin.studies.payload_step",
}


class _MovedModules:
    """A meta-path finder that answers an old module name with the module at its new place."""

    @staticmethod
    def find_spec(name, path=None, target=None):
        if name not in MOVED:
            return None
        import importlib.util

        return importlib.util.spec_from_loader(name, _MovedModules)

    @staticmethod
    def create_module(spec):
        import importlib

        return importlib.import_module(MOVED[spec.name])

    @staticmethod
    def exec_module(module):
        return None


def _install_aliases() -> None:
    import sys

    if not any(isinstance(f, type) and f is _MovedModules for f in sys.meta_path):
        sys.meta_path.append(_MovedModules)


_install_aliases()

__all__ = sorted(_LAZY)


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'twin' has no attribute {name!r}")
