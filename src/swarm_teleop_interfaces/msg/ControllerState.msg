# One step of a slave's controller (/slave_K/controller_state), every monitor_every steps.
# header.stamp: the sim time t of the own state this step answers; header.frame_id: slave_K.

uint8 NEIGHBOUR_FRESH = 0  # the neighbour's relay of this step (realtime: a recent one) came
uint8 NEIGHBOUR_HELD = 1   # silent: its last position is held for hold_time
uint8 NEIGHBOUR_LOST = 2   # silent for longer, or held r or more away: left out of the law

std_msgs/Header header
uint32 slave_id             # K, 1-based
float64 gain                # the adaptive coupling gain K_i(t) of eq. (22)
float64 s_norm              # |s_i|
float64 theta_norm          # |theta_i|
float64[] force             # the control force u_i [N], one value per axis (2 or 3)
uint32[] neighbours         # the initial-tree neighbours' ids J, 1-based
float64[] neighbour_distance  # per neighbour: distance to its held position [m], NaN once lost
uint8[] neighbour_status    # per neighbour: NEIGHBOUR_FRESH, NEIGHBOUR_HELD or NEIGHBOUR_LOST
