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
use std::sync::{mpsc, Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use thread_priority::{
    set_thread_priority_and_policy, thread_native_id, NormalThreadSchedulePolicy, ThreadPriority,
    ThreadSchedulePolicy,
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
    /// is called for this moment or `cap` after it. Replaces a moment not yet reached.
    ///
    /// [`done`]: Awake::done
    pub fn expect(&mut self, at: Instant) -> u64 {
        self.moments += 1;
        let w = Window {
            id: self.moments,
            from: at.checked_sub(self.opts.lead).unwrap_or(at),
            until: at + self.opts.cap,
        };
        *lock(&self.shared.window) = Some(w);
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
    set_thread_priority_and_policy(thread_native_id(), ThreadPriority::Min, idle)
        .map_err(|e| AwakeError::Policy(format!("{e:?}")))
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
            continue; // reached too late: nothing to cover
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
        // SCHED_IDLE is 5.
        for &tid in awake.thread_ids() {
            assert_eq!(policy_of(&tid.to_string()), 5, "thread {tid}");
        }
    }

    #[test]
    fn spins_from_the_lead_until_done() {
        let mut awake = Awake::start(opts(5, 500)).unwrap();
        let at = Instant::now() + 20 * MS;
        let id = awake.expect(at);
        std::thread::sleep(30 * MS);
        awake.done(id);
        // Every spinner sees the done flag and stops well before the cap.
        std::thread::sleep(20 * MS);
        let s = awake.stats();
        assert_eq!(s.moments, 1);
        assert_eq!(s.spins, s.cpus as u64, "{s:?}");
        assert_eq!(s.ended_done, s.spins, "{s:?}");
        // Each spun from about 5 ms before the moment to 10 ms after it: 15 ms, far from
        // the 505 ms the cap allows.
        let per_cpu = Duration::from_nanos(s.spun_ns / s.cpus as u64);
        assert!(per_cpu > 5 * MS && per_cpu < 200 * MS, "{per_cpu:?}");
    }

    #[test]
    fn without_done_the_cap_ends_the_spin() {
        let mut awake = Awake::start(opts(0, 10)).unwrap();
        awake.expect(Instant::now());
        std::thread::sleep(60 * MS);
        let s = awake.stats();
        assert_eq!((s.spins, s.ended_done), (s.cpus as u64, 0), "{s:?}");
        let per_cpu = Duration::from_nanos(s.spun_ns / s.cpus as u64);
        assert!(per_cpu <= 11 * MS, "{per_cpu:?}");
    }

    #[test]
    fn a_moment_already_over_is_skipped_and_nothing_is_left_running() {
        let mut awake = Awake::start(opts(1, 1)).unwrap();
        awake.expect(Instant::now() - 50 * MS);
        std::thread::sleep(20 * MS);
        assert_eq!(awake.stats().spins, 0);
        let tids = awake.thread_ids().to_vec();
        drop(awake); // joins every spinner
        for tid in tids {
            let gone = !std::path::Path::new(&format!("/proc/self/task/{tid}")).exists();
            assert!(gone, "spinner {tid} still runs");
        }
    }

    #[test]
    fn zero_lead_and_cap_is_refused() {
        let e = Awake::start(opts(0, 0)).unwrap_err();
        assert!(e.to_string().contains("both zero"), "{e}");
    }
}
