# Parameters of swarm_network, the network of a robot plant (relays within r, links, status,
# run clock): install/world_sim_node/lib/world_sim_node/swarm_network --ros-args --params-file ...
# (docs/robots.md). The runner sets scenario_file, duration and the start signal itself.
/**:
  ros__parameters:
    # scenario_file: on the command line (-p scenario_file:=config/scenarios/X.yaml)
    clock_epoch_ns: 0             # system time [ns] that is t = 0 of the run (0: now)
    duration: 0.0                 # run time [s] to end after (0: never)
    exit_at_end: false            # exit after duration
    wait_for_start_signal: false  # count the duration from /world/start (the recorder's)
    silent_after: 0.5             # wall s without a state after which a slave is absent
    monitor_every: 1              # periods between /world/status messages
    marker_every: 5               # periods between /world/markers updates
    relay_drop_probability: 0.0   # fault injection: probability a relayed state is dropped
    relay_delay_steps: 0          # fault injection: relays this many states late
    link_faults: ''               # per link "i-j:drop:delay;..." (1-based ids)
    fault_seed: 0                 # seed of the injected drops
