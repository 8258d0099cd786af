# Motor degradation as with heating: a weaker magnet (torque and back-EMF
# constants down) and hotter copper (resistance up, 0.39 %/K), with a sagging battery.
name: motor_degradation
scenario: ../sweep_circle.yaml
tracking_duration_s: 60
identification: {signal: multisine, validation_signal: steps, duration_s: 30, starts: 2, seed: 0}
adaptation: rls
grid:
  torque_constant_scale: [1.0, 0.9, 0.8]
  resistance_scale: [1.0, 1.2, 1.4]
  battery_V: [14.8, 13.2]
