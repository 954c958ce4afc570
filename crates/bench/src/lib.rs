//! flatflow's benchmark harness (`flatflow bench NAME`): each benchmark flies the `flatflow`
//! binary as a user runs it (processes, routers, containers), reads the bags back through
//! flatflow-analysis (one percentile definition, one plotting stack), and writes its result
//! three ways under the output directory: `NAME.json` (every figure), `NAME.svg` (a chart)
//! and `NAME.md` (the command, the machine, the table and a verdict against the target),
//! which `BENCHMARKS.md` holds between `<!-- bench:NAME -->` markers, so its tables are
//! regenerated rather than copied. `--quick` sizes each one for a smoke run (the test suite
//! runs every benchmark so) and leaves BENCHMARKS.md alone.
#![deny(missing_docs)]

pub mod compose;
pub mod cvxopt;
pub mod drills;
mod error;
pub mod fleet;
pub mod judge;
pub mod machine;
mod output;
pub mod realtime;
pub mod review;
pub mod run;
pub mod secure;
pub mod soak;
pub mod stages;
pub mod swarm;
pub mod throughput;

pub use error::{BenchError, Result};
pub use machine::Machine;
pub use output::{update_block, Outcome, Written};

use flatflow_runtime::flight::Progress;
use std::path::PathBuf;

/// `flatflow bench`: one benchmark and where its results go.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Smoke-run sizes (a run or two, a short flight): checks the harness, measures little.
    /// Writes under the system's temporary directory unless --out says otherwise and leaves
    /// BENCHMARKS.md as it is.
    #[arg(long, global = true)]
    pub quick: bool,
    /// Where NAME.json, NAME.svg and NAME.md go.
    #[arg(long, global = true)]
    pub out: Option<PathBuf>,
    /// The markdown file whose `<!-- bench:NAME -->` block takes NAME.md (without --quick).
    #[arg(long, global = true, default_value = "BENCHMARKS.md")]
    pub benchmarks: PathBuf,
    /// Do not touch the benchmarks file.
    #[arg(long, global = true)]
    pub no_update: bool,
    /// The benchmark to run.
    #[command(subcommand)]
    pub bench: Benchmark,
}

/// The benchmarks.
#[derive(Debug, clap::Subcommand)]
pub enum Benchmark {
    /// Lock-step throughput per transport: simulated seconds per wall second.
    Throughput(throughput::Options),
    /// Real-time latency per hop at 10 and 100 Hz control, per transport.
    Realtime(realtime::Options),
    /// A long real-time flight: memory, open files, losses and latency per window.
    Soak(soak::Options),
    /// Real-time vehicles per host: fleets of 1..N, latency and failures.
    Fleet(fleet::Options),
    /// Mutual TLS with access control against plain TCP, through a router.
    Secure(secure::Options),
    /// Fleets across the two-network compose topology: one compose project per vehicle.
    Compose(compose::Options),
    /// The swarm stack across two Docker engines: the lock-step bag, then real-time fleets.
    Swarm(swarm::Options),
    /// The container fault drills, their figures rendered into docs/faults.md.
    Drills(drills::Options),
    /// CVXOPT (the paper's QP solver) on the single-axis QP Clarabel solves.
    Cvxopt(cvxopt::Options),
    /// Reviewing bags in Foxglove: serving, seeking and a what-if, on 20 s and 30 min.
    Review(review::Options),
}

impl Benchmark {
    /// The benchmark's name: its files' stem and its block's marker.
    pub fn name(&self) -> &'static str {
        match self {
            Benchmark::Throughput(_) => "throughput",
            Benchmark::Realtime(_) => "realtime",
            Benchmark::Soak(_) => "soak",
            Benchmark::Fleet(_) => "fleet",
            Benchmark::Secure(_) => "secure",
            Benchmark::Compose(_) => "compose",
            Benchmark::Swarm(_) => "swarm",
            Benchmark::Drills(_) => "drills",
            Benchmark::Cvxopt(_) => "cvxopt",
            Benchmark::Review(_) => "review",
        }
    }
}

/// What every benchmark is given.
pub struct Context<'a> {
    /// The `flatflow` binary the flights run (the CLI passes itself).
    pub exe: PathBuf,
    /// Smoke-run sizes.
    pub quick: bool,
    /// Scratch space for bags and logs, removed afterwards.
    pub scratch: PathBuf,
    /// Progress of the runs.
    pub progress: &'a mut dyn Progress,
}

/// Runs the benchmark `args` names with `exe` as the flatflow binary, writes its files and,
/// unless quick or told not to, its block of the benchmarks file; returns what was written.
pub fn bench(args: &BenchArgs, exe: PathBuf, progress: &mut dyn Progress) -> Result<Written> {
    let name = args.bench.name();
    let scratch = tempfile::Builder::new()
        .prefix(&format!("flatflow-bench-{name}-"))
        .tempdir()
        .map_err(|e| BenchError::io("a scratch directory", e))?;
    let mut ctx = Context {
        exe,
        quick: args.quick,
        scratch: scratch.path().to_owned(),
        progress,
    };
    let outcome = match &args.bench {
        Benchmark::Throughput(o) => throughput::run(&mut ctx, o)?,
        Benchmark::Realtime(o) => realtime::run(&mut ctx, o)?,
        Benchmark::Soak(o) => soak::run(&mut ctx, o)?,
        Benchmark::Fleet(o) => fleet::run(&mut ctx, o)?,
        Benchmark::Secure(o) => secure::run(&mut ctx, o)?,
        Benchmark::Compose(o) => compose::run(&mut ctx, o)?,
        Benchmark::Swarm(o) => swarm::run(&mut ctx, o)?,
        Benchmark::Drills(o) => drills::run(&mut ctx, o)?,
        Benchmark::Cvxopt(o) => cvxopt::run(&mut ctx, o)?,
        Benchmark::Review(o) => review::run(&mut ctx, o)?,
    };
    let out = match (&args.out, args.quick) {
        (Some(dir), _) => dir.clone(),
        (None, true) => std::env::temp_dir().join("flatflow-bench-quick"),
        (None, false) => PathBuf::from("docs/results/bench"),
    };
    let machine = Machine::this();
    let update = (!args.quick && !args.no_update).then_some(args.benchmarks.as_path());
    output::write(name, &outcome, &machine, &out, update)
}
