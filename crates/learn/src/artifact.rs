//! A trained network as files: `<arch>.onnx` (checked with tract), `<arch>.json` (what
//! produced it and how well it fits) and `<arch>-loss.svg`. `flatflow train` writes one;
//! the training-seed study writes one per seed.

use crate::dataset::Dataset;
use crate::onnx::{self, OnnxNet};
use crate::plot::loss_curve;
use crate::train::{candle_predict, EpochStats, TrainConfig, TrainOutcome};
use crate::{LearnError, Weights, INPUT_DIM};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Largest tract-vs-candle difference accepted on the validation inputs.
pub const MAX_EXPORT_DIFF: f32 = 1e-4;

/// Metadata committed next to the model.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ModelInfo {
    /// "dnn" or "densenet".
    pub arch: String,
    /// The command that trained it.
    pub command: String,
    /// Training settings.
    pub config: TrainConfig,
    /// The data set file.
    pub dataset: String,
    /// Tuples in the data set.
    pub dataset_tuples: usize,
    /// Tuples trained on.
    pub train_tuples: usize,
    /// Tuples held out.
    pub val_tuples: usize,
    /// Last epoch's mean batch RMSE (normalized).
    pub final_train_rmse: f32,
    /// Last epoch's validation RMSE (normalized).
    pub final_val_rmse: f32,
    /// Validation RMSE, m.
    pub val_rmse_m: f32,
    /// Wall time of the training, s.
    pub train_seconds: f64,
    /// Largest reference-to-flown-state gap in the data set, m.
    pub max_reference_gap_m: f64,
    /// The shaper's fallback bound stored in the model (see [`offset_bound`]), m.
    pub max_offset_m: f64,
    /// Largest |tract - candle| on the validation inputs.
    pub tract_vs_candle_max_abs: f32,
    /// FNV-1a of the weights' bits (a retrain with the same seed prints the same).
    pub weights_fnv1a: String,
    /// Losses per epoch.
    pub history: Vec<EpochStats>,
}

/// What [`save`] needs besides the outcome.
#[derive(Debug, Clone, Copy)]
pub struct Provenance<'a> {
    /// The data set trained on and the file it was read from.
    pub dataset: (&'a Dataset, &'a Path),
    /// The command line that reproduces the run.
    pub command: &'a str,
    /// Wall time of the training, s.
    pub train_seconds: f64,
}

/// Paths of a saved model.
#[derive(Debug, Clone)]
pub struct Saved {
    /// The ONNX file.
    pub onnx: PathBuf,
    /// The metadata.
    pub json: PathBuf,
    /// The loss plot.
    pub svg: PathBuf,
    /// What the JSON holds.
    pub info: ModelInfo,
}

/// Exports `out` to `dir/<arch>.onnx`, checks the export with tract against candle, and
/// writes the metadata and loss plot beside it.
pub fn save(
    dir: &Path,
    cfg: &TrainConfig,
    out: &TrainOutcome,
    p: Provenance<'_>,
) -> Result<Saved, LearnError> {
    std::fs::create_dir_all(dir).map_err(LearnError::io(dir))?;
    let name = cfg.arch.name();
    let onnx_path = dir.join(format!("{name}.onnx"));
    let (ds, data_path) = p.dataset;
    let gap = ds.max_reference_gap_m();
    let max_offset = offset_bound(gap);
    let meta = [
        ("command", p.command.to_owned()),
        ("seed", cfg.seed.to_string()),
        ("max_offset_m", format!("{max_offset:.3}")),
    ];
    onnx::write(&onnx_path, &onnx::export(&out.weights, &meta))?;
    let diff = check_export(&onnx_path, out)?;
    let last = out.history.last().copied();
    let info = ModelInfo {
        arch: name.to_owned(),
        command: p.command.to_owned(),
        config: *cfg,
        dataset: data_path.display().to_string(),
        dataset_tuples: ds.len(),
        train_tuples: out.train_len,
        val_tuples: out.val.len(),
        final_train_rmse: last.map_or(f32::NAN, |l| l.train_rmse),
        final_val_rmse: last.map_or(f32::NAN, |l| l.val_rmse),
        val_rmse_m: out.val_rmse_m,
        train_seconds: p.train_seconds,
        max_reference_gap_m: gap,
        max_offset_m: max_offset,
        tract_vs_candle_max_abs: diff,
        weights_fnv1a: format!("{:016x}", fnv1a(&out.weights)),
        history: out.history.clone(),
    };
    let json = dir.join(format!("{name}.json"));
    let text = serde_json::to_string_pretty(&info).expect("model metadata serializes");
    std::fs::write(&json, text + "\n").map_err(LearnError::io(&json))?;
    let svg = dir.join(format!("{name}-loss.svg"));
    loss_curve(&svg, &format!("{name}: RMSE per epoch"), &out.history)?;
    Ok(Saved {
        onnx: onnx_path,
        json,
        svg,
        info,
    })
}

/// Reads the metadata a [`save`] wrote.
pub fn read_info(path: &Path) -> Result<ModelInfo, LearnError> {
    let text = std::fs::read_to_string(path).map_err(LearnError::io(path))?;
    serde_json::from_str(&text).map_err(|e| LearnError::Parse {
        path: path.to_owned(),
        line: e.line(),
        reason: e.to_string(),
    })
}

/// The shaper falls back to the raw reference when a prediction moves a point farther than
/// this: 25 % beyond the largest gap the training data hold, and never under 1 m. A network
/// trained on saturated flights has seen references metres ahead of the vehicle, so a fixed
/// 1 m bound would discard exactly what it learned there.
pub fn offset_bound(max_gap_m: f64) -> f64 {
    (1.25 * max_gap_m).max(1.0)
}

/// Loads the exported model with tract and compares it with candle on the validation inputs.
fn check_export(path: &Path, out: &TrainOutcome) -> Result<f32, LearnError> {
    let tract_err = |e: flatflow_infer::InferError| LearnError::Export {
        path: path.to_owned(),
        reason: e.to_string(),
    };
    let net = OnnxNet::load(path).map_err(tract_err)?;
    let inputs: Vec<[f32; INPUT_DIM]> = out.val.iter().map(|s| s.input).collect();
    let tract = net.predict(&inputs).map_err(tract_err)?;
    let candle = candle_predict(&out.weights, &inputs)?;
    let diff = tract
        .iter()
        .flatten()
        .zip(candle.iter().flatten())
        .map(|(a, b)| (a - b).abs())
        .fold(0f32, f32::max);
    if diff.is_nan() || diff > MAX_EXPORT_DIFF {
        return Err(LearnError::Export {
            path: path.to_owned(),
            reason: format!("differs from candle by {diff} on the validation inputs"),
        });
    }
    Ok(diff)
}

/// FNV-1a over every weight's bits.
pub fn fnv1a(w: &Weights) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let layers = w.hidden.iter().chain(std::iter::once(&w.output));
    for v in layers.flat_map(|l| l.w.iter().chain(&l.b)) {
        for b in v.to_bits().to_le_bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}
