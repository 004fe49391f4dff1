name: arms_2link
description: >
  Six horizontal 2-link arms (planar_arm, joint space). x = joint angles [rad]; radius and
  epsilon bound how far neighbouring arms' configurations may disagree; f is a joint torque
  on arm 1 [N m]. A 6 s push at f_bar, then release.
dim: 2
radius: 0.6
epsilon: 0.15
slaves:
  - {model: planar_arm, position: [0.0, 0.3],
     links: [{mass: 1.0, length: 0.5, armature: 0.1}, {mass: 0.8, length: 0.4, armature: 0.1}]}
  - {model: planar_arm, position: [0.15, 0.2],
     links: [{mass: 1.0, length: 0.5, armature: 0.1}, {mass: 0.8, length: 0.4, armature: 0.1}]}
  - {model: planar_arm, position: [-0.1, 0.45],
     links: [{mass: 1.2, length: 0.45, armature: 0.05}, {mass: 0.6, length: 0.35}]}
  - {model: planar_arm, position: [0.3, 0.1],
     links: [{mass: 1.2, length: 0.45, armature: 0.05}, {mass: 0.6, length: 0.35}]}
  - {model: planar_arm, position: [0.05, 0.0],
     links: [{mass: 0.8, length: 0.6, armature: 0.1}, {mass: 0.5, length: 0.5, armature: 0.02}]}
  - {model: planar_arm, position: [-0.2, 0.25],
     links: [{mass: 0.8, length: 0.6, armature: 0.1}, {mass: 0.5, length: 0.5, armature: 0.02}]}
tree: [[1, 2], [1, 3], [2, 4], [2, 5], [3, 6]]
operator:
  f_bar: 1.0
  profile:
    - {until: 6.0, force: [1.0, 0.0]}
    - {until: 12.0, force: [0.0, 0.0]}
control:
  period: 0.01
  design: auto
sim:
  duration: 12.0
  timestep: 0.002
