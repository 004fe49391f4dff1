# The communication tree's links (/world/links), every step: one entry per link, in the
# scenario's edge order, the same index in every array.
# header.stamp: sim time; header.frame_id: world.

std_msgs/Header header
float64 radius              # the communication radius r [m]
uint32[] slave_i            # one end of each link, 1-based id
uint32[] slave_j            # the other end, 1-based id
float64[] length            # |x_i - x_j| [m]
float64[] rate              # d|x_i - x_j|/dt [m/s]
float64[] margin            # r - |x_i - x_j| [m]: 0 when the link is at r, negative beyond
