# Tyre wear: symmetric (both wheels) and asymmetric (left only), up to 4 mm of the
# 5 mm of tyre above the hub. The firmware and odometry keep assuming 35 mm.
name: wheel_wear
scenario: ../sweep_circle.yaml
tracking_duration_s: 60
identification: {signal: multisine, validation_signal: steps, duration_s: 30, starts: 2, seed: 0}
adaptation: rls
grid:
  wheel_wear_left_mm: [0, 1, 2, 4]
  wheel_wear_right_mm: [0, 2, 4]
