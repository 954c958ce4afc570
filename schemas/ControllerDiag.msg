# Deterministic controller diagnostics, one per tick.
# status: 0 solved, 1 solved with reduced accuracy, 2 solve failed (fallback used),
# 3 closed form (no bound active, QP optimum taken from the linear gain), 4 PD (no QP),
# 5 previous active set verified optimal by its KKT conditions (no solver call).
flatflow_msgs/SeqStamp header
uint64 tick
uint8 status
uint32 iterations
uint32 active_bounds
uint32 fallback_count
float64 cost
float64[3] predicted_pos_m
