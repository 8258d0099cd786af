# The paper's Table 2 means (3.47, 4.58, 0.87, 0.25) in the inverse-dynamics law,
# on our physics. The reduced plant then uses them too, so it still converges;
# the twin, whose true delta are an order of magnitude smaller in delta1, delta2
# and above 1 in delta3, delta4, shows what a wrong model costs.
name: paper_table2_delta
duration_s: 120
trajectory: {type: circle, radius_m: 1.0, omega_rad_s: 0.1}
initial_pose: {x_m: 0.0, y_m: -0.05, theta_rad: 0.0}
controller:
  kinematic: {mode: klancar, zeta: 0.9, b: 800}
  dynamic: {enabled: true, k_v: 5, k_omega: 5, delta: {source: paper_table2}}
odometry: {wheel_radius: calibrated}
# The paper's Table 2 delta on our physics: the twin stays 20-80 mm off (measured 44 mm, the size of the
# paper's laboratory errors) and never regulates; the reduced plant with those delta diverges.
expect:
  twin:
    regulated: {equals: false}
    settled: {max_position_error_m: {min: 0.02, max: 0.08}}
  reduced: {regulated: {equals: false}}
