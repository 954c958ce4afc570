//! The learned shaper (paper Section 4.3, inference): every pair of consecutive reference
//! flat states goes through the network, which predicts the N = 3 reference positions that
//! make the vehicle reach the second state of the pair; the overlapping predictions are
//! averaged per time step and replace the window's x, y positions.
//!
//! The shaper keeps the raw points of the last N - 1 ticks, so that with consecutive ticks
//! every point of the window receives exactly N predictions, as in the paper's offline pass
//! over the whole trajectory (only the first ticks of a flight see fewer). z, yaw and every
//! derivative pass through unchanged: FMPC reads only positions and yaw from the window
//! (`crates/core/src/fmpc.rs`), and the learned offsets have no derivative model.

use crate::{Shaper, ShaperError, ShaperStats};
use flatflow_infer::features::{absolute_outputs, input_vector, FlatXY};
use flatflow_infer::{OnnxNet, INPUT_DIM, N_AHEAD, OUTPUT_DIM};
use flatflow_msgs::{self as msg, RefPoint};
use std::collections::VecDeque;
use std::path::Path;

/// Bound on |shaped - raw| per point before the window falls back, m, for a model without a
/// `max_offset_m` metadata property (`flatflow train` stores one derived from its data).
pub const MAX_OFFSET_M: f64 = 1.0;

/// What maps input vectors to output vectors (the ONNX model; a closure in tests).
pub trait Predictor: Send {
    /// One output per input.
    fn predict(&self, inputs: &[[f32; INPUT_DIM]]) -> Result<Vec<[f32; OUTPUT_DIM]>, String>;
}

impl Predictor for OnnxNet {
    fn predict(&self, inputs: &[[f32; INPUT_DIM]]) -> Result<Vec<[f32; OUTPUT_DIM]>, String> {
        OnnxNet::predict(self, inputs).map_err(|e| e.to_string())
    }
}

impl<F> Predictor for F
where
    F: Fn(&[f32; INPUT_DIM]) -> [f32; OUTPUT_DIM] + Send,
{
    fn predict(&self, inputs: &[[f32; INPUT_DIM]]) -> Result<Vec<[f32; OUTPUT_DIM]>, String> {
        Ok(inputs.iter().map(self).collect())
    }
}

/// `--shaper dnn|densenet`: a network behind [`Shaper`].
pub struct LearnedShaper<P: Predictor = OnnxNet> {
    net: P,
    max_offset_m: f64,
    /// Raw points 0 of the previous ticks (oldest first) and the last tick seen.
    history: VecDeque<RefPoint>,
    last_tick: Option<u64>,
    stats: ShaperStats,
}

impl LearnedShaper<OnnxNet> {
    /// Loads the ONNX model at `path` (shapes checked: `[batch, 12] -> [batch, 6]`).
    pub fn load(path: &Path) -> Result<Self, ShaperError> {
        let bad = |reason: String| ShaperError::Model {
            path: path.to_owned(),
            reason,
        };
        let net = OnnxNet::load(path).map_err(|e| bad(e.to_string()))?;
        let bound = match net.metadata("max_offset_m") {
            None => MAX_OFFSET_M,
            Some(v) => v
                .parse::<f64>()
                .ok()
                .filter(|b| b.is_finite() && *b > 0.0)
                .ok_or_else(|| {
                    bad(format!(
                        "metadata max_offset_m = {v:?} is not a positive number"
                    ))
                })?,
        };
        tracing::info!(model = %path.display(), max_offset_m = bound, "learned shaper loaded");
        Ok(Self::new(net).with_max_offset(bound))
    }
}

impl<P: Predictor> LearnedShaper<P> {
    /// A shaper around `net`, fallback bound [`MAX_OFFSET_M`].
    pub fn new(net: P) -> Self {
        Self {
            net,
            max_offset_m: MAX_OFFSET_M,
            history: VecDeque::with_capacity(N_AHEAD),
            last_tick: None,
            stats: ShaperStats::default(),
        }
    }

    /// Sets the fallback bound, m.
    pub fn with_max_offset(mut self, m: f64) -> Self {
        self.max_offset_m = m;
        self
    }

    /// Forgets the history unless `raw` follows the last window seen.
    fn sync(&mut self, raw: &msg::ReferenceWindow) {
        if self.last_tick.map(|t| t + 1) != Some(raw.tick) {
            self.history.clear();
        }
    }

    fn remember(&mut self, raw: &msg::ReferenceWindow) {
        self.last_tick = Some(raw.tick);
        if let Some(p0) = raw.valid().first() {
            self.history.push_back(*p0);
        }
        while self.history.len() > N_AHEAD - 1 {
            self.history.pop_front();
        }
    }

    /// The shaped x, y of every window point, or why the window falls back.
    fn shaped_positions(&self, raw: &msg::ReferenceWindow) -> Result<Vec<[f64; 2]>, String> {
        let seq: Vec<RefPoint> = self.history.iter().chain(raw.valid()).copied().collect();
        let flat = |p: &RefPoint| FlatXY::from_xyz(p.pos_m, p.vel_mps, p.acc_mps2);
        let inputs: Vec<[f32; INPUT_DIM]> = seq
            .windows(2)
            .map(|w| input_vector(&flat(&w[0]), &flat(&w[1])))
            .collect();
        let outputs = self.net.predict(&inputs)?;
        if outputs.len() != inputs.len() {
            return Err(format!(
                "{} outputs for {} inputs",
                outputs.len(),
                inputs.len()
            ));
        }
        let preds: Vec<[[f64; 2]; N_AHEAD]> = outputs
            .iter()
            .zip(&seq)
            .map(|(o, p)| absolute_outputs([p.pos_m[0], p.pos_m[1]], o))
            .collect();
        let avg = average_overlapping(&preds, seq.len());
        let skip = self.history.len();
        raw.valid()
            .iter()
            .zip(&avg[skip..])
            .map(|(p, a)| self.check(p, *a))
            .collect()
    }

    fn check(&self, raw: &RefPoint, shaped: Option<[f64; 2]>) -> Result<[f64; 2], String> {
        let here = [raw.pos_m[0], raw.pos_m[1]];
        let Some(s) = shaped else { return Ok(here) };
        let off = (s[0] - here[0]).hypot(s[1] - here[1]);
        if !off.is_finite() {
            return Err(format!("non-finite prediction {s:?}"));
        }
        if off > self.max_offset_m {
            return Err(format!("prediction {off:.2} m from the reference"));
        }
        Ok(s)
    }
}

/// Per sequence index, the mean of the predictions that cover it: prediction `i` (from the
/// pair `i`, `i + 1`) covers indices `i + 1 ..= i + N`. Indices nothing covers (index 0) are
/// `None`; predictions past `len` are dropped.
pub fn average_overlapping(preds: &[[[f64; 2]; N_AHEAD]], len: usize) -> Vec<Option<[f64; 2]>> {
    let mut sum = vec![([0.0, 0.0], 0usize); len];
    for (i, pred) in preds.iter().enumerate() {
        for (k, p) in pred.iter().enumerate() {
            if let Some((s, n)) = sum.get_mut(i + 1 + k) {
                s[0] += p[0];
                s[1] += p[1];
                *n += 1;
            }
        }
    }
    sum.into_iter()
        .map(|(s, n)| (n > 0).then(|| [s[0] / n as f64, s[1] / n as f64]))
        .collect()
}

impl<P: Predictor> Shaper for LearnedShaper<P> {
    fn shape(&mut self, raw: &msg::ReferenceWindow) -> msg::ReferenceWindow {
        self.sync(raw);
        let result = self.shaped_positions(raw);
        self.remember(raw);
        self.stats.windows += 1;
        let mut out = *raw;
        match result {
            Ok(xy) => {
                for (p, s) in out.points.iter_mut().zip(xy) {
                    p.pos_m[0] = s[0];
                    p.pos_m[1] = s[1];
                }
                out.shaped = 1;
                self.stats.shaped += 1;
            }
            Err(reason) => {
                out.fallback = 1;
                self.stats.fallbacks += 1;
                if self.stats.fallbacks == 1 {
                    tracing::warn!(tick = raw.tick, %reason, "learned shaper fell back to the raw reference");
                }
            }
        }
        out
    }

    fn stats(&self) -> ShaperStats {
        self.stats
    }
}
