# hsv_plant: flight condition and simulation (docs/model.md,
# docs/ros_interface.md "Modes of time"). SI units and radians. The one copy of this configuration: docker/compose.yaml,
# launch/hsv.launch.py and `hsv up` all load this file (hsv_bringup.ros.config_files).
hsv_plant:
  ros__parameters:
    # Level trim at the paper's flight condition.
    velocity: 4500.0          # V0, m/s
    altitude: 33500.0         # h0, m
    variant: paper            # 'paper' (the paper's model) or 'wang-stengel' (full model)
    # Time: 'lockstep' (wait for the command answering each state; reproducible, as fast as
    # the machine allows) or 'realtime' (wall timer at real_time_factor, zero-order hold).
    time_mode: lockstep
    real_time_factor: 1.0
    # Lockstep only: never faster than this many times real time (0: as fast as the machine
    # allows; `hsv up --record` records a run whole at full speed, the recorder in the plant's
    # process).
    max_real_time_factor: 0.0
    control_period: 0.01      # s between published states; equal to the controller's
    integration_step: 0.01    # RK4 step, s (at most control_period)
    duration: 0.0             # stop advancing at this simulation time, s (0: never)
    # Uncertainty: multipliers on CL and CD (1: nominal; the paper's robustness case uses
    # 0.5 and 1.5). The plant also has ct_scale, cm_alpha_scale, ... (see `ros2 param list`).
    cl_scale: 1.0
    cd_scale: 1.0
