# Parameters of world_sim (ros2 run world_sim_node world_sim --ros-args --params-file ...).
# scenario_file is usually given on the command line: -p scenario_file:=config/scenarios/X.yaml
# Nothing here overrides the scenario: its period, duration and every design input come from it.
/**:
  ros__parameters:
    # scenario_file: on the command line (-p scenario_file:=config/scenarios/X.yaml)
    clock_mode: lockstep          # lockstep | realtime
    physics: mujoco               # mujoco | point_mass
    step_timeout: 2.0             # lockstep: wall s to wait for every force of a step
    startup_timeout: 60.0         # wall s to wait at step 0
    min_subscribers: 1            # subscribers per state topic before step 0
    wait_for_start_signal: false  # step 0 also waits for /world/start (the runner sets true)
    absent_after_missed: 5        # lockstep: stop waiting for a silent sender after N misses
    expect_operator: true         # lockstep: wait for the master bridge too
    force_timeout: 0.1            # realtime: forces older than this (sim s) are not applied
    silent_after: 0.5             # realtime: a slave silent this long (wall s) is absent
    max_control_force: 10000.0    # |u_i| bound where slave forces enter the world [N]
    real_time_factor: 1.0         # realtime: sim s per wall s
    on_overload: slow             # realtime, forces late: slow (lower the factor) | stop | warn
    design_compute_delay_steps: 1 # realtime: force lateness [periods] the design covers
    monitor_every: 1              # publish /world/status every M steps
    marker_every: 5               # steps between RViz marker updates
    republish_period: 0.2         # lockstep: re-send the current step while waiting
    # duration: the scenario's sim.duration unless given here (<= 0: never stop)
    exit_at_end: false
    linger: 0.5
    ack_timeout: 10.0             # wall s to wait at exit until subscribers acknowledged all
    relay_drop_probability: 0.0   # fault injection: drop each relayed pose with this probability
    relay_delay_steps: 0          # fault injection: relayed poses arrive this many periods late
    link_faults: ''               # per link "i-j:drop:delay;..." (overrides the two above)
    fault_seed: 0
