# Real-time mode only, one per control tick, published by the plant at the end of the tick.
# Wall-clock quantities: excluded from determinism comparisons.
# latency_ns: wall time from publishing the tick's measurement to receiving its command
# (0: no command for this tick arrived). jitter_ns: how late the tick's measurement was
# published against its schedule. command_age_ticks: ticks since the newest command applied.
# failsafe: 1 when the plant held hover because its newest command was too old.
flatflow_msgs/SeqStamp header
uint64 tick
uint64 latency_ns
int64 jitter_ns
uint32 command_age_ticks
uint8 failsafe
