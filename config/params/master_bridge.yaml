# Parameters of master_bridge (ros2 run master_bridge_node master_bridge ...).
/**:
  ros__parameters:
    use_sim_time: true
    # scenario_file: on the command line (-p scenario_file:=config/scenarios/X.yaml)
    mode: profile                 # profile | topic | twist | joy | spring
    tick_source: clock            # clock: one force per /clock tick; timer: own wall timer
    profile_from_start: false     # profile mode: t = 0 at the first tick after /world/start
    wait_for_watchdog: false      # zero force until the safety watchdog's status is heard
    input_timeout: 0.5            # wall s after which operator input is stale (f = 0)
    wrench_topic: master/wrench_input  # topic mode: WrenchStamped force (haptic device)
    twist_topic: cmd_vel          # twist mode: Twist or TwistStamped commands
    twist_type: auto              # twist mode: Twist | TwistStamped | auto (what is offered)
    velocity_gain: 5.0            # twist and joy modes: k_v [N s/m] on v_cmd - v_1 (then <= f_bar)
    velocity_feedforward: -1.0    # twist and joy modes: c [N s/m]; < 0: f_bar / the design's
                                  #   steady-state speed (design_file; 0 without one)
    design_file: ''               # twist and joy modes: design --json output, for c
    joy_topic: joy                # joy mode: sensor_msgs/Joy (the joy node)
    axis_linear:                  # joy mode, as teleop_twist_joy: axis per component (-1: none)
      x: 1
      y: 0
      z: -1
    scale_linear:                 # joy mode: m/s at full deflection
      x: 0.5
      y: 0.5
      z: 0.5
    scale_linear_turbo:           # joy mode: m/s at full deflection with the turbo button
      x: 1.0
      y: 1.0
      z: 1.0
    enable_button: 0              # joy mode: deadman button, held to move
    enable_turbo_button: -1       # joy mode: turbo button (-1: none)
    require_enable_button: true   # joy mode: nothing moves unless the deadman is held
    spring_stiffness: 10.0        # spring mode: k_s [N/m]
    spring_damping: 2.0           # spring mode: b_s [N s/m]
    handle_scale: 1.0             # spring mode: slave-workspace m per handle m
    handle_offset: [0.0, 0.0, 0.0]
