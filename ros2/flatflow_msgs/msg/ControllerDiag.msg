# Deterministic controller diagnostics, one per tick.
# status: 0 solved, 1 solved with reduced accuracy, 2 solve failed (fallback used),
# 3 closed form (no bound active, QP optimum = the unconstrained LQ optimum), 4 PD (no QP),
# 5 previous active set verified optimal by its KKT conditions (no solver call).
# failure, why this tick fell back (status 2): 0 none, 1 unusable input (non-finite flat state
# or a window shorter than the horizon), 2 Clarabel refused the data update, 3 Clarabel
# stopped without a solution (solver_status says how), 4 the solution was not finite.
# failure_axis: 0 none, 1 x, 2 y, 3 z, 4 yaw. solver_status (failure 3): Clarabel's
# SolverStatus: 0 Unsolved, 1 Solved, 2 PrimalInfeasible, 3 DualInfeasible, 4 AlmostSolved,
# 5 AlmostPrimalInfeasible, 6 AlmostDualInfeasible, 7 MaxIterations, 8 MaxTime,
# 9 NumericalError, 10 InsufficientProgress, 11 CallbackTerminated; 0 otherwise.
flatflow_msgs/SeqStamp header
uint64 tick
uint8 status
uint32 iterations
uint32 active_bounds
uint32 fallback_count
float64 cost
float64[3] predicted_pos_m
uint8 failure
uint8 failure_axis
uint8 solver_status
