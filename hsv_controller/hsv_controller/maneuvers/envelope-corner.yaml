# Into the slow, high corner of the envelope, where the paper's fixed gains leave stability
# (docs/scheduling.md): decelerate to 3000 m/s and climb to 39 km, both ending at t = 1220 s.
# With the engine off the vehicle decelerates by only about 1.6 m/s^2 here, so the speed is
# commanded down at 1.25 m/s^2, leaving the velocity loop throttle to regulate with.
# Flown on the linear thrust law, CT = 0.02576 beta: the paper's law with alpha_trim the local
# trim's (the trims, and so the schedule's designs, are the paper's; docs/scheduling.md,
# section 5). The paper's law keeps the start's alpha_trim and cannot reach the corner.
description: 'into the slow, high corner: V 4500 -> 3000 m/s at 1.25 m/s^2 from t = 20 s, h 33.5 -> 39 km at 5 m/s from t = 120 s'
start: {V: 4500.0, h: 33500.0}
duration: 1300.0
thrust: linear
targets:
  - {time: 20.0, V: 3000.0, V_rate: 1.25}
  - {time: 120.0, h: 39000.0, h_rate: 5.0}
