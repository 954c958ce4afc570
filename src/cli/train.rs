//! `flatflow train`: train the DNN or DenseNet on the collected data set, export to ONNX.

use anyhow::Result;
use clap::{Args, ValueEnum};
use flatflow_learn::train::TrainConfig;
use flatflow_learn::Arch;
use flatflow_runtime::lab::{read_dataset, train_drawn};
use std::path::PathBuf;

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
    /// Seed of initialization and batch order (and of the split without --split-seed).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Seed of the validation split alone [default: --seed]: models of several seeds then
    /// share one validation set.
    #[arg(long)]
    pub split_seed: Option<u64>,
    /// Fraction held out for validation.
    #[arg(long, default_value_t = 0.1)]
    pub val_fraction: f64,
    /// Output directory: <arch>.onnx, <arch>.json (metadata), <arch>-loss.svg.
    #[arg(long, value_name = "DIR", default_value = "models")]
    pub out: PathBuf,
}

/// Trains, exports, checks the export with tract, and writes the metadata and loss plot.
pub fn main(a: TrainArgs) -> Result<()> {
    let ds = read_dataset(&a.data)?;
    let cfg = TrainConfig {
        arch: a.arch.into(),
        epochs: a.epochs,
        batch: a.batch,
        lr: a.lr,
        seed: a.seed,
        split_seed: a.split_seed,
        val_fraction: a.val_fraction,
    };
    println!("{}", train_drawn(&ds, &a.data, &cfg, &a.out)?);
    Ok(())
}
