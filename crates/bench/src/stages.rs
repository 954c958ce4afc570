//! Where a lock-step tick's wall time goes, from the services' own `stage times` lines
//! (`flatflow_service::stages`: each service's lifetime, and its time waiting in a receive,
//! in the plausibility checks, publishing and, the logger, recording), summed over a
//! benchmark's flights and divided by their control ticks.

use flatflow_analysis::table::Table;
use std::collections::BTreeMap;

/// The environment that makes the services log their stage times (and only warnings else).
pub const RUST_LOG: &str = "warn,flatflow::stages=info";

/// The stages of a line, in the table's order.
const STAGES: [&str; 4] = ["waiting_us", "checking_us", "publishing_us", "recording_us"];

/// One service's times, µs, summed over flights.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Times {
    /// Lifetime.
    pub lifetime_us: u64,
    /// Per stage, in [`STAGES`] order.
    pub stages_us: [u64; 4],
}

/// Stage times per service, summed over flights, and the ticks flown.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct StageTimes {
    /// Per service.
    pub services: BTreeMap<String, Times>,
    /// Control ticks of the flights summed.
    pub ticks: u64,
}

impl StageTimes {
    /// Adds the `stage times` lines found in `log` (other lines are ignored), of a flight of
    /// `ticks` control ticks.
    pub fn add(&mut self, log: &str, ticks: u64) {
        self.ticks += ticks;
        for fields in log.lines().filter_map(fields) {
            let Some(service) = fields.get("service") else {
                continue;
            };
            let num = |k: &str| {
                fields
                    .get(k)
                    .and_then(|v| v.parse::<u64>().ok())
                    .unwrap_or(0)
            };
            let t = self.services.entry(service.clone()).or_default();
            t.lifetime_us += num("lifetime_us");
            for (i, k) in STAGES.iter().enumerate() {
                t.stages_us[i] += num(k);
            }
        }
    }

    /// Rows of a table (see [`table`]): per service, µs per tick in each stage and in the
    /// rest of its lifetime, each row's label `label/service`.
    pub fn rows(&self, label: &str) -> Vec<Vec<String>> {
        let per_tick = |us: u64| format!("{:.1}", us as f64 / self.ticks.max(1) as f64);
        (self.services.iter())
            .map(|(service, t)| {
                let rest = t.lifetime_us.saturating_sub(t.stages_us.iter().sum());
                let mut cells = vec![format!("{label}/{service}")];
                cells.extend(t.stages_us.iter().map(|&us| per_tick(us)));
                cells.extend([per_tick(rest), per_tick(t.lifetime_us)]);
                cells
            })
            .collect()
    }
}

/// The table of `rows` ([`StageTimes::rows`]).
pub fn table(rows: impl IntoIterator<Item = Vec<String>>) -> String {
    let columns = [
        "waiting",
        "checks",
        "publishing",
        "recording",
        "the rest",
        "lifetime",
    ];
    let mut table = Table::numeric("µs per tick in: transport/service", columns);
    for r in rows {
        table.row(r);
    }
    table.finish()
}

/// The `key=value` fields of a `stage times` line (quotes dropped); none for other lines.
fn fields(line: &str) -> Option<BTreeMap<String, String>> {
    let (_, rest) = line.split_once("stage times")?;
    let pairs = rest.split_whitespace().filter_map(|w| w.split_once('='));
    Some(
        pairs
            .map(|(k, v)| (k.to_owned(), v.trim_matches('"').to_owned()))
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stage_lines_add_up_per_service_and_per_tick() {
        let log = "\
2026-01-01T00:00:00Z  INFO flatflow::stages: stage times service=\"controller\" lifetime_us=1000 waiting_us=600 checking_us=10 publishing_us=90 recording_us=0
2026-01-01T00:00:00Z  WARN something else
  INFO flatflow::stages: stage times service=\"logger\" lifetime_us=1000 waiting_us=100 checking_us=0 publishing_us=0 recording_us=700";
        let mut s = StageTimes::default();
        s.add(log, 10);
        s.add(log, 10);
        let c = &s.services["controller"];
        assert_eq!((c.lifetime_us, c.stages_us), (2000, [1200, 20, 180, 0]));
        assert_eq!(s.ticks, 20);
        let table = table(s.rows("inproc"));
        // Per tick: 1200 µs waiting / 20 ticks = 60.0, the rest (2000 - 1400) / 20 = 30.0.
        assert!(
            table.contains("| inproc/controller | 60.0 | 1.0 | 9.0 | 0.0 | 30.0 | 100.0 |"),
            "{table}"
        );
        assert!(
            table.contains("| inproc/logger | 10.0 | 0.0 | 0.0 | 70.0 | 20.0 | 100.0 |"),
            "{table}"
        );
    }
}
