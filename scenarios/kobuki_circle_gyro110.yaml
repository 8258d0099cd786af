# kobuki_circle.yaml with the gyro saturating at 110 deg/s: an odometry failure, not a control failure. The
# paper's controller starts saturated (pi rad/s) from the 5 cm offset, the true yaw rate peaks at 2.39 rad/s,
# above the gyro's 1.92, so the gyro heading falls 71 mrad behind the true one in the first second and stays
# there; the controller then tracks its odometry (3 mm, regulated) along a circle rotated by that angle (152 mm
# off in the true frame). Started on the path, the same twin tracks within 4.4 mm
# (bench/bench_kobuki.py --part verdict, docs/kobuki.md).
name: kobuki_circle_gyro110
duration_s: 120
trajectory: {type: circle, radius_m: 1.0, omega_rad_s: 0.1}
initial_pose: {x_m: 0.0, y_m: -0.05, theta_rad: 0.0}
controller:
  rate_Hz: 50
  pose_source: odometry
  kinematic: {mode: klancar, zeta: 0.9, b: 800}
  dynamic: {enabled: true, k_v: 5, k_omega: 5, delta: {source: analytic}}
odometry: {wheel_radius: calibrated}
drive:
  profile: kobuki
  # The defaults, written out: each part can be switched off alone.
  command_encoding: true
  wheel_controller: pid
  heading: gyro
  acceleration_limiter: false
  sensor_clock: true
  pid: {kp: 100, ki: 0.1, kd: 2, rate_Hz: 500}
  # The specification's "degrades above 110 deg/s" read as a hard limit (the profile's default until #22).
  gyro: {full_scale_rad_s: 1.9198621771937625, over_range_gain: 0.0}
expect:
  twin:
    regulated: {equals: false}
    settled: {max_position_error_m: {min: 0.05, max: 0.5}}
    controller_frame:
      regulated: {equals: true}
      settled: {max_position_error_m: {max: 0.01}}
