# Lockstep fault injection (/slave_K/relay_drops): the network dropped the relay of one
# neighbour's position to slave K for one step, so slave K computes that step without it
# instead of waiting for it. Realtime runs send none (the slave never waits for a relay).
# header.stamp: the step whose relay was dropped; header.frame_id: world.

std_msgs/Header header
uint32 sender               # whose position was not relayed, 1-based
uint32 receiver             # K, 1-based
