# Parameters of one slave (ros2 run swarm_slave_node slave --ros-args -p slave_id:=K ...).
# Nothing here overrides the scenario.
/**:
  ros__parameters:
    # use_sim_time is left false: the law's time is the stamp of the slave's own state (sim
    # time), and no timer or stamp reads the node clock, so /clock would only cost a
    # subscription and a callback per step. Setting it true is harmless.
    # slave_id: per slave, on the command line (-p slave_id:=K, 1-based; 1 is informed)
    # scenario_file: on the command line (-p scenario_file:=config/scenarios/X.yaml)
    controller: tree_connectivity # tree_connectivity | fixed_gain | linear_consensus
    clock_mode: lockstep          # lockstep: compute per world step; realtime: on each own state
    design_file: ''               # JSON from `design --json`; empty: design from the scenario
    lockstep_wait: 1.0            # wall s to wait for the relays of a step
    # stale_after: realtime: a relay older than this (sim s) is not fresh (default: 2 periods)
    # relay_wait: realtime: wall s to wait for a step's relays (default: a quarter period)
    monitor_every: 1              # publish the controller state every M steps
    min_force_subscribers: 0      # matched cmd_force readers to wait for before step 1
    min_state_subscribers: 0      # matched controller_state readers to wait for
    startup_wait: 1.0             # wall s from the first own state to wait for them at most
    hold_time: 0.5                # sim s a silent neighbour's last position is held
