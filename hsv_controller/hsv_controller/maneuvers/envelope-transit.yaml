# Across the envelope from the paper's design point: accelerate by 1000 m/s at constant
# altitude, then climb by 3 km (docs/scenarios.md). Absolute targets, SI.
description: 'across the envelope: V 4500 -> 5500 m/s at 5 m/s^2 from t = 20 s (h constant), then h 33.5 -> 36.5 km at 20 m/s from t = 220 s'
start: {V: 4500.0, h: 33500.0}
duration: 400.0
targets:
  - {time: 20.0, V: 5500.0, V_rate: 5.0}
  - {time: 220.0, h: 36500.0, h_rate: 20.0}
