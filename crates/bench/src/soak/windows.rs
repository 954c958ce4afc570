//! A long flight's `/plant/realtime` records cut into windows of flight time: per window the
//! latency to the plant and end to end (analysis's real-time summary of its records), the
//! failsafe ticks and the CPU time stolen; and the first failsafe ticks.

use crate::judge::{hop, END_TO_END, TO_THE_PLANT};
use flatflow_analysis::{realtime_summary, HopStats};
use flatflow_msgs::RealtimeDiag;
use serde::Serialize;
use std::collections::BTreeMap;

/// One window of the flight.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Window {
    /// Start, minutes of flight time.
    pub from_min: f64,
    /// End, minutes.
    pub to_min: f64,
    /// From its start to its last tick, s.
    pub flown_s: f64,
    /// The last window, cut short by the flight's end (under 90 % of it flown).
    pub partial: bool,
    /// Ticks recorded in it.
    pub ticks: usize,
    /// Ticks whose own command was applied within the tick: the latencies are of these.
    pub measured_ticks: usize,
    /// Ticks flown on the failsafe hover.
    pub failsafe_ticks: usize,
    /// Measurement published -> command received.
    pub to_the_plant: Option<HopStats>,
    /// Measurement published -> command applied.
    pub end_to_end: Option<HopStats>,
    /// CPU seconds the hypervisor stole between its first and its last tick.
    pub stolen_cpu_s: f64,
}

impl Window {
    /// "0-5", or "30-35 (30 s)" for a window cut short.
    pub fn label(&self) -> String {
        let range = format!("{}-{}", minutes(self.from_min), minutes(self.to_min));
        match self.partial {
            true => format!("{range} ({:.0} s)", self.flown_s),
            false => range,
        }
    }
}

fn minutes(m: f64) -> String {
    match m.fract() == 0.0 {
        true => format!("{m:.0}"),
        false => format!("{m:.1}"),
    }
}

/// The records cut into windows of `window_s` by their stamp (windows without a record
/// left out), with the stolen CPU time from `steal`: (Unix ns, CPU-s since boot) samples in
/// time order.
pub fn windows(diags: &[RealtimeDiag], window_s: f64, steal: &[(u64, f64)]) -> Vec<Window> {
    let mut groups: BTreeMap<u64, Vec<RealtimeDiag>> = BTreeMap::new();
    for d in diags {
        let k = (d.header.stamp_ns as f64 * 1e-9 / window_s) as u64;
        groups.entry(k).or_default().push(*d);
    }
    let last = groups.keys().next_back().copied();
    groups
        .into_iter()
        .map(|(k, ds)| window(k, &ds, window_s, steal, Some(k) == last))
        .collect()
}

/// Window `k` of its records `ds` (at least one), the summary analysis makes of a flight.
fn window(k: u64, ds: &[RealtimeDiag], window_s: f64, steal: &[(u64, f64)], last: bool) -> Window {
    let rt = realtime_summary(ds).expect("a window has a record");
    let from_s = k as f64 * window_s;
    let last_s = ds.iter().map(|d| d.header.stamp_ns).max().unwrap_or(0) as f64 * 1e-9;
    let walls = ds.iter().map(|d| d.measurement_wall_ns);
    let (first_wall, last_wall) = (walls.clone().min().unwrap_or(0), walls.max().unwrap_or(0));
    let flown_s = last_s - from_s;
    Window {
        from_min: from_s / 60.0,
        to_min: (from_s + window_s) / 60.0,
        flown_s,
        partial: last && flown_s < 0.9 * window_s,
        ticks: rt.ticks,
        measured_ticks: rt.measured_ticks,
        failsafe_ticks: rt.failsafe_ticks,
        to_the_plant: hop(&rt, TO_THE_PLANT),
        end_to_end: hop(&rt, END_TO_END),
        stolen_cpu_s: stolen_between(steal, first_wall, last_wall),
    }
}

/// CPU seconds stolen from `from_ns` to `to_ns` (Unix): from the sample at or before the
/// start to the one at or after the end (the nearest there is where none is), so that the
/// window is covered.
pub fn stolen_between(samples: &[(u64, f64)], from_ns: u64, to_ns: u64) -> f64 {
    let start = samples
        .iter()
        .rev()
        .find(|s| s.0 <= from_ns)
        .or(samples.first());
    let end = samples.iter().find(|s| s.0 >= to_ns).or(samples.last());
    match (start, end) {
        (Some(a), Some(b)) => (b.1 - a.1).max(0.0),
        _ => 0.0,
    }
}

/// A failsafe tick and the age of the command it had.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Failsafe {
    /// The tick.
    pub tick: u64,
    /// Ticks since the newest applied command.
    pub command_age_ticks: u32,
}

/// The first `n` failsafe ticks of `diags`.
pub fn failsafe_ticks(diags: &[RealtimeDiag], n: usize) -> Vec<Failsafe> {
    (diags.iter())
        .filter(|d| d.failsafe == 1)
        .take(n)
        .map(|d| Failsafe {
            tick: d.tick,
            command_age_ticks: d.command_age_ticks,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use flatflow_msgs::SeqStamp;

    /// Tick `tick` at 10 Hz, its measurement at 1000 s + its stamp (Unix), its command
    /// received after `received_us` and applied as received (0: no command, failsafe).
    fn diag(tick: u64, received_us: i64) -> RealtimeDiag {
        let stamp_ns = tick * 100_000_000;
        let ns = received_us * 1000;
        RealtimeDiag {
            header: SeqStamp::at(stamp_ns),
            tick,
            measurement_wall_ns: 1_000_000_000_000 + stamp_ns,
            flat_published_ns: ns / 4,
            command_published_ns: ns / 2,
            command_received_ns: ns,
            command_applied_ns: ns,
            command_age_ticks: if ns == 0 { 4 } else { 0 },
            failsafe: u8::from(ns == 0),
            ..Default::default()
        }
    }

    #[test]
    fn ticks_fall_into_windows_of_their_stamp_and_the_last_is_cut_short() {
        // 10 s windows at 10 Hz: ticks 0..=99 in the first, 100..=124 in the second.
        let mut diags: Vec<RealtimeDiag> = (0..125).map(|t| diag(t, 300)).collect();
        diags[5] = diag(5, 900);
        diags[110] = diag(110, 0);
        let w = windows(&diags, 10.0, &[]);
        assert_eq!(w.len(), 2);
        assert_eq!(
            (w[0].ticks, w[0].measured_ticks, w[0].failsafe_ticks),
            (100, 100, 0)
        );
        assert_eq!(
            (w[1].ticks, w[1].measured_ticks, w[1].failsafe_ticks),
            (25, 24, 1)
        );
        let e = w[0].end_to_end.unwrap();
        assert!(
            (e.p50_ms - 0.3).abs() < 1e-12 && (e.max_ms - 0.9).abs() < 1e-12,
            "{e:?}"
        );
        assert!(
            (e.p99_ms - 0.3).abs() < 1e-12,
            "the 99th of 100 is not the slowest"
        );
        assert_eq!(w[0].to_the_plant, w[0].end_to_end);
        assert!(!w[0].partial && w[1].partial);
        assert_eq!(w[0].label(), "0-0.2");
        assert_eq!(w[1].label(), "0.2-0.3 (2 s)");
    }

    #[test]
    fn five_minute_windows_are_labelled_in_whole_minutes() {
        // One tick per 10 s, for 12 min: windows 0-5, 5-10, 10-15 (cut short at 11.8 min).
        let diags: Vec<RealtimeDiag> = (0..72).map(|t| diag(t * 100, 300)).collect();
        let labels: Vec<String> = windows(&diags, 300.0, &[])
            .iter()
            .map(Window::label)
            .collect();
        assert_eq!(labels, ["0-5", "5-10", "10-15 (110 s)"]);
    }

    #[test]
    fn the_steal_of_a_window_covers_it() {
        let s = [(100, 1.0), (200, 1.5), (300, 4.0), (400, 4.5)];
        assert_eq!(
            stolen_between(&s, 150, 250),
            3.0,
            "from the sample at 100 to that at 300"
        );
        assert_eq!(
            stolen_between(&s, 200, 300),
            2.5,
            "samples on the ends are the ends"
        );
        assert_eq!(
            stolen_between(&s, 50, 500),
            3.5,
            "beyond the samples: the nearest"
        );
        assert_eq!(stolen_between(&[], 0, 1), 0.0);
    }

    #[test]
    fn the_first_failsafe_ticks_are_kept_with_their_commands_age() {
        let diags = [diag(0, 0), diag(1, 400), diag(2, 0), diag(3, 0)];
        let f = failsafe_ticks(&diags, 2);
        let ticks: Vec<(u64, u32)> = f.iter().map(|f| (f.tick, f.command_age_ticks)).collect();
        assert_eq!(ticks, [(0, 4), (2, 4)]);
    }
}
