//! What the benchmarks judge alike: the real-time latency targets (BENCHMARKS.md, "Real
//! time": p99 measurement -> command at the plant under 0.5 ms over iceoryx2 and 1.5 ms over
//! zenoh), which realtime, soak, fleet and compose all judge by [`within_target`], and the
//! figures and words their tables and verdicts share.

use flatflow_analysis::{median, HopStats, RealtimeSummary, Spread, HOPS};

/// The hop the latency targets are on: measurement published -> command received.
pub const TO_THE_PLANT: &str = HOPS[4];
/// Measurement published -> command applied.
pub const END_TO_END: &str = HOPS[5];

/// p99 to the plant per transport, ms.
pub const P99_TARGETS_MS: [(&str, f64); 2] = [("iceoryx2", 0.5), ("zenoh", 1.5)];

/// The p99 target of `transport`, ms; `None` for one without (in-process threads).
pub fn target_ms(transport: &str) -> Option<f64> {
    P99_TARGETS_MS
        .iter()
        .find(|(t, _)| *t == transport)
        .map(|t| t.1)
}

/// Whether `p99_ms` to the plant is under `transport`'s target; `None` when the transport has
/// no target, false when nothing was measured.
pub fn within_target(transport: &str, p99_ms: Option<f64>) -> Option<bool> {
    let target = target_ms(transport)?;
    Some(p99_ms.is_some_and(|p| p < target))
}

/// The targets in words, for the transports given (every one with a target).
pub fn targets_text<'a>(transports: impl IntoIterator<Item = &'a str>) -> String {
    let each: Vec<String> = transports
        .into_iter()
        .filter_map(|t| Some(format!("{} ms over {t}", target_ms(t)?)))
        .collect();
    format!("p99 to the plant under {}", each.join(" and "))
}

/// The hop `name` of a real-time summary, if it was measured.
pub fn hop(rt: &RealtimeSummary, name: &str) -> Option<HopStats> {
    rt.hops.iter().find(|(n, _)| n == name).map(|h| h.1)
}

/// "p50 / p99 / max" of a hop, ms, or "-" when it was not measured.
pub fn latency(h: Option<HopStats>) -> String {
    h.map_or("-".into(), |h| {
        format!("{:.3} / {:.3} / {:.3}", h.p50_ms, h.p99_ms, h.max_ms)
    })
}

/// A value in ms to the µs, or "-".
pub fn ms(v: Option<f64>) -> String {
    v.map_or("-".into(), |v| format!("{v:.3}"))
}

/// "**met**" or "**missed**".
pub fn met(ok: bool) -> &'static str {
    if ok {
        "**met**"
    } else {
        "**missed**"
    }
}

/// "**met in k of n UNIT**", "**missed in n of n UNIT**" (none met), or "no UNIT" (n = 0).
pub fn met_in(k: usize, n: usize, unit: &str) -> String {
    match (k, n) {
        (_, 0) => format!("no {unit}"),
        (0, n) => format!("**missed in {n} of {n} {unit}**"),
        (k, n) => format!("**met in {k} of {n} {unit}**"),
    }
}

/// "lo-hi" with `decimals`, one value when both print alike, "-" for none.
pub fn range(values: &[f64], decimals: usize) -> String {
    if values.is_empty() {
        return "-".into();
    }
    let (lo, _, hi) = spread(values);
    let (lo, hi) = (format!("{lo:.decimals$}"), format!("{hi:.decimals$}"));
    if lo == hi {
        lo
    } else {
        format!("{lo}-{hi}")
    }
}

/// (min, median, max); NaN for none. Min and max from analysis's [`Spread`].
pub fn spread(v: &[f64]) -> (f64, f64, f64) {
    match (Spread::of(v), median(v)) {
        (Some(s), Some(m)) => (s.min, m, s.max),
        _ => (f64::NAN, f64::NAN, f64::NAN),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_targets_are_on_the_way_to_the_plant_and_strict() {
        assert_eq!(TO_THE_PLANT, "to the plant");
        assert_eq!(within_target("iceoryx2", Some(0.49)), Some(true));
        assert_eq!(within_target("iceoryx2", Some(0.5)), Some(false));
        assert_eq!(within_target("zenoh", Some(1.2)), Some(true));
        assert_eq!(within_target("zenoh", None), Some(false));
        assert_eq!(within_target("inproc", Some(0.1)), None);
        assert_eq!(
            targets_text(["inproc", "iceoryx2", "zenoh"]),
            "p99 to the plant under 0.5 ms over iceoryx2 and 1.5 ms over zenoh"
        );
    }

    #[test]
    fn figures_are_said_alike() {
        assert_eq!(met_in(2, 3, "flights"), "**met in 2 of 3 flights**");
        assert_eq!(met_in(0, 3, "windows"), "**missed in 3 of 3 windows**");
        assert_eq!(met_in(0, 0, "flights"), "no flights");
        assert_eq!(range(&[0.35, 0.6, 0.4], 3), "0.350-0.600");
        assert_eq!(range(&[0.1661, 0.16614], 3), "0.166");
        assert_eq!(range(&[], 3), "-");
        assert_eq!(spread(&[3.0, 1.0, 2.0]), (1.0, 2.0, 3.0));
        assert!(spread(&[]).1.is_nan());
        assert_eq!((ms(Some(0.4)), ms(None)), ("0.400".into(), "-".into()));
    }
}
