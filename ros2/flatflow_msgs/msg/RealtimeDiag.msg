# Real-time mode only, one per control tick, published by the plant at the end of the tick.
# Wall-clock quantities: excluded from determinism comparisons.
# measurement_wall_ns: wall clock (Unix ns) when the plant published the tick's measurement and
# clock. The four offsets from it follow the tick's command on its way, in ns: the flat state
# it was computed from published by the estimator, the command published by the controller,
# received by the plant, applied by the plant (the instant from which the vehicle flies it; our
# plant applies a command from its arrival, so applied = received). All four are 0 when no
# command of this tick was applied within the tick. Offsets taken on other machines than the
# plant's are only as good as their clocks' agreement.
# jitter_ns: how late the tick's measurement was published against its schedule.
# command_age_ticks: ticks since the newest command taken. failsafe: 1 when the plant held
# hover because its newest command was too old.
flatflow_msgs/SeqStamp header
uint64 tick
uint64 measurement_wall_ns
int64 flat_published_ns
int64 command_published_ns
int64 command_received_ns
int64 command_applied_ns
int64 jitter_ns
uint32 command_age_ticks
uint8 failsafe
