//! `flatflow train`: train the DNN or DenseNet on the collected data set, export to ONNX.

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use flatflow_learn::dataset::Dataset;
use flatflow_learn::onnx::{self, OnnxNet};
use flatflow_learn::plot::loss_curve;
use flatflow_learn::train::{candle_predict, train, TrainConfig, TrainOutcome};
use flatflow_learn::{Arch, INPUT_DIM};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Architecture on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ArchArg {
    /// 5 x 30 ReLU chain.
    Dnn,
    /// 5 x 30 ReLU, densely connected.
    Densenet,
}

impl From<ArchArg> for Arch {
    fn from(a: ArchArg) -> Self {
        match a {
            ArchArg::Dnn => Arch::Dnn,
            ArchArg::Densenet => Arch::Densenet,
        }
    }
}

/// `flatflow train` options (defaults: the paper's settings).
#[derive(Debug, Clone, Args)]
pub struct TrainArgs {
    /// Network.
    #[arg(long, value_enum)]
    pub arch: ArchArg,
    /// Data set written by `flatflow collect`.
    #[arg(long, value_name = "FILE", default_value = "bags/train/dataset.csv")]
    pub data: PathBuf,
    /// Epochs.
    #[arg(long, default_value_t = 60)]
    pub epochs: usize,
    /// Batch size.
    #[arg(long, default_value_t = 10)]
    pub batch: usize,
    /// Adam learning rate.
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f64,
    /// Seed of initialization, split and batch order.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Fraction held out for validation.
    #[arg(long, default_value_t = 0.1)]
    pub val_fraction: f64,
    /// Output directory: <arch>.onnx, <arch>.json (metadata), <arch>-loss.svg.
    #[arg(long, value_name = "DIR", default_value = "models")]
    pub out: PathBuf,
}

/// Metadata committed next to the model.
#[derive(Debug, Serialize)]
struct ModelInfo {
    arch: &'static str,
    command: String,
    config: TrainConfig,
    dataset: String,
    dataset_tuples: usize,
    train_tuples: usize,
    val_tuples: usize,
    final_train_rmse: f32,
    final_val_rmse: f32,
    val_rmse_m: f32,
    train_seconds: f64,
    /// Largest reference-to-flown-state gap in the data set, m.
    max_reference_gap_m: f64,
    /// The shaper's fallback bound stored in the model (see [`offset_bound`]), m.
    max_offset_m: f64,
    tract_vs_candle_max_abs: f32,
    weights_fnv1a: String,
    history: Vec<flatflow_learn::EpochStats>,
}

/// Trains, exports, checks the export with tract, and writes the metadata and loss plot.
pub fn main(a: TrainArgs) -> Result<()> {
    let ds = Dataset::read_csv(&a.data).with_context(|| format!("reading {}", a.data.display()))?;
    let cfg = a.config();
    let bar = ProgressBar::new(cfg.epochs as u64).with_style(
        ProgressStyle::with_template("{bar:40} epoch {pos}/{len}  {msg}  [{elapsed_precise}]")
            .expect("static template"),
    );
    let start = Instant::now();
    let out = train(&ds.samples, &cfg, &mut |e| {
        bar.set_message(format!("train {:.4}  val {:.4}", e.train_rmse, e.val_rmse));
        bar.inc(1);
    })?;
    let train_seconds = start.elapsed().as_secs_f64();
    bar.finish();
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let name = cfg.arch.name();
    let model_path = a.out.join(format!("{name}.onnx"));
    let command = format!(
        "flatflow train --arch {name} --data {} --epochs {} --batch {} --lr {} --seed {} --val-fraction {}",
        a.data.display(), a.epochs, a.batch, a.lr, a.seed, a.val_fraction
    );
    let gap = ds.max_reference_gap_m();
    let max_offset = offset_bound(gap);
    let meta = [
        ("command", command.clone()),
        ("seed", a.seed.to_string()),
        ("max_offset_m", format!("{max_offset:.3}")),
    ];
    onnx::write(&model_path, &onnx::export(&out.weights, &meta))?;
    let diff = check_export(&model_path, &out)?;
    let run = RunFacts {
        command,
        secs: train_seconds,
        diff,
        gap,
        max_offset,
    };
    let info = info(&a, &out, &ds, run);
    let json_path = a.out.join(format!("{name}.json"));
    let text = serde_json::to_string_pretty(&info)?;
    std::fs::write(&json_path, text + "\n")
        .with_context(|| format!("writing {}", json_path.display()))?;
    let svg = a.out.join(format!("{name}-loss.svg"));
    loss_curve(&svg, &format!("{name}: RMSE per epoch"), &out.history)?;
    println!(
        "{name}: {} train / {} val tuples, {train_seconds:.1} s; final RMSE train {:.4}, val {:.4} (normalized), val {:.4} m; tract vs candle max |diff| {diff:.2e}\n  -> {}, {}, {}",
        out.train_len, out.val.len(), info.final_train_rmse, info.final_val_rmse, out.val_rmse_m,
        model_path.display(), json_path.display(), svg.display()
    );
    Ok(())
}

/// The shaper falls back to the raw reference when a prediction moves a point farther than
/// this: 25 % beyond the largest gap the training data hold, and never under 1 m. A network
/// trained on saturated flights has seen references metres ahead of the vehicle, so a fixed
/// 1 m bound would discard exactly what it learned there.
fn offset_bound(max_gap_m: f64) -> f64 {
    (1.25 * max_gap_m).max(1.0)
}

/// Loads the exported model with tract and compares it with candle on the validation inputs.
fn check_export(path: &Path, out: &TrainOutcome) -> Result<f32> {
    let net = OnnxNet::load(path)?;
    let inputs: Vec<[f32; INPUT_DIM]> = out.val.iter().map(|s| s.input).collect();
    let tract = net.predict(&inputs)?;
    let candle = candle_predict(&out.weights, &inputs)?;
    let diff = tract
        .iter()
        .flatten()
        .zip(candle.iter().flatten())
        .map(|(a, b)| (a - b).abs())
        .fold(0f32, f32::max);
    if diff.is_nan() || diff > 1e-4 {
        bail!("the exported model differs from candle by {diff} on the validation inputs");
    }
    Ok(diff)
}

/// What a training run measured besides the outcome, for [`ModelInfo`].
struct RunFacts {
    command: String,
    secs: f64,
    diff: f32,
    gap: f64,
    max_offset: f64,
}

impl TrainArgs {
    /// The training configuration these arguments give.
    fn config(&self) -> TrainConfig {
        TrainConfig {
            arch: self.arch.into(),
            epochs: self.epochs,
            batch: self.batch,
            lr: self.lr,
            seed: self.seed,
            val_fraction: self.val_fraction,
        }
    }
}

fn info(a: &TrainArgs, out: &TrainOutcome, ds: &Dataset, run: RunFacts) -> ModelInfo {
    let last = out.history.last().copied();
    ModelInfo {
        arch: Arch::from(a.arch).name(),
        command: run.command,
        config: a.config(),
        dataset: a.data.display().to_string(),
        dataset_tuples: ds.len(),
        train_tuples: out.train_len,
        val_tuples: out.val.len(),
        final_train_rmse: last.map_or(f32::NAN, |l| l.train_rmse),
        final_val_rmse: last.map_or(f32::NAN, |l| l.val_rmse),
        val_rmse_m: out.val_rmse_m,
        train_seconds: run.secs,
        max_reference_gap_m: run.gap,
        max_offset_m: run.max_offset,
        tract_vs_candle_max_abs: run.diff,
        weights_fnv1a: format!("{:016x}", fnv1a(&out.weights)),
        history: out.history.clone(),
    }
}

/// FNV-1a over every weight's bits: a retrain with the same seed must print the same value.
fn fnv1a(w: &flatflow_learn::Weights) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let layers = w.hidden.iter().chain(std::iter::once(&w.output));
    for v in layers.flat_map(|l| l.w.iter().chain(&l.b)) {
        for b in v.to_bits().to_le_bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}
