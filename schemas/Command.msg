# Command for one control tick (eq. 2), held until the next tick.
# mode: 0 nominal, 1 fallback on the shifted previous plan, 2 fallback hover.
flatflow_msgs/SeqStamp header
uint64 tick
float64 zd_cmd_mps
float64 phi_cmd_rad
float64 theta_cmd_rad
float64 psid_cmd_radps
uint8 mode
