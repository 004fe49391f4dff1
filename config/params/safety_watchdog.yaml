# Parameters of safety_watchdog (ros2 run swarm_safety safety_watchdog --ros-args --params-file ...).
# The defaults suit motion capture at 100 Hz and a control period of 20 ms (docs/safety.md).
/**:
  ros__parameters:
    # scenario_file: on the command line (-p scenario_file:=config/scenarios/X.yaml)
    time_base: stamp              # stamp: the states' own stamps (simulation) | wall: robots
    pose_timeout: 0.05            # s without a fresh state of a slave: e-stop
    pose_frames: 3                # ... and this many newer states of the others received
    pose_startup: 1.0             # s after the first pose: others' first may take; none stale
    margin_warn: 0.1              # fraction of r: below it the operator force is scaled down
    margin_stop: 0.03             # fraction of r: below it, e-stop (a link at r: e-stop too)
    command_timeout: 0.25         # s without a command from a slave: e-stop
    plant_timeout: 0.25           # wall s without any state or link table: e-stop
    tracking_error: 1000000000.0  # m a robot may be from its reference (the design's e_max)
    # duration: the scenario's sim.duration unless given here (<= 0: never; time_base stamp)
    duration_from_start: false    # count duration from /world/start (robot plants' run clock)
    stop_on_slave_death: true     # a slave's process ended: e-stop (false: go on without it)
    check_period: 0.01            # wall s between rule checks
    status_period: 1.0            # wall s between status reports besides changes
    silent_until_inputs: false    # no status until every pose and a link table came (robots)
