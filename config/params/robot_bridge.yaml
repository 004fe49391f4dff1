# Parameters of robot_bridge, one robot as slave K (pose in, state out, force in, command
# out): install/robot_bridge/lib/robot_bridge/robot_bridge --slaves 1-4 --ros-args
# --params-file ... (docs/robots.md).
/**:
  ros__parameters:
    # scenario_file: on the command line (-p scenario_file:=config/scenarios/X.yaml)
    # slave_id: set per node by --slaves (or -p slave_id:=K for one robot)
    robots_file: ''               # robots YAML (bodies, topics, model, limits); '': emulated
    clock_epoch_ns: 0             # system time [ns] that is t = 0 of the run (0: now)
    stale_after: 0.2              # wall s without a pose after which the robot stops
    force_timeout: 0.2            # wall s after which the slave's force is too old to apply
    wait_for_watchdog: false      # stop command until the safety watchdog's status is heard
    stale_frames: 3               # frames it may miss that another robot got: stop + e-stop
    raise_estop: false            # the e-stop on safety/trip when its frames are lost (watchdog)
    velocity_filter_tau: 0.05     # s, time constant of the velocity estimate
    command_period: 0.02          # s between states and commands (default: the scenario's h)
