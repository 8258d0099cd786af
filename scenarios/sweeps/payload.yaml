# Payload from 0 to the Kobuki's 5 kg limit, on the centre of the top plate.
name: payload
scenario: ../sweep_circle.yaml
tracking_duration_s: 60
identification: {signal: multisine, validation_signal: steps, duration_s: 30, starts: 2, seed: 0}
adaptation: rls
fixed: {payload_x_m: 0.0, payload_y_m: 0.0}
grid:
  payload_kg: [0, 1, 2, 3, 4, 5]
# What the sweep must show: the re-identified delta1 grows with the payload (the physics says so), and
# re-identification tracks better than the stale nominal delta for every payload.
expect:
  monotonic: {delta1_identified: {with: payload_kg, direction: increasing}}
  less_than: {b_reidentified_max_position_error_m: a_stale_max_position_error_m}
  every_variant: {fit_v_percent: {min: 95}}
