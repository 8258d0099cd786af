# The paper's circle with a 200 ms command-to-motion delay, the dead time users measured on a real Kobuki
# (shared/reference/kobuki-command-path.md, kobuki issue 389): the twin acts on each command 200 ms late
# (drive.command_latency_s) and the reduced plant carries the same input delay. The controller does not
# know about it. Compare with paper_circle.yaml: what the delay costs the paper's controller.
name: latency_200ms
duration_s: 120
trajectory: {type: circle, radius_m: 1.0, omega_rad_s: 0.1}
initial_pose: {x_m: 0.0, y_m: -0.05, theta_rad: 0.0}
controller:
  rate_Hz: 50
  pose_source: odometry
  kinematic: {mode: klancar, zeta: 0.9, b: 800}
  dynamic:
    enabled: true
    k_v: 5
    k_omega: 5
    delta: {source: inline, delta1: 0.20433, delta2: 0.20464, delta3: 1.15951, delta4: 1.15951,
            dead_time_v_s: 0.2, dead_time_omega_s: 0.2}
odometry: {wheel_radius: calibrated}
drive: {command_latency_s: 0.2}
# The delay slows the regulation (measured 5.6 s against 2.2 s without) but the slow circle still settles.
expect:
  twin:
    regulation_time_s: {min: 4.0}
    settled: {max_position_error_m: {max: 0.004}}
