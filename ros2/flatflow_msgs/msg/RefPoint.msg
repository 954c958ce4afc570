# One sample of a reference in flat space: position and its derivatives up to jerk, yaw, yaw rate.
float64[3] pos_m
float64[3] vel_mps
float64[3] acc_mps2
float64[3] jerk_mps3
float64 yaw_rad
float64 yaw_rate_radps
