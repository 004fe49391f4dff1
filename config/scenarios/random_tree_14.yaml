# The random planar 14-slave tree of the fault and delay benchmarks
# (swarm_teleop_core.generate.random_tree_scenario, seed 114): a 5 s push at f_bar, then
# 5 s released. Its delay-blind auto design loses links from 2 periods of relay delay;
# `experiment config/scenarios/random_tree_14.yaml --relay-delay 4` designs for 4 and keeps them.
name: random_tree_14
dim: 2
radius: 1.0
epsilon: 0.28
slaves:
- mass: 0.663677427825289
  position: [0.0, 0.0]
- mass: 1.2606853794082826
  position: [-0.5919604394306737, 0.22606740627689934]
- mass: 1.1382513787765554
  position: [-0.03621148080502866, -0.022756554295786414]
- mass: 1.0832435039918877
  position: [0.18684149116653614, 0.0864484185592913]
- mass: 1.5636809654659807
  position: [0.10730790848188632, 0.04275300047982118]
- mass: 1.178907074568455
  position: [0.35743000200110736, -0.09604051092895353]
- mass: 1.0146962424932204
  position: [0.09310259415935478, 0.08810124183936341]
- mass: 0.9519701392241007
  position: [-0.17234382867935366, -0.041008050543117014]
- mass: 0.8343983261500981
  position: [0.3444571219260806, -0.4611304354849671]
- mass: 0.5743999148100525
  position: [0.43955932723861885, -0.29979420868825907]
- mass: 1.2265629104099198
  position: [0.12021934660017236, -0.18343596247415916]
- mass: 1.9005525692742125
  position: [0.7627680201769018, 0.257121871338879]
- mass: 1.6507480094263467
  position: [0.6899426648431197, 0.01888690973560836]
- mass: 0.718835732780097
  position: [0.5890256527357571, -0.278454660725018]
tree:
- [1, 2]
- [1, 3]
- [3, 4]
- [4, 5]
- [1, 6]
- [1, 7]
- [4, 8]
- [4, 9]
- [7, 10]
- [9, 11]
- [7, 12]
- [5, 13]
- [9, 14]
operator:
  f_bar: 5.0
  profile:
  - until: 5.0
    force: [-3.1136070915927005, -3.912218153322185]
  - until: 10.0
    force: [0.0, 0.0]
control: {period: 0.02, design: auto}
sim: {duration: 10.0, timestep: 0.0005}
