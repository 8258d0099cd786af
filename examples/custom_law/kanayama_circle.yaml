# The paper's circle with Kanayama's law (examples/custom_law/kanayama.py) in place of Klancar's, under
# the same inverse-dynamics compensation. `law` names module:class; the module is found beside this file.
name: kanayama_circle
duration_s: 60
trajectory: {type: circle, radius_m: 1.0, omega_rad_s: 0.1}
initial_pose: {x_m: 0.0, y_m: -0.05, theta_rad: 0.0}
controller:
  pose_source: ground_truth
  law: "kanayama:Kanayama"
  params: {Kx: 1.0, Ky: 20.0, Kth: 4.0}
  dynamic: {enabled: true, k_v: 5, k_omega: 5, delta: {source: analytic}}
