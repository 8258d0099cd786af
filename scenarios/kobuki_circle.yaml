# The paper's circle (paper_circle.yaml) on a twin that behaves like the TurtleBot 2's real command path
# (drive.profile: kobuki, docs/kobuki.md): the driver's integer speed/radius encoding, the firmware's
# per-wheel PID with its factory gains, the gyro heading kobuki_node uses by default, 50 Hz sensor packets
# that also carry the commands to the firmware, and the 170 ms transport delay that makes the reported
# 200 ms from command to odometry. The controller is the paper's, with the twin's analytic delta: it does
# not know any of this. Compare with paper_circle.yaml: what the real robot's command path costs. The gyro
# reads to 250 deg/s (its chip's probable range, inferred from kobuki_node's scale: docs/kobuki.md).
name: kobuki_circle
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
# What the run must show (bench/bench_kobuki.py --part verdict): on the real command path the paper's controller
# still tracks the circle, about 8 mm off over the second half (measured 8.0 mm, regulated at 2.14 s; in the
# odometry frame 3.0 mm), and the reduced model with the same delta tracks far closer. With the gyro read as
# saturating at 110 deg/s the same run does not regulate: kobuki_circle_gyro110.yaml holds that mechanism.
expect:
  twin:
    regulated: {equals: true}
    settled: {max_position_error_m: {max: 0.016}}
    controller_frame: {regulated: {equals: true}}
  reduced:
    regulated: {equals: true}
