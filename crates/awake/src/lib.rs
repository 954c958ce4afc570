//! Keeps the CPUs out of idle around the moments a caller expects work at. On a virtual
//! machine without a cpuidle driver an idle vCPU halts, and waking it takes the host's
//! scheduler (ARCHITECTURE.md, "Idle CPUs in a virtual machine"): a hop from one process to
//! another then waits milliseconds. `scripts/keep_awake` keeps every CPU busy all the time,
//! which on a host that caps a VM's CPU time stops the whole VM for a period; this keeps them
//! busy only from `lead` before each expected moment until the caller says the work is done
//! (or `cap` after the moment), one thread per CPU under SCHED_IDLE, so any other thread that
//! wakes takes the CPU at once.
#![deny(missing_docs)]

use nix::sched::{sched_getaffinity, sched_setaffinity, CpuSet};
use nix::unistd::{gettid, Pid};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Arc, Condvar, Mutex, TryLockError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use thread_priority::{
    set_thread_priority_and_policy, thread_native_id, thread_schedule_policy,
    NormalThreadSchedulePolicy, ThreadPriority, ThreadSchedulePolicy,
};

/// Why the spinners could not start.
#[derive(Debug, thiserror::Error)]
pub enum AwakeError {
    /// The options make no sense.
    #[error("keep-awake: {0}")]
    Options(String),
    /// The CPUs this process may run on could not be read or taken.
    #[error("keep-awake: CPU affinity: {0}")]
    Affinity(nix::Error),
    /// A spinner could not lower itself to SCHED_IDLE (it must not spin above anything).
    #[error("keep-awake: SCHED_IDLE refused: {0}")]
    Policy(String),
    /// A spinner thread could not be started.
    #[error("keep-awake: thread: {0}")]
    Thread(std::io::Error),
}

/// When to spin around an expected moment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AwakeOptions {
    /// How long before the moment the CPUs are kept awake (covers a halted CPU's wake-up).
    pub lead: Duration,
    /// How long after the moment at most, if the caller never says the work is done.
    pub cap: Duration,
}

/// What the spinners did, summed over CPUs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct AwakeStats {
    /// CPUs with a spinner.
    pub cpus: usize,
    /// Moments announced ([`Awake::expect`]).
    pub moments: u64,
    /// Moments not passed on because a spinner held the lock just then (the caller never
    /// waits for one).
    pub skipped: u64,
    /// Times a spinner reached a moment only after its window had closed.
    pub late: u64,
    /// Spins (one per CPU and moment a spinner reached in time).
    pub spins: u64,
    /// Spins ended by [`Awake::done`] rather than by the cap.
    pub ended_done: u64,
    /// CPU time spent spinning, ns.
    pub spun_ns: u64,
}

/// One announced moment.
#[derive(Debug, Clone, Copy)]
struct Window {
    id: u64,
    from: Instant,
    until: Instant,
}

#[derive(Debug, Default)]
struct Shared {
    window: Mutex<Option<Window>>,
    changed: Condvar,
    /// The newest moment whose work is done.
    done: AtomicU64,
    stop: AtomicBool,
    late: AtomicU64,
    spins: AtomicU64,
    ended_done: AtomicU64,
    spun_ns: AtomicU64,
}

/// Spinner threads, one per CPU this process may use; stopped when dropped.
#[derive(Debug)]
pub struct Awake {
    opts: AwakeOptions,
    shared: Arc<Shared>,
    threads: Vec<JoinHandle<()>>,
    /// Kernel thread ids of the spinners, in CPU order.
    tids: Vec<i32>,
    moments: u64,
    skipped: u64,
}

impl Awake {
    /// Starts one SCHED_IDLE spinner pinned to each CPU this process may run on; fails if any
    /// cannot be pinned or lowered (none is left running then).
    pub fn start(opts: AwakeOptions) -> Result<Self, AwakeError> {
        if opts.lead.is_zero() && opts.cap.is_zero() {
            return Err(AwakeError::Options("lead and cap are both zero".into()));
        }
        let allowed = sched_getaffinity(Pid::from_raw(0)).map_err(AwakeError::Affinity)?;
        let cpus: Vec<usize> = (0..CpuSet::count())
            .filter(|&c| allowed.is_set(c).unwrap_or(false))
            .collect();
        let mut awake = Self {
            opts,
            shared: Arc::default(),
            threads: Vec::new(),
            tids: Vec::new(),
            moments: 0,
            skipped: 0,
        };
        for cpu in cpus {
            let (ready_tx, ready_rx) = mpsc::channel();
            let shared = awake.shared.clone();
            let thread = std::thread::Builder::new()
                .name(format!("awake-{cpu}"))
                .spawn(move || spinner(cpu, &shared, ready_tx))
                .map_err(AwakeError::Thread)?;
            awake.threads.push(thread);
            // Dropped sender without a word: the thread died before it said.
            let ready = ready_rx
                .recv()
                .unwrap_or_else(|_| Err(AwakeError::Policy("spinner exited".into())));
            awake.tids.push(ready?); // on error `awake` drops, stopping those started
        }
        Ok(awake)
    }

    /// CPUs with a spinner.
    pub fn cpus(&self) -> usize {
        self.threads.len()
    }

    /// Kernel thread ids of the spinners (to find them in /proc).
    pub fn thread_ids(&self) -> &[i32] {
        &self.tids
    }

    /// Work is expected at `at`: keep every CPU awake from `lead` before it until [`done`]
    /// is called for this moment or `cap` after it. A spinner still waiting takes the newest
    /// moment; one already sleeping toward an earlier one serves that first. Never blocks:
    /// the caller may be real-time and the spinners are not, so if one holds the lock just
    /// then, the moment is skipped (counted) rather than waited for.
    ///
    /// [`done`]: Awake::done
    pub fn expect(&mut self, at: Instant) -> u64 {
        self.moments += 1;
        let w = Window {
            id: self.moments,
            from: at.checked_sub(self.opts.lead).unwrap_or(at),
            until: at + self.opts.cap,
        };
        match self.shared.window.try_lock() {
            Ok(mut slot) => *slot = Some(w),
            Err(TryLockError::Poisoned(e)) => *e.into_inner() = Some(w),
            Err(TryLockError::WouldBlock) => {
                self.skipped += 1;
                return w.id;
            }
        }
        self.shared.changed.notify_all();
        w.id
    }

    /// The work of moment `id` (from [`Awake::expect`]) is done: stop spinning for it.
    pub fn done(&self, id: u64) {
        self.shared.done.fetch_max(id, Ordering::SeqCst);
    }

    /// What the spinners did so far.
    pub fn stats(&self) -> AwakeStats {
        let s = &self.shared;
        AwakeStats {
            cpus: self.threads.len(),
            moments: self.moments,
            skipped: self.skipped,
            late: s.late.load(Ordering::Relaxed),
            spins: s.spins.load(Ordering::Relaxed),
            ended_done: s.ended_done.load(Ordering::Relaxed),
            spun_ns: s.spun_ns.load(Ordering::Relaxed),
        }
    }
}

impl Drop for Awake {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        // Under the lock: a spinner between its check and its wait cannot miss the wake-up.
        let guard = lock(&self.shared.window);
        self.shared.changed.notify_all();
        drop(guard);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// A poisoned lock only means a spinner panicked; the window is still usable.
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// Pins the calling thread to `cpu` and lowers it to SCHED_IDLE.
fn settle(cpu: usize) -> Result<(), AwakeError> {
    let mut set = CpuSet::new();
    set.set(cpu).map_err(AwakeError::Affinity)?;
    sched_setaffinity(Pid::from_raw(0), &set).map_err(AwakeError::Affinity)?;
    let idle = ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Idle);
    match set_thread_priority_and_policy(thread_native_id(), ThreadPriority::Min, idle) {
        Ok(()) => Ok(()),
        // thread-priority sets nice 0 after the policy, which a niced unprivileged process
        // may not; the kernel ignores nice under SCHED_IDLE, so the policy is what counts.
        Err(_) if thread_schedule_policy().is_ok_and(|p| p == idle) => Ok(()),
        Err(e) => Err(AwakeError::Policy(format!("{e:?}"))),
    }
}

/// One CPU's spinner: waits for a moment, sleeps until its lead, spins until it is done or
/// capped, then waits for the next one.
fn spinner(cpu: usize, shared: &Shared, ready: mpsc::Sender<Result<i32, AwakeError>>) {
    let settled = settle(cpu).map(|()| gettid().as_raw());
    let ok = settled.is_ok();
    let _ = ready.send(settled);
    if !ok {
        return; // never spin at the inherited (perhaps real-time) policy
    }
    let mut seen = 0;
    while let Some(w) = next_window(shared, seen) {
        seen = w.id;
        let now = Instant::now();
        if now >= w.until {
            shared.late.fetch_add(1, Ordering::Relaxed); // nothing left to cover
            continue;
        }
        if w.from > now {
            std::thread::sleep(w.from - now);
        }
        let began = Instant::now();
        let mut by_done = false;
        while Instant::now() < w.until && !shared.stop.load(Ordering::Relaxed) {
            if shared.done.load(Ordering::Relaxed) >= w.id {
                by_done = true;
                break;
            }
            std::hint::spin_loop();
        }
        shared.spins.fetch_add(1, Ordering::Relaxed);
        shared
            .ended_done
            .fetch_add(u64::from(by_done), Ordering::Relaxed);
        let spun = began.elapsed().as_nanos() as u64;
        shared.spun_ns.fetch_add(spun, Ordering::Relaxed);
    }
}

/// The newest window after `seen`, waiting for one; `None` once stopped.
fn next_window(shared: &Shared, seen: u64) -> Option<Window> {
    let mut guard = lock(&shared.window);
    loop {
        if shared.stop.load(Ordering::SeqCst) {
            return None;
        }
        if let Some(w) = guard.filter(|w| w.id > seen) {
            return Some(w);
        }
        guard = shared
            .changed
            .wait(guard)
            .unwrap_or_else(|e| e.into_inner());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);
    /// SCHED_IDLE as /proc gives it (field 41 of a thread's stat).
    const SCHED_IDLE: u32 = 5;

    fn opts(lead_ms: u32, cap_ms: u32) -> AwakeOptions {
        AwakeOptions {
            lead: lead_ms * MS,
            cap: cap_ms * MS,
        }
    }

    /// The scheduling policy of thread `tid` of this process (field 41 of its stat).
    fn policy_of(tid: &str) -> u32 {
        let stat = std::fs::read_to_string(format!("/proc/self/task/{tid}/stat")).unwrap();
        let after = &stat[stat.rfind(')').unwrap() + 2..];
        after.split(' ').nth(38).unwrap().parse().unwrap()
    }

    /// The CPUs thread `tid` may run on, as /proc gives them ("0-1", "1").
    fn cpus_of(tid: i32) -> String {
        let status = std::fs::read_to_string(format!("/proc/self/task/{tid}/status")).unwrap();
        let line = status.lines().find(|l| l.starts_with("Cpus_allowed_list:"));
        line.unwrap().split_whitespace().nth(1).unwrap().to_string()
    }

    #[test]
    fn a_spinner_per_cpu_pinned_and_under_sched_idle() {
        let awake = Awake::start(opts(1, 1)).unwrap();
        let allowed = sched_getaffinity(Pid::from_raw(0)).unwrap();
        let cpus: Vec<String> = (0..CpuSet::count())
            .filter(|&c| allowed.is_set(c).unwrap())
            .map(|c| c.to_string())
            .collect();
        assert_eq!(awake.cpus(), cpus.len());
        let pinned: Vec<String> = awake.thread_ids().iter().map(|&t| cpus_of(t)).collect();
        assert_eq!(pinned, cpus, "one spinner on each CPU");
        for &tid in awake.thread_ids() {
            assert_eq!(policy_of(&tid.to_string()), SCHED_IDLE, "thread {tid}");
        }
    }

    /// The stats once every spinner has met the moment (spun, or reached it too late),
    /// looking for up to 5 s: a SCHED_IDLE thread may wait long beside busy tests.
    fn settled(awake: &Awake) -> AwakeStats {
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            let s = awake.stats();
            if s.spins + s.late >= s.cpus as u64 || Instant::now() > deadline {
                return s;
            }
            std::thread::sleep(MS);
        }
    }

    #[test]
    fn spins_from_the_lead_until_done() {
        let mut awake = Awake::start(opts(50, 2000)).unwrap();
        let id = awake.expect(Instant::now() + 100 * MS);
        std::thread::sleep(200 * MS);
        awake.done(id);
        let s = settled(&awake);
        assert_eq!((s.moments, s.skipped), (1, 0), "{s:?}");
        assert_eq!(
            s.spins + s.late,
            s.cpus as u64,
            "every spinner met the moment: {s:?}"
        );
        assert!(s.spins >= 1, "{s:?}");
        // Ended by the done flag, about 150 ms after the lead began, not by the 2 s cap.
        assert_eq!(s.ended_done, s.spins, "{s:?}");
        let per_spin = Duration::from_nanos(s.spun_ns / s.spins);
        assert!(per_spin < 1900 * MS, "{per_spin:?}");
    }

    #[test]
    fn without_done_the_cap_ends_the_spin() {
        let mut awake = Awake::start(opts(0, 50)).unwrap();
        awake.expect(Instant::now() + 20 * MS);
        let s = settled(&awake);
        // Nobody says done: each spin ends at the cap (or never began, too late).
        assert_eq!(s.spins + s.late, s.cpus as u64, "every spin ended: {s:?}");
    }

    #[test]
    fn a_moment_already_over_is_met_late_and_not_spun() {
        let mut awake = Awake::start(opts(1, 1)).unwrap();
        awake.expect(Instant::now() - 50 * MS);
        let s = settled(&awake);
        assert_eq!((s.spins, s.late), (0, s.cpus as u64), "{s:?}");
        drop(awake); // stops and joins every spinner
    }

    #[test]
    fn zero_lead_and_cap_is_refused() {
        let e = Awake::start(opts(0, 0)).unwrap_err();
        assert!(e.to_string().contains("both zero"), "{e}");
    }
}
