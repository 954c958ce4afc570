//! One flight flown, analysed and summed up: what `flatflow run` does and prints.

use crate::flight::{fly_watched, Flying};
use crate::process::Transport;
use crate::watching::Live;
use crate::Result;
use flatflow_analysis::{report_run, RunMetrics};
use flatflow_core::config::RunConfig;
use std::fmt;
use std::path::{Path, PathBuf};

/// A flight flown and analysed.
#[derive(Debug, Clone)]
pub struct Flown {
    /// Its bag.
    pub bag: PathBuf,
    /// How its services talked.
    pub transport: Transport,
    /// Control ticks recorded.
    pub ticks: u64,
    /// Simulated time of those ticks, s.
    pub sim_s: f64,
    /// Wall time of the flight, s.
    pub wall_s: f64,
    /// Its tracking error and what else the bag says.
    pub metrics: RunMetrics,
    /// Its report (report.md).
    pub report: PathBuf,
}

/// Flies `cfg` into `bag` as `how` says, `live` watching, then writes its report into
/// `report_dir` (default: next to the bag, `<bag>-report/`).
pub fn fly_and_report(
    cfg: &RunConfig,
    bag: &Path,
    how: &Flying<'_>,
    live: &Live,
    report_dir: Option<&Path>,
) -> Result<Flown> {
    let wall_s = fly_watched(cfg, bag, how, live)?;
    let title = format!("{} on {}", cfg.label, cfg.trajectory.name);
    let (analysis, report) = report_run(bag, report_dir, &title)?;
    let ticks = analysis.metrics.controller_ticks as u64;
    Ok(Flown {
        bag: bag.to_owned(),
        transport: how.transport,
        ticks,
        sim_s: ticks as f64 / cfg.controller.rate_hz,
        wall_s,
        metrics: analysis.metrics,
        report,
    })
}

impl Flown {
    /// Simulated seconds per wall second.
    pub fn realtime_factor(&self) -> f64 {
        self.sim_s / self.wall_s.max(1e-9)
    }

    /// The summary as JSON (`flatflow run --json`).
    pub fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "bag": self.bag, "transport": self.transport.name(), "ticks": self.ticks,
            "sim_s": self.sim_s, "wall_s": self.wall_s, "realtime_factor": self.realtime_factor(),
            "metrics": self.metrics, "report": self.report,
        })
    }
}

/// What `run` says about the transport it used and who could have joined it.
fn transport_note(t: Transport) -> &'static str {
    match t {
        Transport::Inproc => "inproc (threads of this process)",
        Transport::Iceoryx2 => "iceoryx2 (shared memory on this host; any process of this Unix user can join)",
        Transport::Zenoh => "zenoh, plain TCP on the loopback, unauthenticated (secure mode: a router and --tls clients, README)",
    }
}

/// The summary for a person: a labelled line each for the bag, the transport, the flight,
/// the method, the error, the fallbacks and the report.
impl fmt::Display for Flown {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let m = &self.metrics;
        writeln!(f, "bag        {}", self.bag.display())?;
        writeln!(f, "transport  {}", transport_note(self.transport))?;
        writeln!(
            f,
            "flight     {:.1} s simulated in {:.2} s ({:.0}x real time), {} ticks",
            self.sim_s,
            self.wall_s,
            self.realtime_factor(),
            self.ticks
        )?;
        writeln!(
            f,
            "method     {} on {} (seed {})",
            m.label, m.trajectory, m.seed
        )?;
        writeln!(
            f,
            "RMS error  {:.4} m at 7 Hz, {:.4} m over all samples, max {:.4} m",
            m.rms_7hz, m.rms_all, m.max_error
        )?;
        writeln!(f, "fallbacks  {}", m.fallbacks)?;
        writeln!(f, "report     {}", self.report.display())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flatflow_analysis::AnalyzeOptions;

    /// The short fixture trajectory's lock-step flight, flown in-process and analysed.
    fn flown(dir: &Path) -> Flown {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let choice = crate::setup::RunChoice {
            trajectory: root.join("tests/fixtures/short.toml").display().to_string(),
            ..Default::default()
        };
        let cfg = crate::setup::build(&choice).unwrap();
        let how = Flying::new(Transport::Inproc, Default::default());
        let bag = dir.join("a.mcap");
        fly_and_report(&cfg, &bag, &how, &Live::default(), Some(&dir.join("r"))).unwrap()
    }

    #[test]
    fn a_flown_flight_is_summed_up_as_text_and_json_with_the_same_numbers() {
        let dir = tempfile::tempdir().unwrap();
        let f = flown(dir.path());
        let again = flatflow_analysis::analyze_bag(&f.bag, &AnalyzeOptions::default()).unwrap();
        assert_eq!(f.metrics, again.metrics, "the bag's own analysis");
        assert!(f.ticks > 0 && f.report.exists());
        let text = f.to_string();
        let labels: Vec<&str> = text.lines().filter_map(|l| l.split(' ').next()).collect();
        let want = [
            "bag",
            "transport",
            "flight",
            "method",
            "RMS",
            "fallbacks",
            "report",
        ];
        assert_eq!(labels, want, "{text}");
        assert!(text.contains(&format!("{} ticks", f.ticks)), "{text}");
        assert!(text.contains("inproc (threads of this process)"), "{text}");
        let j = f.json();
        assert_eq!(j["transport"], "inproc");
        assert_eq!(j["ticks"], f.ticks);
        assert_eq!(j["metrics"]["rms_7hz"], f.metrics.rms_7hz);
        let factor = j["realtime_factor"].as_f64().unwrap();
        assert!((factor - f.sim_s / f.wall_s).abs() < 1e-9 * factor);
    }
}
