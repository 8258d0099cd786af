# Backward driving (k = 1 in eq. 12): the circle driven in reverse, heading
# theta_r = atan2(y', x') + pi and v_r < 0. Odometry uses the wheel
# radius calibrated to the rolling radius, as in paper_circle.yaml.
name: reverse
duration_s: 120
trajectory: {type: circle, radius_m: 1.0, omega_rad_s: 0.1, reverse: true}
initial_pose: {x_m: 0.0, y_m: -0.05, theta_rad: 3.14159265}
controller:
  kinematic: {mode: klancar, zeta: 0.9, b: 800}
  dynamic: {enabled: true, k_v: 5, k_omega: 5, delta: {source: analytic}}
odometry: {wheel_radius: calibrated}
expect:
  twin:
    regulation_time_s: {max: 3.5}
    settled: {max_position_error_m: {max: 0.003}}
