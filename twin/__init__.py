"""twin: a MuJoCo digital twin of the TurtleBot 2 for the method of Siwek et al. (2022).

The notebook API:

    from twin import KobukiProfile, Twin, build_twin, load_twin
    tw = Twin.load()                 # models/scene.xml, drive from its <custom> numerics
    kobuki = build_twin(load_twin(), KobukiProfile())   # the real base's command path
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
    "analytic_delta": "twin.robot.delta",
    "PlantParams": "twin.robot.params",
    "DriveParams": "twin.robot.params",
    "TwinError": "twin.errors",
    "ConfigError": "twin.errors",
    "PhysicsError": "twin.errors",
    "IdentificationError": "twin.errors",
    "PlanarState": "twin.state",
    "Perturbation": "twin.robot.perturb",
    "load_scenario": "twin.io.scenario",
    "run_tracking": "twin.studies.tracking",
    "identify_twin": "twin.studies.identification",
    "identify_data": "twin.studies.identification",
    "calibrate": "twin.studies.calibration",
    "KobukiProfile": "twin.robot.kobuki",
}

#: The names a notebook needs; everything else is imported from its module (``twin.reduced``,
#: ``twin.studies.sweep``, ...). Each resolves through _LAZY on first use.
__all__ = [
    # the robot
    "Twin", "build_twin", "DriveState", "load_twin", "TwinModel", "analytic_delta", "PlantParams", "DriveParams",
    "Perturbation", "KobukiProfile",
    # the reduced model and the shared state
    "Delta", "ReducedPlant", "PlanarState",
    # the jobs
    "load_scenario", "run_tracking", "identify_twin", "identify_data", "calibrate",
    # the errors
    "TwinError", "ConfigError", "PhysicsError", "IdentificationError",
]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'twin' has no attribute {name!r}")


def __dir__() -> list[str]:
    # a notebook's completion lists the lazy names too
    return sorted(set(globals()) | set(__all__))
