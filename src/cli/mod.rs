//! Command-line interface: one file per subcommand.

mod analyze;
mod bench;
mod collect;
mod experiment;
mod fleet;
mod identify;
mod replay;
mod resim;
mod review;
mod ros2;
mod router;
mod run;
mod secure;
#[cfg(feature = "lab")]
mod seeds;
mod service;
mod study;
mod swarm;
mod topic;
#[cfg(feature = "lab")]
mod train;
mod trajectory;
mod view;

use anyhow::Result;
use clap::{Parser, Subcommand};

/// Flatness-based MPC for a simulated quadcopter, as a pipeline of services recorded to MCAP.
#[derive(Debug, Parser)]
#[command(name = "flatflow", version, about, long_about = None)]
pub struct Cli {
    /// More log output (-v info, -vv debug); RUST_LOG overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Fly one trajectory with one controller; writes a bag and prints the RMS error.
    Run(run::RunArgs),
    /// The comparison grid: methods x test trajectories x trials, then the report.
    Experiment(experiment::ExperimentArgs),
    /// RMS error (eq. 32) and plots from recorded bags.
    Analyze(analyze::AnalyzeArgs),
    /// Step-response identification of the controller model's time constants.
    Identify(identify::IdentifyArgs),
    /// Trajectory tools.
    #[command(subcommand)]
    Trajectory(trajectory::TrajectoryCommand),
    /// Run one service as its own process (what `run --transport` starts for you).
    Service(service::ServiceArgs),
    /// A zenoh router: the meeting point of services on several machines or containers.
    Router(router::RouterArgs),
    /// Make a CA and one key and certificate per service and for the router (mutual TLS).
    Certs(secure::CertsArgs),
    /// Print the router's access-control policy, derived from the topic table.
    Acl(secure::AclArgs),
    /// Print the run configuration `run` would use (the file `service --config` reads).
    Config(run::ConfigArgs),
    /// Topic tools like `ros2 topic`: list, echo, hz, delay (listening only).
    #[command(subcommand)]
    Topic(topic::TopicCommand),
    /// Several vehicles at once, each its own pipeline and bag, and their summary.
    Fleet(fleet::FleetArgs),
    /// Write the Docker Swarm stack of compose.yaml, its run file and identities.
    Swarm(swarm::SwarmArgs),
    /// A Foxglove live view of a running flight (listening only).
    View(view::ViewArgs),
    /// ROS 2: a flight's topics for ROS 2 nodes over rmw_zenoh, and the flatflow_msgs package.
    #[command(subcommand)]
    Ros2(ros2::Ros2Command),
    /// Republish a bag's topics over iceoryx2 or zenoh, or serve bags to Foxglove's play bar.
    Replay(replay::ReplayArgs),
    /// What-if: fly a recorded flight again with a changed configuration, both in Foxglove.
    Review(review::ReviewArgs),
    /// Re-run one service on a bag's recorded inputs and compare its outputs.
    Resim(resim::ResimArgs),
    /// Fly FMPC on the training trajectories and extract the learning dataset from the bags.
    Collect(collect::CollectArgs),
    /// Train the DNN or DenseNet reference shaper and export it to ONNX.
    #[cfg(feature = "lab")]
    Train(train::TrainArgs),
    /// Train the DNN or DenseNet reference shaper (needs the `lab` feature).
    #[cfg(not(feature = "lab"))]
    Train(LabOnly),
    /// The experiment grid under several conditions (wind, perturbed vehicles) with a summary.
    Study(study::StudyArgs),
    /// Training-seed study: K models per architecture, intervals and tests, unseen trajectories.
    #[cfg(feature = "lab")]
    Seeds(seeds::SeedsArgs),
    /// Training-seed study (needs the `lab` feature).
    #[cfg(not(feature = "lab"))]
    Seeds(LabOnly),
    /// Benchmarks: flights as users run them, written as JSON, SVG and BENCHMARKS.md tables.
    Bench(flatflow_bench::BenchArgs),
}

/// A lab subcommand in a binary built without the `lab` feature: its arguments, unread.
#[cfg(not(feature = "lab"))]
#[derive(Debug, clap::Args)]
struct LabOnly {
    #[arg(trailing_var_arg = true, allow_hyphen_values = true, hide = true)]
    args: Vec<String>,
}

/// Training pulls in candle, which the main job does not need, so it is a build feature.
#[cfg(not(feature = "lab"))]
fn lab_only(command: &str) -> Result<()> {
    anyhow::bail!(
        "`flatflow {command}` needs a binary built with the `lab` feature (training with candle): \
         `scripts/flatflow {command} ...` builds it so, or `cargo build --features lab`"
    )
}

pub(crate) use flatflow_runtime::progress::Bar;

/// Writes a Foxglove layout (pretty JSON) to `file`.
fn write_layout(file: &std::path::Path, layout: &serde_json::Value) -> Result<()> {
    use anyhow::Context;
    let text = serde_json::to_string_pretty(layout)? + "\n";
    std::fs::write(file, text).with_context(|| format!("writing the layout {}", file.display()))?;
    eprintln!(
        "Foxglove layout: {} (Layouts > Import from file)",
        file.display()
    );
    Ok(())
}

/// Dispatches a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run(a) => run::main(a),
        Command::Experiment(a) => experiment::main(a),
        Command::Analyze(a) => analyze::main(a),
        Command::Identify(a) => identify::main(a),
        Command::Trajectory(c) => trajectory::main(c),
        Command::Service(a) => service::main(a),
        Command::Router(a) => router::main(a),
        Command::Certs(a) => secure::certs(a),
        Command::Acl(a) => secure::acl(a),
        Command::Collect(a) => collect::main(a),
        #[cfg(feature = "lab")]
        Command::Train(a) => train::main(a),
        #[cfg(not(feature = "lab"))]
        Command::Train(_) => lab_only("train"),
        Command::Config(a) => run::print_config(a),
        Command::Fleet(a) => fleet::main(a),
        Command::Swarm(a) => swarm::main(a),
        Command::Topic(c) => topic::main(c),
        Command::Replay(a) => replay::main(a),
        Command::Review(a) => review::main(a),
        Command::View(a) => view::main(a),
        Command::Ros2(c) => ros2::main(c),
        Command::Resim(a) => resim::main(a),
        Command::Study(a) => study::main(a),
        #[cfg(feature = "lab")]
        Command::Seeds(a) => seeds::main(a),
        #[cfg(not(feature = "lab"))]
        Command::Seeds(_) => lab_only("seeds"),
        Command::Bench(a) => bench::main(a),
    }
}

impl Cli {
    /// Whether this is a router with an access policy, whose denials are to be heard.
    pub fn is_secure_router(&self) -> bool {
        matches!(&self.command, Command::Router(r) if r.tls.is_some())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_range_timing_is_an_error_not_clamped() {
        let lines = [
            "flatflow run --timeout 0",
            "flatflow run --speed 1e9",
            "flatflow run --timeout nan",
        ];
        for line in lines {
            let cli = Cli::try_parse_from(line.split_whitespace()).unwrap();
            let Command::Run(a) = cli.command else {
                panic!("{line} parses as run")
            };
            let e = a.timing.options().unwrap_err().to_string();
            assert!(e.contains("must be between"), "{line}: {e}");
        }
        let ok = Cli::try_parse_from(["flatflow", "run", "--timeout", "5"]).unwrap();
        let Command::Run(a) = ok.command else {
            panic!()
        };
        assert!(a.timing.options().is_ok());
    }

    #[test]
    fn parses_the_documented_examples() {
        let ok = [
            "flatflow run --controller fmpc --constrained --trajectory 3 --seed 1 --bag bags/t3.mcap",
            "flatflow run --json",
            "flatflow experiment --trials 1",
            "flatflow analyze bags/a.mcap bags/b.mcap --sample-hz 7",
            "flatflow identify",
            "flatflow trajectory check 3",
            "flatflow experiment --methods fmpc,fmpc-c-densenet --extra-models models/broad --transport inproc",
            "flatflow study config/studies/robustness.toml --only calm,gains --trials 1",
            "flatflow seeds --k 10 --flight-seeds 3",
            "flatflow seeds --report-only",
            "flatflow train --arch dnn --seed 3 --split-seed 1",
            "flatflow ros2 bridge --transport zenoh --mode client --connect tcp/127.0.0.1:7447",
            "flatflow ros2 bridge --transport zenoh --namespace v1 --domain 3 --accept reference",
            "flatflow ros2 package --out /tmp/flatflow_msgs",
            "flatflow ros2 check ros2/flatflow_msgs",
        ];
        for line in ok {
            Cli::try_parse_from(line.split_whitespace()).unwrap_or_else(|e| panic!("{line}: {e}"));
        }
        assert!(Cli::try_parse_from(["flatflow", "run", "--controller", "lqr"]).is_err());
        for bad in [
            ["--realtime", "--rt-priority", "0"],
            ["--realtime", "--rt-priority", "100"],
        ] {
            assert!(Cli::try_parse_from(["flatflow", "run"].into_iter().chain(bad)).is_err());
        }
        assert!(
            Cli::try_parse_from(["flatflow", "run", "--rt-priority", "10"]).is_err(),
            "a priority needs --realtime"
        );
        Cli::try_parse_from(["flatflow", "run", "--realtime", "--rt-priority", "10"]).unwrap();
        assert!(
            Cli::try_parse_from(["flatflow", "analyze"]).is_err(),
            "analyze needs a bag"
        );
    }
}
