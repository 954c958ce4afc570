# Estimated flat state z = [x, xd, xdd, y, yd, ydd, z, zd, psi] (eq. 16), published per measurement.
# acc_mps2[2] is always 0 (eq. 18 takes zdd = 0). meas_seq: seq of the measurement it incorporates.
# published_wall_ns: real-time mode only, the wall clock (Unix ns) when the estimator published it
# (0 in lock-step, so that lock-step runs stay deterministic).
flatflow_msgs/SeqStamp header
float64[3] pos_m
float64[3] vel_mps
float64[3] acc_mps2
float64 yaw_rad
uint64 meas_seq
uint64 published_wall_ns
