# The figure-eight of the Martins toolbox: x = r sin(2 w t), y = r (cos(w t) - 1),
# r = 1 m, w = 0.1 rad/s (peak speed 0.22 m/s), one lap in 63 s.
name: figure8
duration_s: 126
trajectory: {type: figure8, radius_m: 1.0, omega_rad_s: 0.1}
initial_pose: {x_m: 0.0, y_m: 0.0, theta_rad: 1.1071487}
controller:
  kinematic: {mode: klancar, zeta: 0.9, b: 800}
  dynamic: {enabled: true, k_v: 5, k_omega: 5, delta: {source: analytic}}
odometry: {wheel_radius: calibrated}
expect:
  twin:
    regulation_time_s: {max: 3.5}
    settled: {max_position_error_m: {max: 0.006}}
  reduced: {regulated: {equals: true}}
