# Reference for one control tick: points[i] is the reference at stamp + i * dt_s, i < len.
# points[len..] are zero. shaped: 1 when a learned shaper changed it. fallback: 1 when the
# shaper fell back to the raw reference for this tick.
flatflow_msgs/SeqStamp header
uint64 tick
float64 dt_s
uint32 len
uint8 shaped
uint8 fallback
flatflow_msgs/RefPoint[128] points
