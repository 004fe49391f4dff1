# Parameters of master_bridge (ros2 run master_bridge_node master_bridge ...).
/**:
  ros__parameters:
    use_sim_time: true
    mode: profile                 # profile | topic | spring
    tick_source: clock            # clock: one force per /clock tick; timer: own wall timer
    input_timeout: 0.5            # wall s after which operator input is stale (f = 0)
    spring_stiffness: 10.0        # spring mode: k_s [N/m]
    spring_damping: 2.0           # spring mode: b_s [N s/m]
    handle_scale: 1.0             # spring mode: slave-workspace m per handle m
    handle_offset: [0.0, 0.0, 0.0]
