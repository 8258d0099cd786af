"""Run an excitation on the twin and record it as a ROS user would: /cmd_vel in, /odom out.

The record's measured v, omega are the odometry twist at 50 Hz. Ground truth
(MuJoCo's own velocities and pose) is kept beside it for diagnosis only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin.control.loop import DRIVE, POSE, WHEEL_ANGLES
from twin.errors import ConfigError
from twin.reduced.excitation import ExcitationSpec, generate
from twin.reduced.record import VelocityRecord
from twin.robot.sim import Twin
from twin.state import Signals


@dataclass(frozen=True)
class ExcitationRun:
    spec: ExcitationSpec
    record: VelocityRecord
    """What the identifier sees: commands and odometry."""
    truth_v: np.ndarray
    truth_omega: np.ndarray
    truth_pose: Signals
    """x [m], y [m], theta [rad] from MuJoCo."""
    drive: Signals
    """Wheel voltages [V], motor torques at the wheel [N m] and wheel speeds [rad/s]."""
    odometry_pose: Signals
    """x [m], y [m], theta [rad] as the odometry reported them."""
    wheel_angles: Signals
    """left_rad, right_rad: the wheel joints' angles."""


def run_excitation(twin: Twin, spec: ExcitationSpec) -> ExcitationRun:
    t, v_cmd, w_cmd = generate(spec)
    rate = twin.model.drive.odometry_rate_Hz
    if abs(spec.rate_Hz - rate) > 1e-9:
        raise ConfigError(f"excitation.rate_Hz: must equal the odometry rate ({rate} Hz) on the twin")
    twin.reset()
    period = 1.0 / rate
    # Rows as tuples per tick, arrays once at the end (cheaper than numpy element writes at every tick).
    measured, truth, pose, drive, odo_pose, wheels = [], [], [], [], [], []
    for k in range(t.size):
        if k > 0:
            twin.advance(period)
            odo = twin.odometry()
            measured.append((odo.v, odo.omega))
        else:
            measured.append((0.0, 0.0))
        g = twin.ground_truth()
        truth.append((g.v, g.omega))
        pose.append((g.x, g.y, g.theta))
        ds = twin.drive_state()
        drive.append((ds.voltage_left_V, ds.voltage_right_V, ds.torque_left_N_m, ds.torque_right_N_m,
                      ds.wheel_speed_left_rad_s, ds.wheel_speed_right_rad_s))
        odo = twin.odometry()
        odo_pose.append((odo.x, odo.y, odo.theta))
        wheels.append(twin.wheel_angles())
        twin.command(float(v_cmd[k]), float(w_cmd[k]))
    v, w = np.array(measured, dtype=float).T.copy()
    tv, tw = np.array(truth, dtype=float).T.copy()
    pose, drive = Signals(POSE, np.array(pose, dtype=float)), Signals(DRIVE, np.array(drive, dtype=float))
    odo_pose = Signals(POSE, np.array(odo_pose, dtype=float))
    wheels = Signals(WHEEL_ANGLES, np.array(wheels, dtype=float))
    record = VelocityRecord(t, v_cmd, w_cmd, v, w, source=f"twin excitation ({spec.kind}, seed {spec.seed})",
                            meta={"model": str(twin.model.path), "excitation": spec.kind, "seed": spec.seed,
                                  "duration_s": spec.duration_s})
    return ExcitationRun(spec, record, tv, tw, pose, drive, odo_pose, wheels)
