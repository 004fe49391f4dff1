# A steady 20 s push at f_bar on slave 1 with a soft explicit design (weak coupling B_i). The
# proposed law and the fixed-gain baseline keep every link at its initial length (max 0.707 m,
# r = 1): the barrier of (2) stiffens near r. Linear consensus with the same stiffness at x(0)
# stretches its links to 0.94 m. (With (22) as printed, K_1 was smaller and consensus lost
# links; with the corrected K_1 it keeps them, by a margin of 0.06 m.)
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
  design: {rho: 0.0137, sigma: 0.0805, eta: 1.414, gamma: 5.436, zeta: 5.853, Gamma: 259.3,
           B: 2.454, q_fraction: 0.224}
sim:
  duration: 30.0
  timestep: 0.0005
