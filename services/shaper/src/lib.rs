//! Reference shaper service: the raw window in, the window the controller follows out.
//! Behind [`Shaper`]: the pass-through (`--shaper none`) and the learned DNN / DenseNet
//! ([`LearnedShaper`], ONNX models run with tract), chosen by [`build`].
#![deny(missing_docs)]

mod learned;

pub use learned::{average_overlapping, LearnedShaper, Predictor, MAX_OFFSET_M};

use flatflow_bus::{Bus, Publisher, Subscriber};
use flatflow_core::config::ShaperKind;
use flatflow_msgs::{self as msg, topics, ServiceKind};
use flatflow_service::{
    Checked, Counted, Endpoints, Go, Patience, Polled, ServiceError, ServiceOptions, END_POLL,
};
use std::path::{Path, PathBuf};

/// A reference shaper: turns the raw window into the one the controller follows.
pub trait Shaper: Send {
    /// Shapes one window (may return it unchanged).
    fn shape(&mut self, raw: &msg::ReferenceWindow) -> msg::ReferenceWindow;
    /// Windows seen, shaped and fallen back so far.
    fn stats(&self) -> ShaperStats {
        ShaperStats::default()
    }
}

impl Shaper for Box<dyn Shaper> {
    fn shape(&mut self, raw: &msg::ReferenceWindow) -> msg::ReferenceWindow {
        (**self).shape(raw)
    }
    fn stats(&self) -> ShaperStats {
        (**self).stats()
    }
}

/// Counts of a shaper.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ShaperStats {
    /// Windows received.
    pub windows: u64,
    /// Windows published with `shaped = 1`.
    pub shaped: u64,
    /// Windows published raw with `fallback = 1` (NaN or too-far prediction, inference error).
    pub fallbacks: u64,
}

/// Why a shaper could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ShaperError {
    /// The model file does not load or has the wrong input/output shapes.
    #[error("cannot use shaper model {path}: {reason}")]
    Model {
        /// The model file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
}

/// The model file name of a learned shaper (`dnn.onnx`, `densenet.onnx`); None for none.
pub fn model_file(kind: ShaperKind) -> Option<&'static str> {
    match kind {
        ShaperKind::None => None,
        ShaperKind::Dnn => Some("dnn.onnx"),
        ShaperKind::Densenet => Some("densenet.onnx"),
    }
}

/// The model file of `kind` (None for `none`): `models/<file>` under the working directory
/// when it exists there, else the one in this source tree's `models/`.
pub fn model_path(kind: ShaperKind) -> Option<PathBuf> {
    let file = model_file(kind)?;
    let local = Path::new("models").join(file);
    if local.exists() {
        return Some(local);
    }
    Some(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../models")
            .join(file),
    )
}

/// The shaper for `kind`: for the learned ones, `model` when given, else
/// `models/<kind>.onnx` (see [`model_path`]).
pub fn build(kind: ShaperKind, model: Option<&Path>) -> Result<Box<dyn Shaper>, ShaperError> {
    match (model_path(kind), model) {
        (None, _) => Ok(Box::new(PassThrough::default())),
        (Some(_), Some(path)) => Ok(Box::new(LearnedShaper::load(path)?)),
        (Some(path), None) => Ok(Box::new(LearnedShaper::load(&path)?)),
    }
}

/// The identity shaper (`--shaper none`). It counts the windows it passes, so that its
/// "shaper done" line says whether raw windows arrived (it once said 0 whatever it got).
#[derive(Debug, Default, Clone, Copy)]
pub struct PassThrough {
    windows: u64,
}

impl Shaper for PassThrough {
    fn shape(&mut self, raw: &msg::ReferenceWindow) -> msg::ReferenceWindow {
        self.windows += 1;
        *raw
    }

    fn stats(&self) -> ShaperStats {
        ShaperStats {
            windows: self.windows,
            ..ShaperStats::default()
        }
    }
}

/// The shaper service, endpoints created.
pub struct ShaperService<B: Bus, S: Shaper> {
    shaper: S,
    raw_sub: Checked<B::Sub<msg::ReferenceWindow>>,
    clock_sub: Checked<B::Sub<msg::Clock>>,
    out_pub: Counted<B::Pub<msg::ReferenceWindow>>,
    endpoints: Endpoints<B>,
    opts: ServiceOptions,
    go: Go,
}

impl<B: Bus, S: Shaper> ShaperService<B, S> {
    /// Creates the endpoints.
    pub fn new(bus: &B, shaper: S, opts: ServiceOptions) -> Result<Self, ServiceError> {
        let mut e = Endpoints::new(bus, ServiceKind::Shaper, opts.run)?;
        Ok(Self {
            shaper,
            raw_sub: e.subscriber(topics::REFERENCE_RAW)?,
            clock_sub: e.subscriber(topics::CLOCK)?,
            out_pub: e.publisher(topics::REFERENCE_SHAPED)?,
            endpoints: e,
            opts,
            go: Go::default(),
        })
    }

    /// Waits for the first raw window as long as the plant's handshake may last while `go`
    /// is awaited ([`Go::first_input_deadline`]; default: the timeout from the start).
    pub fn with_go(self, go: Go) -> Self {
        Self { go, ..self }
    }

    /// Shapes every raw window of ticks 0..END. Returns windows published.
    pub fn run(mut self) -> Result<u64, ServiceError> {
        let mut end: Option<(u64, u64)> = None;
        let mut next_tick = 0;
        let mut patience = Patience::new(self.go.clone(), self.opts.timeout);
        loop {
            while let Some(c) = self.clock_sub.try_recv()? {
                if c.phase == msg::PHASE_END {
                    end = Some((c.tick, c.header.stamp_ns));
                }
            }
            if let Some((_, stamp)) = end.filter(|(end_tick, _)| next_tick >= *end_tick) {
                let n = self.out_pub.published();
                let st = self.shaper.stats();
                tracing::info!(
                    windows = st.windows,
                    shaped = st.shaped,
                    fallbacks = st.fallbacks,
                    "shaper done"
                );
                self.endpoints.report(stamp)?;
                return Ok(n);
            }
            let raw = match patience.poll(END_POLL, |t| self.raw_sub.recv_timeout(t))? {
                Polled::Got(raw) => raw,
                Polled::Nothing => continue,
                Polled::TimedOut => {
                    return Err(ServiceError::Timeout {
                        service: "shaper",
                        what: "raw reference".into(),
                        peer: "reference",
                        waited: patience.waited(),
                    });
                }
            };
            next_tick = raw.tick + 1;
            let shaped = self.shaper.shape(&raw);
            self.out_pub.publish(shaped)?;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pass_through_counts_what_it_passes() {
        let mut s = build(ShaperKind::None, None).unwrap();
        let raw = msg::ReferenceWindow::default();
        assert_eq!(s.shape(&raw), raw);
        assert_eq!(s.shape(&raw), raw);
        let st = s.stats();
        assert_eq!((st.windows, st.shaped, st.fallbacks), (2, 0, 0));
    }
}
