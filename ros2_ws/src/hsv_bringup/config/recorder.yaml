# hsv_recorder: what to record (docs/ros_interface.md topics). The bag directory is the parameter
# `output` (default bags/hsv_<date>-<time> under the working directory).
hsv_recorder:
  ros__parameters:
    use_sim_time: true
    # It records every topic of the simulator (hsv_sim.contract.interface) and the control law's setpoint
    # topics, relative names resolved in the recorder's namespace (the vehicle's, hsv up
    # --namespace). The setpoint topics are those of hsv_controller.loops.LAW (hsv up passes
    # them itself; tests/test_namespaces.py checks this list against the law).
    setpoints:
      - hsv/cmd/pitch
      - hsv/cmd/altitude
      - hsv/cmd/velocity
    max_bag_size: 0           # bytes per .mcap file before a split (0: no split)
    max_bag_duration: 0.0     # simulation s per .mcap file before a split (0: no split)
