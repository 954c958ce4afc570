# Ground truth of the simulated vehicle, for evaluation only; no controller reads it.
# att_rad is roll, pitch, yaw. cmd_applied is the command acting on the vehicle after delay and
# saturation: zd_cmd [m/s], phi_cmd [rad], theta_cmd [rad], psid_cmd [rad/s].
flatflow_msgs/SeqStamp header
float64[3] pos_m
float64[3] vel_mps
float64[3] acc_mps2
float64[3] att_rad
float64[3] wind_mps
float64[4] cmd_applied
