# Override: the compose flight in real time with the control path under SCHED_FIFO, as on a
# real vehicle. Run it with `scripts/compose_realtime up` (it gives Docker's cgroup a
# real-time budget where the kernel needs one, then runs
# `docker compose -f compose.yaml -f compose.realtime.yaml up`); docs/guide.md "Real time in
# containers", ARCHITECTURE.md "Scheduling".
#
# Every service container of the flight (not the live viewer) gets FLATFLOW_RT_PRIORITY (default 50) and ranks itself from it as
# `flatflow service --rt-priority` does (plant, estimator, controller P; reference, shaper
# P - 1; the logger 1, or the default policy if P < 3); the router, which forwards every hop of the path
# over zenoh, takes P. What a container needs for that:
#   cap_add SYS_NICE   sched_setscheduler(SCHED_FIFO) in a container that is not privileged;
#   cpu_rt_runtime     on kernels with RT group scheduling (cgroup v1, as Docker's default
#                      cgroupfs driver sets it up) a cgroup without a real-time budget may run
#                      no SCHED_FIFO task at all; FLATFLOW_CPU_RT_RUNTIME µs per second each
#                      (0, the default, asks for none: right where there is no RT group
#                      scheduling). scripts/compose_realtime sets it, and Docker's own budget.
# The budget also bounds a runaway: a container past it is throttled until the next second.
x-realtime: &realtime
  cap_add: [SYS_NICE]
  cpu_rt_runtime: ${FLATFLOW_CPU_RT_RUNTIME:-0}us
  environment:
    FLATFLOW_REALTIME: "true"
    FLATFLOW_RT_PRIORITY: ${FLATFLOW_RT_PRIORITY:-50}

services:
  router: *realtime
  estimator: *realtime
  reference: *realtime
  shaper: *realtime
  controller: *realtime
  plant: *realtime
  # The logger listens only: rank 1, below every publisher, above the default policy.
  logger: *realtime
