//! Analysed runs as terminal text: the tables `flatflow analyze` prints.

use crate::RunMetrics;
use std::fmt::Write;

/// One line per run (method, trajectory, seed, the sampled and all-samples RMS, the largest
/// error), under a header; a cut bag is flagged. Every line ends with a newline.
pub fn metrics_table<'a>(runs: impl IntoIterator<Item = &'a RunMetrics>) -> String {
    let mut s = format!(
        "{:<24} {:<10} {:>5} {:>10} {:>10} {:>10}\n",
        "method", "trajectory", "seed", "rms@7Hz", "rms(all)", "max"
    );
    for m in runs {
        let cut = if m.truncated { " (truncated bag)" } else { "" };
        let _ = writeln!(
            s,
            "{:<24} {:<10} {:>5} {:>10.4} {:>10.4} {:>10.4}{cut}",
            m.label, m.trajectory, m.seed, m.rms_7hz, m.rms_all, m.max_error
        );
    }
    s
}

/// The per-hop timing of a real-time run after a blank line: p50 / p99 / max, and the mean
/// over the slowest 1 % of ticks (by end to end), which says where their time went. None for
/// a lock-step run.
pub fn realtime_table(m: &RunMetrics) -> Option<String> {
    let t = m.realtime.as_ref()?;
    let mut s = format!(
        "\nreal time, {} on {} (seed {}): {} ticks, {} with their own command applied within the tick, {} on the failsafe; jitter p99 {:.3} ms\n",
        m.label, m.trajectory, m.seed, t.ticks, t.measured_ticks, t.failsafe_ticks, t.jitter_p99_ms
    );
    let _ = writeln!(
        s,
        "{:<12} {:>10} {:>10} {:>10} {:>12}",
        "hop (ms)", "p50", "p99", "max", "slowest 1 %"
    );
    for (hop, h) in &t.hops {
        let _ = writeln!(
            s,
            "{hop:<12} {:>10.3} {:>10.3} {:>10.3} {:>12.3}",
            h.p50_ms, h.p99_ms, h.max_ms, h.slowest_mean_ms
        );
    }
    Some(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{HopStats, RealtimeSummary};

    /// A run's metrics with the given errors, nothing else measured.
    fn metrics(label: &str, rms: f64, truncated: bool) -> RunMetrics {
        RunMetrics {
            bag: "a.mcap".into(),
            label: label.into(),
            trajectory: "test-1".into(),
            seed: 2,
            sample_hz: 7.0,
            rms_7hz: rms,
            rms_all: rms * 2.0,
            max_error: rms * 3.0,
            samples: 10,
            all_samples: 100,
            duration_s: 10.0,
            evaluated_s: 10.0,
            truncated,
            fallbacks: 0,
            controller_ticks: 100,
            status_counts: Default::default(),
            shaped_windows: 0,
            shaper_fallbacks: 0,
            solve_time: None,
            realtime: None,
        }
    }

    #[test]
    fn the_metrics_table_has_a_line_per_run_and_flags_a_cut_bag() {
        let runs = [metrics("FMPC", 0.05, false), metrics("PD", 0.125, true)];
        let t = metrics_table(&runs);
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines.len(), 3, "{t}");
        assert!(
            lines[0].starts_with("method") && lines[0].ends_with("max"),
            "{t}"
        );
        let words: Vec<&str> = lines[2].split_whitespace().collect();
        assert_eq!(
            words[..6],
            ["PD", "test-1", "2", "0.1250", "0.2500", "0.3750"]
        );
        assert!(lines[2].ends_with(" (truncated bag)") && !lines[1].contains("truncated"));
        assert!(t.ends_with('\n'));
    }

    #[test]
    fn only_a_real_time_run_has_a_hop_table() {
        let mut m = metrics("FMPC", 0.05, false);
        assert_eq!(realtime_table(&m), None);
        let hop = HopStats {
            p50_ms: 1.0,
            p99_ms: 2.5,
            max_ms: 4.0,
            slowest_mean_ms: 3.0,
        };
        m.realtime = Some(RealtimeSummary {
            ticks: 100,
            measured_ticks: 98,
            failsafe_ticks: 1,
            hops: vec![("estimator".into(), hop), ("end to end".into(), hop)],
            jitter_p99_ms: 0.25,
        });
        let t = realtime_table(&m).unwrap();
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines[0], "", "a blank line first");
        assert!(
            lines[1].contains("100 ticks, 98 with their own command"),
            "{t}"
        );
        assert!(
            lines[1].ends_with("1 on the failsafe; jitter p99 0.250 ms"),
            "{t}"
        );
        assert_eq!(lines.len(), 3 + 2, "{t}");
        let words: Vec<&str> = lines[4].split_whitespace().collect();
        assert_eq!(
            words,
            ["end", "to", "end", "1.000", "2.500", "4.000", "3.000"]
        );
    }
}
