# The ablation: the Klancar kinematic law alone, its output sent as cmd_vel with no
# dynamic compensation. The firmware's P-only loop then settles at v_d / delta3,
# 14 % slow on the twin (delta3 = 1.16), so the robot lags the reference.
name: kinematic_only
duration_s: 120
trajectory: {type: circle, radius_m: 1.0, omega_rad_s: 0.1}
initial_pose: {x_m: 0.0, y_m: -0.05, theta_rad: 0.0}
controller:
  kinematic: {mode: klancar, zeta: 0.9, b: 800}
  dynamic: {enabled: false}
odometry: {wheel_radius: calibrated}
# Without dynamic compensation the twin still regulates, with errors a few times larger (measured 2.6 mm).
expect:
  twin:
    regulated: {equals: true}
    settled: {max_position_error_m: {min: 0.0015, max: 0.008}}
