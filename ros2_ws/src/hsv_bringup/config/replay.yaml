# hsv_replay: how a bag is replayed; the bag itself is given at start (-p bag:=DIR). The
# replay publishes /clock from the bag, so it runs on wall time itself (no use_sim_time).
hsv_replay:
  ros__parameters:
    rate: 1.0                 # recorded simulation seconds per wall second
    start: 0.0                # s of simulation time skipped at the start of the bag
    loop: false
    setpoints_only: false     # true: only the setpoints, on the live /clock of a plant
