//! Real-time scheduling of a service process: SCHED_FIFO at a chosen priority, so that the
//! pipeline's wake-ups are not queued behind other work on a small machine (BENCHMARKS.md,
//! "Real time": the iceoryx2 p99 to the plant fell from 1.27 to 0.32-0.47 ms). Set on the
//! calling thread before any other is started: threads and child processes inherit it.

use crate::ServiceError;
use flatflow_msgs::{graph, ServiceKind};
use thread_priority::{
    set_thread_priority_and_policy, thread_native_id, RealtimeThreadSchedulePolicy, ThreadPriority,
    ThreadPriorityValue, ThreadSchedulePolicy,
};

/// Lowest and highest SCHED_FIFO priority Linux accepts.
pub const PRIORITY_RANGE: std::ops::RangeInclusive<u8> = 1..=99;

/// Puts the calling thread (and what it starts from now on) under SCHED_FIFO at `priority`.
pub fn set_realtime_priority(priority: u8) -> Result<(), ServiceError> {
    let err = |reason: String| ServiceError::Priority { priority, reason };
    if !PRIORITY_RANGE.contains(&priority) {
        return Err(err(format!(
            "outside {}..={}",
            PRIORITY_RANGE.start(),
            PRIORITY_RANGE.end()
        )));
    }
    let value = ThreadPriorityValue::try_from(priority).map_err(err)?;
    let fifo = ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo);
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        fifo,
    )
    .map_err(|e| err(format!("{e:?}")))
}

/// The priority a service of `kind` takes when the flight's control path runs at `priority`:
/// the path ([`graph::on_control_path`]) takes it, the other publishers one less (equal FIFO
/// priorities never preempt each other), a service that only listens (the logger) the
/// lowest, 1, if that is below the publishers' (P of 3 or more), else none (the default
/// policy). Why: ARCHITECTURE.md, Scheduling.
pub fn priority_for(kind: ServiceKind, priority: u8) -> Option<u8> {
    let lowest = *PRIORITY_RANGE.start();
    let publishers = priority.saturating_sub(1).max(lowest);
    if graph::on_control_path(kind) {
        Some(priority)
    } else if kind.spec().produces.is_empty() {
        (publishers > lowest).then_some(lowest)
    } else {
        Some(publishers)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use thread_priority::thread_schedule_policy_param;

    /// The calling thread's SCHED_FIFO priority, None under another policy.
    fn realtime_priority() -> Option<u8> {
        let fifo = ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo);
        match thread_schedule_policy_param(thread_native_id()) {
            Ok((policy, params)) if policy == fifo => u8::try_from(params.sched_priority).ok(),
            _ => None,
        }
    }

    #[test]
    fn the_path_ranks_above_the_next_ticks_work_and_the_logger_below_all() {
        let given: Vec<_> = ServiceKind::ALL
            .into_iter()
            .map(|k| (k.name(), priority_for(k, 50)))
            .collect();
        let want = [
            ("logger", Some(1)),
            ("estimator", Some(50)),
            ("reference", Some(49)),
            ("shaper", Some(49)),
            ("controller", Some(50)),
            ("plant", Some(50)),
        ];
        assert_eq!(given, want);
        assert_eq!(
            priority_for(ServiceKind::Shaper, 1),
            Some(1),
            "never below 1"
        );
        // No rank below the reference's and the shaper's: the logger keeps the default policy.
        assert_eq!(priority_for(ServiceKind::Logger, 3), Some(1));
        assert_eq!(priority_for(ServiceKind::Logger, 2), None);
        assert_eq!(priority_for(ServiceKind::Logger, 1), None);
    }

    #[test]
    fn a_priority_is_set_on_the_calling_thread_or_refused_with_the_reason() {
        assert!(set_realtime_priority(0)
            .unwrap_err()
            .to_string()
            .contains("outside 1..=99"));
        // In a thread of its own: the test harness's threads keep their policy.
        let seen = std::thread::spawn(|| match set_realtime_priority(5) {
            Ok(()) => Ok(realtime_priority()),
            Err(e) => Err(e.to_string()),
        })
        .join()
        .unwrap();
        match seen {
            Ok(p) => assert_eq!(p, Some(5)),
            Err(e) => assert!(e.contains("CAP_SYS_NICE"), "{e}"), // not privileged here
        }
        assert_eq!(realtime_priority(), None, "the harness thread is unchanged");
    }
}
