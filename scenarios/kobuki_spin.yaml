# The creep of the kobuki profile's wheel PID: one hypothesis for the one user report (kobuki issue 397,
# turtlebot issue 277: the angular velocity "increases particularly slowly ... It takes about several
# seconds", no numbers; the maintainer blamed the velocity smoother). An open-loop 1 rad/s spin command on
# the kobuki profile. The reference (a 1 mm circle at 1 rad/s) only serves to measure e_omega against; the
# reduced plant, the paper's first-order model with the twin's analytic delta, settles at 1/delta4 = 0.86
# rad/s instead. Open the recording's velocity plot to see the jump and the creep (docs/kobuki.md).
name: kobuki_spin
duration_s: 20
trajectory: {type: circle, radius_m: 0.001, omega_rad_s: 1.0}
controller:
  law: "twin.control.laws:HeldCommand"
  params: {v_m_s: 0.0, omega_rad_s: 1.0}
drive: {profile: kobuki}
expect:
  twin:
    # the last quarter (t > 15 s): the creep has reached 1 rad/s (measured e_omega 0.0026 rad/s)
    max_abs: {e_omega_rad_s: {max: 0.01}}
  reduced:
    # the first-order model does not creep: 1 - 1/delta4 = 0.138 rad/s short
    max_abs: {e_omega_rad_s: {min: 0.13, max: 0.15}}
