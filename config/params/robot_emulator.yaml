# Parameters of robot_emulator: differential-drive robots on the wall clock (TwistStamped on
# each cmd_vel, diff_drive_controller behaviour) seen by an emulated motion capture
# (PoseStamped per body, best effort): install/robot_emulator/lib/robot_emulator/
# robot_emulator --ros-args --params-file ... (docs/robots.md).
/**:
  ros__parameters:
    # scenario_file: on the command line (-p scenario_file:=config/scenarios/X.yaml)
    clock_epoch_ns: 0             # system time [ns] that is t = 0 of the run (0: now)
    seed: 0                       # seed of the noise and the dropouts
    mocap_rate: 100.0             # motion-capture frames per second
    mocap_latency: 0.02           # s from a robot's pose to its publication
    mocap_noise_position: 0.001   # m, standard deviation
    mocap_noise_heading: 0.005    # rad, standard deviation
    mocap_dropout: 0.02           # probability that a body is missing from a frame
    cmd_timeout: 0.5              # s without a command after which a robot stops
    wheel_radius: 0.033           # m
    wheel_separation: 0.16        # m
    # wheel_speed_max: the scenario's v_max / wheel_radius unless given [rad/s]
    wheel_accel_max: 40.0         # rad/s^2
    time_constant: 0.05           # s, first-order wheel response
    physics_substeps: 4           # physics steps per frame
    faults: ''                    # "K:dropout|frozen|nan|stuck_wheel:start:duration;..."
