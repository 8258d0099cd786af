# A lap around a 3 m x 2 m lab through eight waypoints (lab_loop.csv), as a closed cubic spline at about
# 0.2 m/s: the reference's heading, speed, yaw rate and their rates come from the spline analytically.
name: lab_loop
duration_s: 90
trajectory: {type: waypoints, file: lab_loop.csv, speed_m_s: 0.2, closed: true}
initial_pose: {x_m: 0.0, y_m: -0.05, theta_rad: -0.13}
controller:
  pose_source: ground_truth
  kinematic: {mode: klancar, zeta: 0.9, b: 800}
  dynamic: {enabled: true, k_v: 5, k_omega: 5, delta: {source: analytic}}
