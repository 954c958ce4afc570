//! The plant's go as one process heard it.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// How often a service that acts on the go looks at it while it waits for its first input:
/// before the flight only, so the cost is nothing and the go is seen this late at most.
pub const GO_POLL: Duration = Duration::from_millis(1);

/// Set once the plant has said go: every publisher then reaches every subscriber (the
/// start-up handshake, ARCHITECTURE.md), so a service may publish before its first input.
/// Cheap to clone; the clones share one flag. Never set where no go is heard (a service
/// re-simulated from a bag), and set from the start where every endpoint exists before any
/// service runs (one process).
#[derive(Debug, Clone, Default)]
pub struct Go(Arc<AtomicBool>);

impl Go {
    /// A go already given.
    pub fn given() -> Self {
        let go = Self::default();
        go.give();
        go
    }

    /// Records the go.
    pub fn give(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    /// Whether the go was given.
    pub fn is_given(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }
}
