# hsv_recorder: what to record (docs/ros_interface.md topics). The bag directory is the parameter
# `output` (default bags/hsv_<date>-<time> under the working directory).
hsv_recorder:
  ros__parameters:
    use_sim_time: true
    # Relative names are resolved in the recorder's namespace (the vehicle's, hsv up --namespace).
    topics:
      - clock
      - hsv/state
      - hsv/trim
      - hsv/actuators
      - hsv/cmd/pitch
      - hsv/cmd/altitude
      - hsv/cmd/velocity
      - /diagnostics
      - hsv/status
    max_bag_size: 0           # bytes per .mcap file before a split (0: no split)
    max_bag_duration: 0.0     # simulation s per .mcap file before a split (0: no split)
