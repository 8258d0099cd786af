# paper_circle with the odometry the Kobuki driver ships: the nominal 0.035 m wheel
# radius. MuJoCo's tyres roll on a radius 0.16 % smaller (sinkage), so odometry
# over-reads distance and heading by 0.16 %, and the controller, which trusts it,
# drifts off the true circle: the error against ground truth grows with distance.
name: odometry_nominal
duration_s: 120
trajectory: {type: circle, radius_m: 1.0, omega_rad_s: 0.1}
initial_pose: {x_m: 0.0, y_m: -0.05, theta_rad: 0.0}
controller:
  kinematic: {mode: klancar, zeta: 0.9, b: 800}
  dynamic: {enabled: true, k_v: 5, k_omega: 5, delta: {source: analytic}}
odometry: {wheel_radius: nominal}
# An expected failure: with the nominal 35 mm radius the odometry drifts (measured 19 mm in 120 s), so the
# twin, which the controller steers by odometry, leaves the 10 mm band for good.
expect:
  twin:
    regulated: {equals: false}
    settled: {max_position_error_m: {min: 0.01}}
  reduced: {regulated: {equals: true}}
