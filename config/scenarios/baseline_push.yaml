# A steady 20 s push at f_bar on slave 1 with an explicit design: the proposed law and the
# fixed-gain baseline keep every link (the barrier of (2) stiffens near r), while linear
# consensus with the same stiffness at x(0) loses links. (The pick was searched, with the
# corrected K_1 and D_i of (22), for exactly that contrast.)
name: baseline_push
dim: 2
radius: 1.0
epsilon: 0.28
slaves:
  - {mass: 1.0, position: [0.0, 0.0]}
  - {mass: 1.2, position: [0.7, 0.0]}
  - {mass: 0.8, position: [-0.7, 0.0]}
  - {mass: 1.5, position: [1.2, 0.5]}
  - {mass: 1.0, position: [1.2, -0.5]}
  - {mass: 1.1, position: [-1.3, 0.3]}
tree: [[1, 2], [1, 3], [2, 4], [2, 5], [3, 6]]
operator:
  f_bar: 5.0
  profile:
    - {until: 20.0, force: [5.0, 0.0]}
    - {until: 30.0, force: [0.0, 0.0]}
control:
  period: 0.02
  design: {rho: 0.0606, sigma: 0.0531, eta: 8.146, gamma: 4.333, zeta: 0.0864, Gamma: 276.7,
           B: 57.19, q_fraction: 0.7675}
sim:
  duration: 30.0
  timestep: 0.0005
