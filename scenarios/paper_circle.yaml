# The paper's circular test (section 3): R = 1 m at 0.1 rad/s (0.1 m/s), tracked by
# the Klancar kinematic law with feed-forward plus the inverse-dynamics law of
# eq. (11), with the twin's analytic delta. The robot starts 5 cm to the right of
# the path, so the regulation transient of the paper's Fig. 6 exists. Odometry is
# calibrated to the tyres' rolling radius, as a careful lab would; the nominal
# 0.035 m would add a 0.16 % distance drift (see reverse.yaml and docs/control.md).
name: paper_circle
duration_s: 120
trajectory:
  type: circle
  radius_m: 1.0
  omega_rad_s: 0.1
initial_pose: {x_m: 0.0, y_m: -0.05, theta_rad: 0.0}
controller:
  rate_Hz: 50
  pose_source: odometry
  kinematic: {mode: klancar, zeta: 0.9, b: 800}
  dynamic:
    enabled: true
    k_v: 5
    k_omega: 5
    # Or {source: file, path: ../recordings/identified_delta.yaml} after `twin identify`.
    delta: {source: analytic}
odometry: {wheel_radius: calibrated}
# What the run must show (`twin run` exits 1 otherwise; `twin check scenarios/` in CI): the paper's
# simulation errors (section 3.1) bound the twin, our own measured ones (1.1 mm, 1.1 mrad after the first
# minute) a tighter band, and the reduced plant tracks exactly with its own delta.
expect:
  twin:
    settled:
      max_abs: {e_x_m: {max: 0.031}, e_y_m: {max: 0.025}, e_theta_rad: {max: 0.014}}
      max_position_error_m: {max: 0.003}
    regulation_time_s: {max: 3.5}
  reduced:
    regulated: {equals: true}
    settled: {max_position_error_m: {max: 1.0e-6}}
