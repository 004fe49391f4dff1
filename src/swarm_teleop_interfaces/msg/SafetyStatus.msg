# The swarm's e-stop (safety/status, from safety_watchdog): on every change and every
# status_period. safety/estop (std_msgs/Bool, latched) carries the stop itself; this says why.
# header.stamp: the plant's time at this report (sim time for a simulated plant, the wall
# clock for robots); header.frame_id: world.

std_msgs/Header header
bool stopped                # the e-stop is raised: operator force zero, robots commanded to stop
string rule                 # what tripped it: pose_stale, pose_non_finite, margin, link_at_r,
                            # command_silent, process_ended, tracking, plant_silent, manual;
                            # empty while running
string reason               # the same in words, naming the slaves and links concerned
uint32[] slaves             # the 1-based ids concerned (empty: the whole swarm)
float64 stopped_at          # the plant's time of the trip [s] (NaN while running)
float64 stopped_at_wall     # wall clock (system time, s since the epoch) of the trip (NaN: running)
float64 operator_scale      # factor on the operator force from the smallest margin (0: stopped)
float64 smallest_margin     # r minus the longest tree link now [m]
uint32 trips                # e-stops raised so far
uint32 resumes              # resumes granted so far
