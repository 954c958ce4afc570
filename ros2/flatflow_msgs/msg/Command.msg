# Command for one control tick (eq. 2), held until the next tick.
# mode: 0 nominal, 1 fallback on the shifted previous plan, 2 fallback hover.
# Real-time mode only (0 in lock-step): flat_published_wall_ns, the published_wall_ns of the flat
# state the command was computed from; published_wall_ns, the wall clock (Unix ns) when the
# controller published it.
flatflow_msgs/SeqStamp header
uint64 tick
float64 zd_cmd_mps
float64 phi_cmd_rad
float64 theta_cmd_rad
float64 psid_cmd_radps
uint8 mode
uint64 flat_published_wall_ns
uint64 published_wall_ns
