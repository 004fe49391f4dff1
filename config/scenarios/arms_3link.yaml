name: arms_3link
description: >
  Four horizontal 3-link arms (planar_arm, joint space, n = 3). x = joint angles [rad]; f is a
  joint torque on arm 1 [N m]. A 5 s push at f_bar, then release.
dim: 3
radius: 0.6
epsilon: 0.15
slaves:
  - {model: planar_arm, position: [0.0, 0.3, -0.2],
     links: [{mass: 1.0, length: 0.4, armature: 0.1}, {mass: 0.7, length: 0.35, armature: 0.05},
             {mass: 0.4, length: 0.25, armature: 0.02}]}
  - {model: planar_arm, position: [0.15, 0.2, -0.1],
     links: [{mass: 1.0, length: 0.4, armature: 0.1}, {mass: 0.7, length: 0.35, armature: 0.05},
             {mass: 0.4, length: 0.25, armature: 0.02}]}
  - {model: planar_arm, position: [-0.1, 0.4, -0.25],
     links: [{mass: 1.2, length: 0.45, armature: 0.1}, {mass: 0.6, length: 0.3, armature: 0.05},
             {mass: 0.3, length: 0.2, armature: 0.02}]}
  - {model: planar_arm, position: [0.25, 0.1, 0.0],
     links: [{mass: 1.2, length: 0.45, armature: 0.1}, {mass: 0.6, length: 0.3, armature: 0.05},
             {mass: 0.3, length: 0.2, armature: 0.02}]}
tree: [[1, 2], [1, 3], [2, 4]]
operator:
  f_bar: 1.0
  profile:
    - {until: 5.0, force: [0.8, 0.0, 0.6]}
    - {until: 10.0, force: [0.0, 0.0, 0.0]}
control:
  period: 0.01
  design: auto
sim:
  duration: 10.0
  timestep: 0.002
