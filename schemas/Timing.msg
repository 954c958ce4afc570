# Wall-clock diagnostics. These vary run to run and are excluded from determinism comparisons.
# solve_time_ns: controller compute time for this tick; latency_ns: measurement publish to command.
flatflow_msgs/SeqStamp header
uint64 tick
uint64 solve_time_ns
uint64 latency_ns
