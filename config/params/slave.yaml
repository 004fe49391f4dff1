# Parameters of one slave (ros2 run swarm_slave_node slave --ros-args -p slave_id:=K ...).
# Nothing here overrides the scenario (stale_after defaults to two of its control periods).
/**:
  ros__parameters:
    # use_sim_time is left false: the law's time is the stamp of the slave's own state (sim
    # time), and no timer or stamp reads the node clock, so /clock would only cost a
    # subscription and a callback per step. Setting it true is harmless.
    controller: tree_connectivity # tree_connectivity | fixed_gain | linear_consensus
    clock_mode: lockstep          # lockstep: compute per world step; realtime: on each own state
    design_file: ''               # JSON from `design --json`; empty: design from the scenario
    lockstep_wait: 1.0            # wall s to wait for the relays of a step
    # stale_after: realtime: a relay older than this (sim s) is not fresh (default 2 periods)
    hold_time: 0.5                # sim s a silent neighbour's last position is held
