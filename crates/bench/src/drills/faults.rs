//! The drills' records (one JSON line per drill and run, as tests/docker/drills.rs writes
//! them: the drill, its figures, and the bounds its test asserts on some of them) and the
//! fault report they make, docs/faults.md.

use flatflow_analysis::table::{escape_cell, Align, Table};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::collections::BTreeMap;

/// One drill's figures in one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// The drill, in words.
    pub drill: String,
    /// Its figures by name.
    pub figures: Map<String, Value>,
    /// The range each bounded figure must lie in, by the figure's name.
    pub bounds: BTreeMap<String, Bound>,
}

/// A figure's bounds, both included.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bound {
    /// At least this.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    /// At most this.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
}

/// Figures that are lists, not table rows.
const NOT_ROWS: [&str; 2] = ["ticks", "lost_per_topic"];

/// Table names of figures whose key does not say it well enough.
const NAMES: [(&str, &str); 6] = [
    ("fault_tick", "fault at tick"),
    ("ticks_fault_to_failsafe", "ticks fault to failsafe"),
    ("failsafe_ticks", "failsafe ticks"),
    ("repair_to_control_s", "repair to control, s"),
    ("messages_lost", "messages lost"),
    ("logger_exit", "logger exit status"),
];

impl Record {
    /// The bounds this run missed, in words (empty: every bound met).
    pub fn missed(&self) -> Vec<String> {
        self.bounds
            .iter()
            .filter_map(|(key, b)| {
                let figure = self.figures.get(key);
                let inside = figure.and_then(Value::as_f64).is_some_and(|v| {
                    b.min.is_none_or(|lo| v >= lo) && b.max.is_none_or(|hi| v <= hi)
                });
                let shown = figure.map_or("none".into(), value_text);
                (!inside).then(|| format!("{} {shown}, bound {}", figure_name(key), b.text()))
            })
            .collect()
    }
}

impl Bound {
    /// `0 to 4`, `at most 3`, `at least 0`.
    pub fn text(&self) -> String {
        match (self.min, self.max) {
            (Some(lo), Some(hi)) => format!("{lo} to {hi}"),
            (None, Some(hi)) => format!("at most {hi}"),
            (Some(lo), None) => format!("at least {lo}"),
            (None, None) => "none".into(),
        }
    }
}

/// The records of JSON lines (blank lines skipped); an error names the line that is not one.
pub fn parse(text: &str) -> Result<Vec<Record>, String> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| serde_json::from_str(l).map_err(|e| format!("line {}: {e}", i + 1)))
        .collect()
}

/// The records per drill, drills in the order they first appear, runs in order.
pub fn by_drill(records: &[Record]) -> Vec<(&str, Vec<&Record>)> {
    let mut drills: Vec<(&str, Vec<&Record>)> = Vec::new();
    for r in records {
        match drills.iter_mut().find(|(d, _)| *d == r.drill) {
            Some((_, runs)) => runs.push(r),
            None => drills.push((r.drill.as_str(), vec![r])),
        }
    }
    drills
}

/// A figure's name in the tables.
pub fn figure_name(key: &str) -> String {
    NAMES
        .iter()
        .find(|(k, _)| *k == key)
        .map_or_else(|| key.replace('_', " "), |(_, name)| (*name).to_owned())
}

/// docs/faults.md: how the drills run and what they measure, then per drill a table of every
/// figure with the value of each run.
pub fn report(command: &str, machine: &str, records: &[Record]) -> String {
    let mut text = PROSE
        .replace("{command}", command)
        .replace("{machine}", machine);
    for (drill, runs) in by_drill(records) {
        text += &format!("\n## {drill}\n\n{} runs.\n\n", runs.len());
        let mut table = Table::new([("figure", Align::Left), ("runs", Align::Left)]);
        let keys = runs[0]
            .figures
            .keys()
            .filter(|k| !NOT_ROWS.contains(&k.as_str()));
        for key in keys {
            table.row([figure_name(key), cell(&runs, key)]);
        }
        text += &table.finish();
        let lost = runs
            .iter()
            .find_map(|r| match r.figures.get("lost_per_topic") {
                Some(Value::Array(topics)) if !topics.is_empty() => Some(topics),
                _ => None,
            });
        if let Some(topics) = lost {
            let topics: Vec<String> = topics.iter().map(value_text).collect();
            text += &format!(
                "\nLost per topic (first run with a loss): {}.\n",
                topics.join(", ")
            );
        }
    }
    text
}

/// A figure's value in each run, in order (`-` where a run lacks it).
fn cell(runs: &[&Record], key: &str) -> String {
    let values: Vec<String> = runs
        .iter()
        .map(|r| r.figures.get(key).map_or("-".into(), value_text))
        .collect();
    escape_cell(&values.join(", "))
}

fn value_text(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Null => "-".into(),
        other => other.to_string(),
    }
}

/// What the drills do and how their figures are measured; {command} and {machine} filled in.
const PROSE: &str = r#"# Fault drills

Produced by `{command}`. Machine: {machine}.

The drills of `tests/docker/drills.rs` (compose) and `tests/docker/swarm.rs` (the swarm
stack on two Docker engines, the vehicle's in a network namespace; names starting with
`swarm:`), each on the default flight in real time (`FLATFLOW_REALTIME=true`: FMPC on test
trajectory 1, 176 ticks of 100 ms, plant failsafe after `--max-command-age` 3 ticks without
a fresh command), with real containers and the docker commands a user would type. The same
drills run in the README's test command, which asserts their bounds (in ticks and messages)
on every submission.

How the figures are measured: the plant logs the Unix time of tick 0; the test notes the
Unix time of each docker command, so a fault and its repair land on a (fractional) tick.
From the plant's own account of its failsafe gaps (its log; the bag's `/plant/realtime`
records, one per tick, must agree where they reached the logger): *ticks fault to failsafe*
is the first failsafe tick minus the fault's tick; *failsafe ticks* the length of the one contiguous
failsafe gap; *repair to control* the time from the repair command to the first tick after
the gap (normal control). *Messages lost* are what the publishers' end-of-run reports
counted and the bag does not hold. Bounds asserted by the tests: failsafe within 3 + 1
ticks of the fault (one more for the router restart, whose fault is noted when the command is
issued: the router stops up to a tick later), normal control within 30 ticks (3 s) of the repair and to the end of the
flight, the plant's container exits 0; for the logger kill, the cut bag opens with
`flatflow` (`Bag::open`, `flatflow analyze`) and with the reference Python MCAP library
(`tests/oracles/mcap_count.py`, record by record up to the cut, as `mcap recover` keeps), both read
the same messages, and the loss is at most one flush interval (the bag writer flushes every
2 s of log time: 20 ticks) plus three ticks of messages. For the vehicle node drained,
*ticks lost before the drain* counts the `/plant/realtime` records missing before the
drain's tick, *plant tasks pending* and *on ground* say what swarm did with the plant's
replacement (it may not move to the ground node), and the logger must finish the bag within
150 ticks (its 10 s silence limit, the 2 s shortfall wait, 3 s of shutdown).

Each cell: the value of every run, in order. For the logger kill, *messages lost estimate*
is the pipeline's per-tick message rate (from the bag) times the ticks between the last
flushed message and the kill; the bag's messages include the logger's derived `/tf` and
`/viz` channels, which *messages recorded* (pipeline topics only) leaves out. What a
restarted router or a cut link drops, the logger asks the publishers for again (in real
time they keep their last 1024 messages: zenoh-ext's advanced publisher and subscriber),
so the router and network drills also bound *messages lost* to 0 and the logger exits 0.
"#;

#[cfg(test)]
mod tests {
    use super::*;

    /// Two runs of two drills, interleaved as the test runs write them, the second run of
    /// the router drill past its bound and without one figure.
    const FIXTURE: &str = r#"{"drill":"router restarted","figures":{"fault_tick":40.0,"logger_exit":1,"lost_per_topic":[],"ticks_fault_to_failsafe":4.0},"bounds":{"ticks_fault_to_failsafe":{"min":0.0,"max":5.0}}}
{"drill":"logger killed (SIGKILL)","figures":{"kill_tick":61.5,"messages_lost_estimate":55.0},"bounds":{"messages_lost_estimate":{"max":480.0}}}

{"drill":"router restarted","figures":{"fault_tick":40.1,"lost_per_topic":["/plant/clock: 163 of 177","/plant/realtime: 162 of 176"],"ticks_fault_to_failsafe":5.5},"bounds":{"ticks_fault_to_failsafe":{"min":0.0,"max":5.0}}}
{"drill":"logger killed (SIGKILL)","figures":{"kill_tick":61.9,"messages_lost_estimate":69.0},"bounds":{"messages_lost_estimate":{"max":480.0}}}
"#;

    #[test]
    fn records_are_grouped_per_drill_in_order_of_appearance() {
        let records = parse(FIXTURE).unwrap();
        let drills = by_drill(&records);
        let names: Vec<&str> = drills.iter().map(|(d, _)| *d).collect();
        assert_eq!(names, ["router restarted", "logger killed (SIGKILL)"]);
        assert_eq!(drills[0].1[1].figures["fault_tick"], 40.1);
    }

    #[test]
    fn a_run_past_a_bound_or_without_the_figure_misses_it() {
        let records = parse(FIXTURE).unwrap();
        assert!(records[0].missed().is_empty());
        assert_eq!(
            records[2].missed(),
            ["ticks fault to failsafe 5.5, bound 0 to 5"]
        );
        let mut r = records[1].clone();
        r.figures.remove("messages_lost_estimate");
        assert_eq!(
            r.missed(),
            ["messages lost estimate none, bound at most 480"]
        );
    }

    #[test]
    fn the_report_tables_every_figure_of_every_run() {
        let records = parse(FIXTURE).unwrap();
        let md = report("flatflow bench drills --runs 2", "2 cores", &records);
        assert!(md.starts_with(
            "# Fault drills\n\nProduced by `flatflow bench drills --runs 2`. Machine: 2 cores.\n\n"
        ));
        assert!(md.contains("(`tests/oracles/mcap_count.py`, record by record"));
        let router = "the logger exits 0.\n\n## router restarted\n\n2 runs.\n\n\
            | figure | runs |\n|---|---|\n\
            | fault at tick | 40.0, 40.1 |\n\
            | logger exit status | 1, - |\n\
            | ticks fault to failsafe | 4.0, 5.5 |\n\
            \nLost per topic (first run with a loss): /plant/clock: 163 of 177, /plant/realtime: 162 of 176.\n";
        assert!(md.contains(router), "{md}");
        let logger = "\n## logger killed (SIGKILL)\n\n2 runs.\n\n\
            | figure | runs |\n|---|---|\n\
            | kill tick | 61.5, 61.9 |\n\
            | messages lost estimate | 55.0, 69.0 |\n";
        assert!(md.ends_with(logger), "{md}");
    }

    #[test]
    fn a_line_that_is_not_a_record_is_named() {
        let err = parse("\n{\"drill\": \"x\", \"figures\": {}}\n").unwrap_err();
        assert!(err.starts_with("line 2: missing field `bounds`"), "{err}");
        assert!(parse("not json").unwrap_err().starts_with("line 1: "));
    }
}
