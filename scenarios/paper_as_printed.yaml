# The `paper` kinematic mode: eqs. (8)-(9) as printed, feedback only, no feed-forward,
# with the printed signs and the error rotated by the reference heading. On the
# paper's circle it does not track: docs/control.md explains why. Run to see it.
name: paper_as_printed
duration_s: 60
trajectory: {type: circle, radius_m: 1.0, omega_rad_s: 0.1}
initial_pose: {x_m: 0.0, y_m: -0.05, theta_rad: 0.0}
controller:
  kinematic: {mode: paper, zeta: 0.9, b: 800}
  dynamic: {enabled: true, k_v: 5, k_omega: 5, delta: {source: analytic}}
odometry: {wheel_radius: calibrated}
# An expected failure: eqs. (8)-(9) as printed push away from the reference and never regulate.
expect:
  twin: {regulated: {equals: false}}
  reduced: {regulated: {equals: false}}
