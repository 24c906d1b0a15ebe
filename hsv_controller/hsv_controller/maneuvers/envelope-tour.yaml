# A tour of the envelope that stays inside the trimmed region (hsv_sim.trim_map) and inside
# what the vehicle can reach from the design point with the paper's thrust law, whose
# alpha_trim is the start's (docs/scheduling.md, section 5): fast at the design altitude,
# fast and high, slower and high, low, slow and low, back to the design point.
# Decelerations at 1.25 m/s^2 (the engine off gives about 1.6 m/s^2), accelerations at 5.
description: 'a tour of the envelope: V to 6500 m/s, h to 40 km, V to 4500 m/s, h to 30 km, V to 3500 m/s, back to 4500 m/s and 33.5 km'
start: {V: 4500.0, h: 33500.0}
duration: 3650.0
targets:
  - {time: 20.0, V: 6500.0, V_rate: 5.0}
  - {time: 430.0, h: 40000.0, h_rate: 30.0}
  - {time: 660.0, V: 4500.0, V_rate: 1.25}
  - {time: 2270.0, h: 30000.0, h_rate: 30.0}
  - {time: 2620.0, V: 3500.0, V_rate: 1.25}
  - {time: 3430.0, V: 4500.0, V_rate: 5.0, h: 33500.0, h_rate: 30.0}
