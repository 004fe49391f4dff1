# The world simulator's health and counters (/world/status), every monitor_every steps and at
# the last step. The counts are cumulative over the run. The same summary goes to
# /diagnostics as diagnostic_msgs/DiagnosticArray for generic diagnostics tools.
# header.stamp: sim time; header.frame_id: world.

uint8 OK = 0    # the levels of diagnostic_msgs/DiagnosticStatus
uint8 WARN = 1

std_msgs/Header header
uint8 level                 # WARN once a step was missed or late or a relay dropped, and
                            # while slaves are absent; else OK
string message              # the problems in words, or "stepping"
uint64 step                 # k
float64 sim_time            # k h [s]
uint64 missed_steps         # lockstep: steps taken without every force (step_timeout)
float64 step_wall_time      # wall time of the last step's physics and publication [s]
uint32 absent_slaves        # slaves whose force is taken as zero now
float64 latency_median_ms   # state -> force, over recent steps [ms] (NaN: none yet)
float64 latency_p99_ms
uint64 relays_dropped       # relays the fault injection dropped
float64 real_time_factor    # realtime: the pace (1: wall-clock rate); lockstep: NaN
uint64 late_steps           # realtime: steps taken later than their period
uint64 worst_lateness       # realtime: the most periods a step was late
float64 publish_median_ms   # wall time from starting a step's publication to its last state
float64 publish_p99_ms
float64 smallest_margin     # r minus the longest tree link over the run so far [m]
