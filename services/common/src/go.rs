//! The plant's go as one process heard it, and how long a service waits for its input.

use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

/// How often a service that acts on the go looks at it while it waits for its first input:
/// before the flight only, so the cost is nothing and the go is seen this late at most.
pub const GO_POLL: Duration = Duration::from_millis(1);

/// How long the plant's start-up handshake may last at least (the plant waits the longer of
/// this and its timeout for every expected peer); a service that awaits the go allows it too.
pub const HANDSHAKE_LIMIT: Duration = Duration::from_secs(30);

/// Set once the plant has said go: every publisher then reaches every subscriber (the
/// start-up handshake, ARCHITECTURE.md), so a service may publish before its first input.
/// Cheap to clone; the clones share one record of when it came. Never set where no go is
/// heard (a service re-simulated from a bag), and set from the start where every endpoint
/// exists before any service runs (one process).
#[derive(Debug, Clone, Default)]
pub struct Go(Arc<GoState>);

#[derive(Debug, Default)]
struct GoState {
    at: OnceLock<Instant>,
    /// A greeter listens for the plant's go (one service of a distributed run).
    awaited: bool,
}

impl Go {
    /// A go already given.
    pub fn given() -> Self {
        let go = Self::default();
        go.give();
        go
    }

    /// A go not given yet that this process's greeter listens for: until it comes, a
    /// service's first input may wait for the plant's handshake ([`Go::first_input_deadline`]).
    pub fn awaited() -> Self {
        Self(Arc::new(GoState {
            at: OnceLock::new(),
            awaited: true,
        }))
    }

    /// Records the go (the first time only).
    pub fn give(&self) {
        let _ = self.0.at.set(Instant::now());
    }

    /// Whether the go was given.
    pub fn is_given(&self) -> bool {
        self.0.at.get().is_some()
    }

    /// When the go was given, if it was.
    pub fn given_at(&self) -> Option<Instant> {
        self.0.at.get().copied()
    }

    /// Until when a service started at `started` waits for its first input: `timeout` after
    /// the go (or after its start, if that was later). Before an awaited go, the plant may
    /// still be waiting for its other peers, so the handshake's limit comes on top; with no
    /// go to await, `timeout` after the start.
    pub fn first_input_deadline(&self, started: Instant, timeout: Duration) -> Instant {
        match self.0.at.get() {
            Some(&at) => at.max(started) + timeout,
            None if self.0.awaited => started + HANDSHAKE_LIMIT.max(timeout) + timeout,
            None => started + timeout,
        }
    }
}

/// When a service gives up on its input: `timeout` after the last one and, before the first,
/// as [`Go::first_input_deadline`] says.
#[derive(Debug, Clone)]
pub struct Patience {
    go: Go,
    timeout: Duration,
    started: Instant,
    last: Option<Instant>,
}

impl Patience {
    /// Patience of a service starting now.
    pub fn new(go: Go, timeout: Duration) -> Self {
        Self {
            go,
            timeout,
            started: Instant::now(),
            last: None,
        }
    }

    /// An input arrived now.
    pub fn heard(&mut self) {
        self.last = Some(Instant::now());
    }

    /// Whether an input arrived yet.
    pub fn has_heard(&self) -> bool {
        self.last.is_some()
    }

    /// When the service gives up if nothing arrives.
    pub fn deadline(&self) -> Instant {
        match self.last {
            Some(last) => last + self.timeout,
            None => self.go.first_input_deadline(self.started, self.timeout),
        }
    }

    /// Time left before [`Patience::deadline`] (zero once it passed).
    pub fn left(&self) -> Duration {
        self.deadline().saturating_duration_since(Instant::now())
    }

    /// How long the service has waited: since its last input, or since it started (whole
    /// milliseconds, for the error that says so).
    pub fn waited(&self) -> Duration {
        let waited = self.last.unwrap_or(self.started).elapsed();
        Duration::from_millis(waited.as_millis() as u64)
    }

    /// One look for an input with `recv` (which waits at most the duration it is given),
    /// waiting at most `slice` and what is left. `TimedOut` once a look made after the
    /// deadline found nothing (an input may still be queued then, so one is always made).
    pub fn poll<T, E>(
        &mut self,
        slice: Duration,
        recv: impl FnOnce(Duration) -> Result<Option<T>, E>,
    ) -> Result<Polled<T>, E> {
        let left = self.left();
        match recv(left.min(slice))? {
            Some(x) => {
                self.heard();
                Ok(Polled::Got(x))
            }
            None if left.is_zero() => Ok(Polled::TimedOut),
            None => Ok(Polled::Nothing),
        }
    }

    /// Waits for an input with `recv`: in looks of `slice` before the first input, since the
    /// go moves the deadline, then in one wait, and a last look once the deadline passed;
    /// `None` if nothing came.
    pub fn recv<T, E>(
        &mut self,
        slice: Duration,
        mut recv: impl FnMut(Duration) -> Result<Option<T>, E>,
    ) -> Result<Option<T>, E> {
        loop {
            let slice = if self.has_heard() {
                Duration::MAX
            } else {
                slice
            };
            match self.poll(slice, &mut recv)? {
                Polled::Got(x) => return Ok(Some(x)),
                Polled::TimedOut => return Ok(None),
                Polled::Nothing => {}
            }
        }
    }
}

/// What one look of [`Patience::poll`] found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Polled<T> {
    /// An input (recorded as heard).
    Got(T),
    /// Nothing yet; time is left.
    Nothing,
    /// Nothing, and the deadline has passed.
    TimedOut,
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: Duration = Duration::from_secs(10);

    #[test]
    fn without_an_awaited_go_the_first_input_has_the_timeout() {
        let started = Instant::now();
        assert_eq!(Go::default().first_input_deadline(started, T), started + T);
    }

    #[test]
    fn before_an_awaited_go_the_handshake_comes_on_top() {
        let started = Instant::now();
        let go = Go::awaited();
        let before = go.first_input_deadline(started, T);
        assert_eq!(before, started + HANDSHAKE_LIMIT + T);
        // A timeout longer than the handshake's limit is the plant's limit too.
        let long = Duration::from_secs(60);
        assert_eq!(
            go.first_input_deadline(started, long),
            started + long + long
        );
        go.give();
        let after = go.first_input_deadline(started, T);
        assert!(
            after >= started + T && after < before,
            "{after:?} vs {before:?}"
        );
    }

    #[test]
    fn a_go_given_before_the_start_counts_from_the_start() {
        let go = Go::given();
        std::thread::sleep(Duration::from_millis(2));
        let started = Instant::now();
        assert_eq!(go.first_input_deadline(started, T), started + T);
    }

    #[test]
    fn patience_counts_from_the_last_input() {
        let mut p = Patience::new(Go::default(), Duration::from_millis(20));
        let got: Result<_, ()> = p.recv(GO_POLL, |_| Ok(Some(1)));
        assert_eq!(got, Ok(Some(1)));
        assert!(p.has_heard());
        let mut waits = Vec::new();
        let none: Result<Option<u8>, ()> = p.recv(GO_POLL, |d| {
            waits.push(d);
            std::thread::sleep(d);
            Ok(None)
        });
        assert_eq!(none, Ok(None));
        // After the first input, one wait for the rest of the timeout, not slices, and a
        // last look once it has passed.
        assert_eq!(waits.len(), 2, "{waits:?}");
        assert!(waits[0] > Duration::from_millis(10), "{waits:?}");
        assert_eq!(waits[1], Duration::ZERO);
        assert!(p.waited() >= Duration::from_millis(20));
    }

    #[test]
    fn a_look_after_the_deadline_is_the_last() {
        let mut p = Patience::new(Go::default(), Duration::ZERO);
        let mut looks = Vec::new();
        let mut look = |d: Duration| -> Result<Option<u8>, ()> {
            looks.push(d);
            Ok(None)
        };
        assert_eq!(p.poll(GO_POLL, &mut look), Ok(Polled::TimedOut));
        assert_eq!(looks, [Duration::ZERO], "one look, not a wait");
        let mut q = Patience::new(Go::default(), T);
        assert_eq!(
            q.poll(GO_POLL, |_| Ok::<_, ()>(None::<u8>)),
            Ok(Polled::Nothing)
        );
        assert_eq!(
            q.poll(GO_POLL, |_| Ok::<_, ()>(Some(3))),
            Ok(Polled::Got(3))
        );
        assert!(q.has_heard());
    }

    #[test]
    fn patience_before_the_first_input_waits_in_slices() {
        let mut p = Patience::new(Go::default(), Duration::from_millis(20));
        let mut calls = 0;
        let none: Result<Option<u8>, ()> = p.recv(Duration::from_millis(5), |d| {
            calls += 1;
            assert!(d <= Duration::from_millis(5));
            std::thread::sleep(d);
            Ok(None)
        });
        assert_eq!(none, Ok(None));
        // 20 ms in slices of 5 ms at most (sleeps overrun, so perhaps fewer than four).
        assert!(calls >= 2, "{calls} slices");
        assert!(!p.has_heard());
    }
}
