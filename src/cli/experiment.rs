//! `flatflow experiment`: the comparison grid and its report.

use super::run::FlightArgs;
use super::service::TransportArg;
use super::Bar;
use anyhow::Result;
use clap::{Args, ValueEnum};
use flatflow_analysis::{report_runs, ReportOptions};
use flatflow_core::config::{ControllerKind, ShaperKind};
use flatflow_runtime::grid;
use std::path::PathBuf;

/// A method of the comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Method {
    /// PD with feedback linearization.
    Pd,
    /// FMPC as in the paper (no input limits).
    Fmpc,
    /// FMPC with input limits as flat-space bounds (beyond the paper).
    FmpcC,
    /// FMPC with the DNN reference shaper (models/dnn.onnx).
    FmpcDnn,
    /// FMPC with the DenseNet reference shaper (models/densenet.onnx).
    FmpcDensenet,
    /// Constrained FMPC with the DNN reference shaper.
    FmpcCDnn,
    /// Constrained FMPC with the DenseNet reference shaper.
    FmpcCDensenet,
}

impl From<Method> for grid::Method {
    fn from(m: Method) -> Self {
        let (controller, constrained) = match m {
            Method::Pd => (ControllerKind::Pd, false),
            Method::FmpcC | Method::FmpcCDnn | Method::FmpcCDensenet => {
                (ControllerKind::Fmpc, true)
            }
            _ => (ControllerKind::Fmpc, false),
        };
        let shaper = match m {
            Method::FmpcDnn | Method::FmpcCDnn => ShaperKind::Dnn,
            Method::FmpcDensenet | Method::FmpcCDensenet => ShaperKind::Densenet,
            _ => ShaperKind::None,
        };
        Self {
            controller,
            constrained,
            shaper,
        }
    }
}

/// Methods x test trajectories x trials (noise seeds 1..=trials), then the report.
#[derive(Debug, Clone, Args)]
pub struct ExperimentArgs {
    /// Methods to compare [default: all: the paper's four and the constrained variants].
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [
        Method::Pd, Method::Fmpc, Method::FmpcC, Method::FmpcDnn, Method::FmpcDensenet,
        Method::FmpcCDnn, Method::FmpcCDensenet,
    ])]
    pub methods: Vec<Method>,
    /// Trajectories (numbers, names or files).
    #[arg(long, value_delimiter = ',', default_values_t = ["1".to_string(), "2".to_string(), "3".to_string()])]
    pub trajectories: Vec<String>,
    /// Trials per method and trajectory (the paper: 3).
    #[arg(long, default_value_t = 3)]
    pub trials: u64,
    /// The shaped methods are flown again with the models of each of these directories
    /// (labelled with the directory's name: "FMPC+DNN (broad)").
    #[arg(long, value_delimiter = ',', value_name = "DIR")]
    pub extra_models: Vec<PathBuf>,
    /// Where the bags go.
    #[arg(long, default_value = "bags/experiment")]
    pub bags: PathBuf,
    /// Where the report goes.
    #[arg(long, default_value = "docs/results")]
    pub out: PathBuf,
    /// Report title.
    #[arg(long, default_value = "flatflow experiment")]
    pub title: String,
    /// Methods (report labels) drawn in the figures (bar chart, x-y plots; the tables list
    /// every method): the paper's Figure 4-7 set plus the constrained DenseNet; every method
    /// when none of these flew.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "PD,FMPC,FMPC+DNN,FMPC+DenseNet,FMPC-c+DenseNet"
    )]
    pub figure_methods: Vec<String>,
    /// How the services talk: separate processes over iceoryx2 or zenoh, or threads of this
    /// process (inproc; the bags are identical, see tests/processes.rs).
    #[arg(long, value_enum, default_value_t = TransportArg::Iceoryx2)]
    pub transport: TransportArg,
    #[command(flatten)]
    pub flight: FlightArgs,
}

/// Runs the grid and writes its report.
pub fn main(a: ExperimentArgs) -> Result<()> {
    let methods: Vec<grid::Method> = a.methods.iter().map(|&m| m.into()).collect();
    let cells = grid::cells(&methods, &a.trajectories, a.trials, &a.extra_models);
    let how = a.flight.flying(a.transport)?;
    let bags = grid::fly_grid(
        &a.flight.choice(),
        &cells,
        &a.bags,
        &how,
        &mut Bar::new("runs"),
    )?;
    let opts = ReportOptions {
        figure_methods: a.figure_methods.clone(),
        ..Default::default()
    };
    let (_, report) = report_runs(&bags, &a.out, &a.title, grid::PAPER_NOTES, &opts)?;
    println!("report: {}", report.display());
    Ok(())
}
