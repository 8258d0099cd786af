"""Physical parameters of the robot as frozen dataclasses, in SI units.

Two groups:

- :class:`PlantParams` — mass properties and geometry, read from a compiled
  MuJoCo model (never typed in here);
- :class:`DriveParams` — motor, battery, encoder and firmware constants, read
  from the ``<custom>`` numerics of the same MJCF file.

All drive quantities are also offered *as seen at the wheel*, with the gear
ratio folded in, because that is the form the Appendix-1 equations use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from twin.errors import ConfigError


@dataclass(frozen=True)
class PlantParams:
    """Mass properties and geometry of the robot (from the compiled MJCF)."""

    mass_kg: float
    """Whole robot, wheels included [kg]."""
    yaw_inertia_kg_m2: float
    """Whole robot about the vertical axis through the axle midpoint, wheel spin excluded [kg m^2]."""
    wheel_radius_m: float
    """Drive wheel rolling radius [m] (mean of the two wheels)."""
    half_track_m: float
    """Half the distance between the wheel contact points, d [m]."""
    wheel_inertia_kg_m2: float
    """Everything that spins with one wheel about its axle: wheel plus reflected rotor [kg m^2]."""
    viscous_friction_N_m_s: float
    """Viscous bearing and gear friction B_e at the wheel [N m s/rad]."""
    com_offset_m: float = 0.0
    """Forward offset of the centre of mass from the axle [m]; the reduced model neglects it."""

    def validate(self, source: str = "model") -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value):
                raise ConfigError(f"{source}: {f.name} must be finite, got {value}")
        for name in ("mass_kg", "yaw_inertia_kg_m2", "wheel_radius_m", "half_track_m",
                     "wheel_inertia_kg_m2"):
            if getattr(self, name) <= 0.0:
                raise ConfigError(f"{source}: {name} must be > 0, got {getattr(self, name)}")
        if self.viscous_friction_N_m_s < 0.0:
            raise ConfigError(f"{source}: viscous_friction_N_m_s must be >= 0, "
                              f"got {self.viscous_friction_N_m_s}")


@dataclass(frozen=True)
class DriveParams:
    """DC motors, battery, encoders and the firmware's PD velocity loop (eqs. 15-17)."""

    motor_torque_constant_N_m_per_A: float
    """Motor torque constant Kt at the motor shaft [N m/A]."""
    motor_back_emf_V_s_per_rad: float
    """Motor back-EMF constant Ke at the motor shaft [V s/rad]."""
    motor_resistance_ohm: float
    """Armature resistance R_a [ohm]."""
    gear_ratio: float
    """Motor revolutions per wheel revolution [-]."""
    gearbox_efficiency: float
    """Fraction of motor torque that reaches the wheel [-]."""
    encoder_ticks_per_motor_rev: float
    """Encoder ticks per motor revolution [-]."""
    battery_V: float
    """Terminal voltage limit: |V| <= battery_V [V]."""
    kPT: float
    """Firmware P gain on forward speed [V s/m]."""
    kDT: float
    """Firmware D gain on forward acceleration [V s^2/m]."""
    kPR: float
    """Firmware P gain on yaw rate [V s/rad]."""
    kDR: float
    """Firmware D gain on yaw acceleration [V s^2/rad]."""
    cmd_vel_timeout_s: float
    """A command older than this is replaced by zero, as the Kobuki driver does [s]."""
    odometry_rate_Hz: float
    """Rate at which the base integrates and reports odometry [Hz]."""

    @property
    def torque_constant_N_m_per_A(self) -> float:
        """k_a: wheel torque per ampere, gear ratio and gearbox efficiency folded in [N m/A]."""
        return self.motor_torque_constant_N_m_per_A * self.gear_ratio * self.gearbox_efficiency

    @property
    def back_emf_V_s_per_rad(self) -> float:
        """k_b: back-EMF per wheel rad/s, gear ratio folded in [V s/rad]."""
        return self.motor_back_emf_V_s_per_rad * self.gear_ratio

    @property
    def torque_per_volt_N_m_per_V(self) -> float:
        """k_a / R_a: wheel torque per terminal volt at zero speed [N m/V]."""
        return self.torque_constant_N_m_per_A / self.motor_resistance_ohm

    @property
    def back_emf_damping_N_m_s(self) -> float:
        """k_a k_b / R_a: the electrical damping that back-EMF adds at the wheel [N m s/rad]."""
        return self.torque_per_volt_N_m_per_V * self.back_emf_V_s_per_rad

    @property
    def encoder_ticks_per_wheel_rev(self) -> float:
        """Encoder ticks per wheel revolution [-] (2578.33 on the Kobuki)."""
        return self.encoder_ticks_per_motor_rev * self.gear_ratio

    @property
    def rad_per_tick(self) -> float:
        """Wheel angle per encoder tick [rad]."""
        return 2.0 * math.pi / self.encoder_ticks_per_wheel_rev

    def validate(self, source: str = "model") -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value):
                raise ConfigError(f"{source}: {f.name} must be finite, got {value}")
            if f.name in ("kDT", "kDR"):
                # A negative D gain is a negative added inertia: for kD below
                # -(physical inertia) the loop has a pole in the right half plane.
                continue
            if value <= 0.0:
                raise ConfigError(f"{source}: {f.name} must be > 0, got {value}")
        if self.gearbox_efficiency > 1.0:
            raise ConfigError(f"{source}: gearbox_efficiency must be <= 1, got {self.gearbox_efficiency}")


#: MJCF <custom><numeric> name for each DriveParams field.
DRIVE_NUMERICS: dict[str, str] = {
    "motor_torque_constant_N_m_per_A": "motor_torque_constant_N_m_per_A",
    "motor_back_emf_V_s_per_rad": "motor_back_emf_V_s_per_rad",
    "motor_resistance_ohm": "motor_resistance_ohm",
    "gear_ratio": "gear_ratio",
    "gearbox_efficiency": "gearbox_efficiency",
    "encoder_ticks_per_motor_rev": "encoder_ticks_per_motor_rev",
    "battery_V": "battery_V",
    "kPT": "firmware_kPT_V_s_per_m",
    "kDT": "firmware_kDT_V_s2_per_m",
    "kPR": "firmware_kPR_V_s_per_rad",
    "kDR": "firmware_kDR_V_s2_per_rad",
    "cmd_vel_timeout_s": "cmd_vel_timeout_s",
    "odometry_rate_Hz": "odometry_rate_Hz",
}
