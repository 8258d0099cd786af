# The tracking task every sweep variant is scored on: paper_circle, 60 s, with the
# pose read from ground truth so that the score reflects the dynamics (delta), not
# odometry error (odometry_nominal.yaml shows that separately).
name: sweep_circle
duration_s: 60
trajectory: {type: circle, radius_m: 1.0, omega_rad_s: 0.1}
initial_pose: {x_m: 0.0, y_m: -0.05, theta_rad: 0.0}
controller:
  pose_source: ground_truth
  kinematic: {mode: klancar, zeta: 0.9, b: 800}
  dynamic: {enabled: true, k_v: 5, k_omega: 5, delta: {source: analytic}}
# With ground-truth feedback the twin tracks to a tenth of a millimetre (measured 0.04 mm).
expect:
  twin: {settled: {max_position_error_m: {max: 0.00015}}}
