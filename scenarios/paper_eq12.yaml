# The paper's eq. (12) exactly as printed: x = R sin(w t), y = 2 w t. This is not
# the circle the text describes but a sinusoid advancing along y at 0.2 m/s. The
# robot starts at the origin heading +x, 63 degrees off the reference heading.
name: paper_eq12
duration_s: 120
trajectory: {type: eq12, radius_m: 1.0, omega_rad_s: 0.1}
initial_pose: {x_m: 0.0, y_m: 0.0, theta_rad: 0.0}
controller:
  kinematic: {mode: klancar, zeta: 0.9, b: 800}
  dynamic: {enabled: true, k_v: 5, k_omega: 5, delta: {source: analytic}}
odometry: {wheel_radius: calibrated}
expect:
  twin:
    regulated: {equals: true}
    settled: {max_position_error_m: {max: 0.006}}
