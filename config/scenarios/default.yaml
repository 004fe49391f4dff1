# The default scenario of the project: six planar point-mass slaves on a tree, pushed by the
# operator through slave 1 for 10 s, then released.
name: default_six_planar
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
    - {until: 10.0, force: [5.0, 0.0]}
    - {until: 30.0, force: [0.0, 0.0]}
control:
  period: 0.02
  design: auto
sim:
  duration: 30.0
  timestep: 0.0005
