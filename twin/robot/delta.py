"""The reduced model's delta1..delta4 derived from the physics (docs/model.md).

Pure numerics. With the wheel speeds w_r, w_l and v = r (w_r + w_l)/2,
w = r (w_r - w_l)/(2 d), the motor (eq. 15), the wheel (eq. 16), the chassis
(m dv/dt = F_r + F_l, I_z dw/dt = d (F_r - F_l)) and the PD loop (eq. 17)
give, with K_v = k_a r k_PT / R_a and K_w = k_a r k_PR / (R_a d):

    delta1 = (I_w + m r^2 / 2)          R_a / (k_a r k_PT)    + k_DT / k_PT
    delta3 = 1 + (B_e + k_a k_b / R_a)  R_a / (k_a r k_PT)
    delta2 = (I_w + r^2 I_z / (2 d^2))  R_a d / (k_a r k_PR)  + k_DR / k_PR
    delta4 = 1 + (B_e + k_a k_b / R_a)  R_a d / (k_a r k_PR)

Every physical term is positive, so delta3 > 1 and delta4 > 1.

When the firmware's assumed wheel radius r_f differs from the true rolling
radius r (worn tyres), the loop regulates r_f/r times the true speed: with
rho = r_f / r the P and D terms act on rho v, so delta1 gains rho k_DT/k_PT in
place of k_DT/k_PT and delta3 = rho + (B_e + k_a k_b/R_a)/K_v (likewise for the
yaw channel). With unequal wear the two channels couple; the reduced model
then uses the mean radius (an approximation, docs/perturbation.md).
"""

from __future__ import annotations

from twin.errors import ConfigError
from twin.reduced.model import Delta
from twin.robot.params import DriveParams, PlantParams


def forward_inertia_kg_m2(plant: PlantParams) -> float:
    """I_w + m r^2/2: the forward channel's inertia seen at one wheel [kg m^2]."""
    return plant.wheel_inertia_kg_m2 + 0.5 * plant.mass_kg * plant.wheel_radius_m**2


def yaw_inertia_at_wheel_kg_m2(plant: PlantParams) -> float:
    """I_w + r^2 I_z/(2 d^2): the yaw channel's inertia seen at one wheel [kg m^2]."""
    r, d = plant.wheel_radius_m, plant.half_track_m
    return plant.wheel_inertia_kg_m2 + r**2 * plant.yaw_inertia_kg_m2 / (2.0 * d**2)


def analytic_delta(plant: PlantParams, drive: DriveParams, firmware_radius_m: float | None = None) -> Delta:
    """delta1..delta4 implied by the plant and the drive. Raises ConfigError if the loop is unstable.

    ``firmware_radius_m``: the wheel radius the firmware converts encoder speed with
    (default: the true radius, rho = 1)."""
    r, d = plant.wheel_radius_m, plant.half_track_m
    rho = 1.0 if firmware_radius_m is None else firmware_radius_m / r
    ka_over_R = drive.torque_per_volt_N_m_per_V
    damping = plant.viscous_friction_N_m_s + drive.back_emf_damping_N_m_s
    gain_v = ka_over_R * r * drive.kPT          # wheel torque per (m/s) of speed error
    gain_w = ka_over_R * r * drive.kPR / d      # wheel torque per (rad/s) of yaw-rate error
    delta = Delta(
        delta1=forward_inertia_kg_m2(plant) / gain_v + rho * drive.kDT / drive.kPT,
        delta2=yaw_inertia_at_wheel_kg_m2(plant) / gain_w + rho * drive.kDR / drive.kPR,
        delta3=rho + damping / gain_v,
        delta4=rho + damping / gain_w,
    )
    for key, gain in (("delta1", "kDT"), ("delta2", "kDR")):
        if getattr(delta, key) <= 0.0:
            raise ConfigError(
                f"firmware {gain} = {getattr(drive, gain)} makes the velocity loop unstable "
                f"({key} = {getattr(delta, key):.4g} <= 0: the D term cancels more inertia than the robot has)")
    return delta


def saturated_top_speed_m_s(plant: PlantParams, drive: DriveParams, battery_V: float | None = None) -> float:
    """Steady forward speed with both wheels at the full battery voltage [m/s].

    From k_a (V - k_b w)/R_a = B_e w at the wheel (no load torque on flat ground).
    """
    volts = drive.battery_V if battery_V is None else battery_V
    ka_over_R = drive.torque_per_volt_N_m_per_V
    wheel_speed = ka_over_R * volts / (plant.viscous_friction_N_m_s + drive.back_emf_damping_N_m_s)
    return wheel_speed * plant.wheel_radius_m
