# Four differential-drive robots (TurtleBot3 Burger limits: v_max 0.22 m/s, w_max 2.84 rad/s)
# controlled at their look-ahead points d = 0.05 m ahead of the wheel axle. The law and the
# design see point masses at the look-ahead points with the radius r - 2d = 0.9 m, so the body
# centres stay within r = 1 m (docs/robots.md).
name: unicycles_four
dim: 2
radius: 1.0
epsilon: 0.28
slaves:
  - {model: unicycle, mass: 1.0, lookahead: 0.05, heading: 0.0, v_max: 0.22, w_max: 2.84, position: [0.0, 0.0]}
  - {model: unicycle, mass: 1.0, lookahead: 0.05, heading: 0.0, v_max: 0.22, w_max: 2.84, position: [0.45, 0.0]}
  - {model: unicycle, mass: 1.0, lookahead: 0.05, heading: 0.0, v_max: 0.22, w_max: 2.84, position: [-0.45, 0.0]}
  - {model: unicycle, mass: 1.0, lookahead: 0.05, heading: 0.0, v_max: 0.22, w_max: 2.84, position: [0.45, 0.4]}
tree: [[1, 2], [1, 3], [2, 4]]
operator:
  f_bar: 1.0
  profile:
    - {until: 10.0, force: [1.0, 0.0]}
    - {until: 20.0, force: [0.0, 0.0]}
control:
  period: 0.02
  design: auto
sim:
  duration: 20.0
  timestep: 0.0005
