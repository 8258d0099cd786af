# Payload from 0 to the Kobuki's 5 kg limit, on the centre of the top plate.
name: payload
scenario: ../sweep_circle.yaml
tracking_duration_s: 60
identification: {signal: multisine, validation_signal: steps, duration_s: 30, starts: 2, seed: 0}
adaptation: rls
fixed: {payload_x_m: 0.0, payload_y_m: 0.0}
grid:
  payload_kg: [0, 1, 2, 3, 4, 5]
