# A 4 kg payload is put on the top plate 30 s into the paper's circle, by changing
# the live MuJoCo model (mass, inertia, mj_setConst). `twin run` compares fixed,
# re-identified and on-line (RLS) delta before, during and after the step.
name: payload_step
duration_s: 90
trajectory: {type: circle, radius_m: 1.0, omega_rad_s: 0.1}
initial_pose: {x_m: 0.0, y_m: -0.05, theta_rad: 0.0}
controller:
  pose_source: ground_truth
  kinematic: {mode: klancar, zeta: 0.9, b: 800}
  dynamic: {enabled: true, k_v: 5, k_omega: 5, delta: {source: analytic}}
payload_step: {time_s: 30, payload_kg: 4.0, x_m: 0.0, y_m: 0.0}
