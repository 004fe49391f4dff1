# Eight planar slaves on a tree whose links cross between robot computers when slaves 1-4 and
# 5-8 run on different hosts (links 2-5, 3-6 and 4-7); the host-failure and across-hosts
# tests and `experiment ... --hosts 3` use it. The operator pushes for 4 s, then lets go.
name: eight_across_hosts
dim: 2
radius: 1.0
epsilon: 0.28
slaves:
  - {mass: 1.0, position: [0.0, 0.0]}
  - {mass: 1.2, position: [0.7, 0.0]}
  - {mass: 0.8, position: [-0.7, 0.0]}
  - {mass: 1.5, position: [1.2, 0.4]}
  - {mass: 1.0, position: [1.2, -0.45]}
  - {mass: 1.1, position: [-1.3, 0.3]}
  - {mass: 0.9, position: [1.7, 0.75]}
  - {mass: 1.3, position: [1.5, -1.0]}
tree: [[1, 2], [1, 3], [2, 4], [2, 5], [3, 6], [4, 7], [5, 8]]
operator:
  f_bar: 4.0
  profile:
    - {until: 4.0, force: [4.0, 0.0]}
    - {until: 10.0, force: [0.0, 0.0]}
control:
  period: 0.02
  design: auto
sim:
  duration: 10.0
  timestep: 0.0005
