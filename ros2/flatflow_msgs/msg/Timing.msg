# Wall-clock diagnostics. These vary run to run and are excluded from determinism comparisons.
# solve_time_ns: controller compute time for this tick (the path from measurement to command is
# in /plant/realtime, real-time mode only).
flatflow_msgs/SeqStamp header
uint64 tick
uint64 solve_time_ns
