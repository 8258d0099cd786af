# A Monte-Carlo of the paper's circle over the plausible range of payload, tyre wear and tyre friction: 1000
# variants, each re-identified and tracked three ways. `twin sweep` runs it as batches (`--backend auto`, the default,
# picks the batch for this many variants); bench/bench_batch.py times that against the process pool (`--backend
# local`).
name: monte_carlo
scenario: ../sweep_circle.yaml
tracking_duration_s: 60
identification: {signal: multisine, validation_signal: steps, duration_s: 30, starts: 2, seed: 0}
adaptation: rls
random:
  samples: 1000
  seed: 0
  ranges:
    payload_kg: [0.0, 5.0]
    wheel_wear_left_mm: [0.0, 3.0]
    wheel_wear_right_mm: [0.0, 3.0]
    tyre_friction: [0.6, 1.2]
