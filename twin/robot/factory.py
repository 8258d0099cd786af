"""One place that turns a drive profile into a twin: the paper's (:class:`~twin.robot.sim.Twin`) or the real
Kobuki's (:class:`~twin.robot.kobuki_twin.KobukiTwin`)."""

from __future__ import annotations

from twin.robot.build import TwinModel
from twin.robot.kobuki import KobukiProfile
from twin.robot.kobuki_twin import KobukiTwin
from twin.robot.sim import Twin


def make_twin(model: TwinModel, kobuki: KobukiProfile | None = None, *, odometry_radii_m=None) -> Twin:
    """The paper profile's twin when ``kobuki`` is None, else the twin behind the Kobuki's command path."""
    if kobuki is None:
        return Twin(model, odometry_radii_m=odometry_radii_m)
    return KobukiTwin(model, kobuki, odometry_radii_m=odometry_radii_m)
