//! Real-time runs: where the time goes from a tick's measurement to its command's
//! application, per hop, from `/plant/realtime`.

use crate::stats::{nearest_rank, percentile};
use flatflow_msgs::RealtimeDiag;
use serde::Serialize;

/// The hops of a command's way, each from the previous instant: the estimator (measurement
/// published -> flat state published), the controller (-> command published), the transport
/// (-> received by the plant), the plant (-> applied: the plant applies a command from the
/// instant it takes it, so 0 unless a plant records otherwise); then two
/// sums: "to the plant" (measurement published -> command received) and "end to end"
/// (measurement published -> command applied).
pub const HOPS: [&str; 6] = [
    "estimator",
    "controller",
    "transport",
    "plant",
    "to the plant",
    "end to end",
];

/// p50 / p99 / max of one hop, ms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HopStats {
    /// Median (nearest rank).
    pub p50_ms: f64,
    /// 99th percentile (nearest rank).
    pub p99_ms: f64,
    /// Largest.
    pub max_ms: f64,
    /// Mean of this hop over the slowest 1 % of ticks (by end to end, from its 99th
    /// percentile's rank up): compared across the hops, it says which one carries the tail.
    pub slowest_mean_ms: f64,
}

/// The timing of a real-time run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RealtimeSummary {
    /// Ticks recorded.
    pub ticks: usize,
    /// Ticks whose own command was applied within the tick: the hops are measured on these.
    pub measured_ticks: usize,
    /// Ticks flown on the failsafe hover.
    pub failsafe_ticks: usize,
    /// Per hop of [`HOPS`], in that order.
    pub hops: Vec<(String, HopStats)>,
    /// 99th percentile of the measurement's lateness against its schedule, ms.
    pub jitter_p99_ms: f64,
}

/// The per-hop durations of one tick, ms, in [`HOPS`] order (`None`: not measured).
pub fn hop_durations(d: &RealtimeDiag) -> Option<[f64; 6]> {
    let t = [
        0,
        d.flat_published_ns,
        d.command_published_ns,
        d.command_received_ns,
        d.command_applied_ns,
    ];
    if t[1..].contains(&0) {
        return None;
    }
    let ms = |a: i64, b: i64| (b - a) as f64 * 1e-6;
    Some([
        ms(t[0], t[1]),
        ms(t[1], t[2]),
        ms(t[2], t[3]),
        ms(t[3], t[4]),
        ms(t[0], t[3]),
        ms(t[0], t[4]),
    ])
}

/// The ticks from the end to end's 99th percentile's rank up (nearest rank, as
/// [`percentile`]): the slowest 1 %, at least one tick when any was measured.
fn slowest_percent(measured: &[[f64; 6]]) -> Vec<[f64; 6]> {
    if measured.is_empty() {
        return Vec::new();
    }
    let mut by_end_to_end = measured.to_vec();
    by_end_to_end.sort_by(|a, b| a[5].total_cmp(&b[5]));
    by_end_to_end.split_off(nearest_rank(99.0, measured.len()) - 1)
}

/// Summarizes `/plant/realtime`; `None` for a lock-step run (nothing recorded).
pub fn realtime_summary(diags: &[RealtimeDiag]) -> Option<RealtimeSummary> {
    if diags.is_empty() {
        return None;
    }
    let measured: Vec<[f64; 6]> = diags.iter().filter_map(hop_durations).collect();
    let slowest = slowest_percent(&measured);
    let hops = HOPS
        .iter()
        .enumerate()
        .filter_map(|(i, name)| {
            let v: Vec<f64> = measured.iter().map(|h| h[i]).collect();
            let stats = HopStats {
                p50_ms: percentile(&v, 50.0)?,
                p99_ms: percentile(&v, 99.0)?,
                max_ms: percentile(&v, 100.0)?,
                slowest_mean_ms: slowest.iter().map(|h| h[i]).sum::<f64>() / slowest.len() as f64,
            };
            Some((name.to_string(), stats))
        })
        .collect();
    let jitter: Vec<f64> = diags.iter().map(|d| d.jitter_ns as f64 * 1e-6).collect();
    Some(RealtimeSummary {
        ticks: diags.len(),
        measured_ticks: measured.len(),
        failsafe_ticks: diags.iter().filter(|d| d.failsafe == 1).count(),
        hops,
        jitter_p99_ms: percentile(&jitter, 99.0).unwrap_or(0.0),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn diag(offsets_us: [i64; 4], failsafe: u8) -> RealtimeDiag {
        let ns = offsets_us.map(|u| u * 1000);
        RealtimeDiag {
            flat_published_ns: ns[0],
            command_published_ns: ns[1],
            command_received_ns: ns[2],
            command_applied_ns: ns[3],
            failsafe,
            ..Default::default()
        }
    }

    #[test]
    fn hops_are_differences_of_the_offsets_and_unmeasured_ticks_are_left_out() {
        let d = diag([100, 400, 600, 2500], 0);
        let h = hop_durations(&d).unwrap();
        let want = [0.1, 0.3, 0.2, 1.9, 0.6, 2.5];
        for (got, want) in h.iter().zip(want) {
            assert!((got - want).abs() < 1e-12, "{h:?}");
        }
        let diags = [d, diag([0, 0, 0, 0], 1), diag([200, 500, 700, 3000], 0)];
        let s = realtime_summary(&diags).unwrap();
        assert_eq!((s.ticks, s.measured_ticks, s.failsafe_ticks), (3, 2, 1));
        let end_to_end = s.hops[5].1;
        assert_eq!(s.hops[5].0, "end to end");
        assert!((end_to_end.p50_ms - 2.5).abs() < 1e-12);
        assert!((end_to_end.max_ms - 3.0).abs() < 1e-12);
        assert_eq!(realtime_summary(&[]), None);
    }

    #[test]
    fn the_slowest_ticks_show_which_hop_carries_the_tail() {
        // Two slow ticks first (one late in the transport, one in the plant: only ranking by
        // end to end finds that one), then 199 of 0.1 + 0.2 + 0.1 + 0 ms. The p99 of 201 ticks
        // is the 199th value: the slowest are the two and one usual tick.
        let mut diags = vec![
            diag([100, 300, 2300, 2300], 0),
            diag([100, 300, 400, 3400], 0),
        ];
        diags.extend(vec![diag([100, 300, 400, 400], 0); 199]);
        let s = realtime_summary(&diags).unwrap();
        let mean = |hop: &str| {
            s.hops
                .iter()
                .find(|(n, _)| n == hop)
                .unwrap()
                .1
                .slowest_mean_ms
        };
        assert!(
            (mean("transport") - (2.0 + 0.1 + 0.1) / 3.0).abs() < 1e-9,
            "{s:?}"
        );
        assert!((mean("plant") - 3.0 / 3.0).abs() < 1e-9, "{s:?}");
        assert!((mean("estimator") - 0.1).abs() < 1e-9);
        assert!((mean("controller") - 0.2).abs() < 1e-9);
        assert!((mean("end to end") - (2.3 + 3.4 + 0.4) / 3.0).abs() < 1e-9);
    }
}
