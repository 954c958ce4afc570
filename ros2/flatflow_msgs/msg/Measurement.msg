# Noisy sensor output of the simulated vehicle (100 Hz), what an AR.Drone reports:
# position (e.g. from motion capture), velocity, and roll/pitch/yaw.
flatflow_msgs/SeqStamp header
float64[3] pos_m
float64[3] vel_mps
float64[3] att_rad
