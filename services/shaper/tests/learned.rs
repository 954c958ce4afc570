//! The learned shaper with stand-in networks: averaging, history, pass-through axes, fallbacks.

use flatflow_infer::{INPUT_DIM, N_AHEAD, OUTPUT_DIM};
use flatflow_msgs::{RefPoint, ReferenceWindow, SeqStamp};
use flatflow_shaper::{average_overlapping, LearnedShaper, Shaper, ShaperError};

/// Naive reference: for each index j, scan every (prediction i, offset k) pair.
fn naive_average(preds: &[[[f64; 2]; N_AHEAD]], len: usize) -> Vec<Option<[f64; 2]>> {
    (0..len)
        .map(|j| {
            let hits: Vec<[f64; 2]> = (0..preds.len())
                .flat_map(|i| (0..N_AHEAD).map(move |k| (i, k)))
                .filter(|(i, k)| i + 1 + k == j)
                .map(|(i, k)| preds[i][k])
                .collect();
            let n = hits.len() as f64;
            (!hits.is_empty()).then(|| {
                let s = hits
                    .iter()
                    .fold([0.0, 0.0], |a, h| [a[0] + h[0], a[1] + h[1]]);
                [s[0] / n, s[1] / n]
            })
        })
        .collect()
}

#[test]
fn averaging_matches_the_naive_reference() {
    for len in [1usize, 2, 3, 4, 7, 23] {
        for n_preds in [0usize, 1, len.saturating_sub(1), len + 2] {
            let preds: Vec<[[f64; 2]; N_AHEAD]> = (0..n_preds)
                .map(|i| {
                    std::array::from_fn(|k| {
                        let v = ((i * 7 + k * 3) as f64 * 0.731).sin();
                        [v, v * v - 0.3 * k as f64]
                    })
                })
                .collect();
            let fast = average_overlapping(&preds, len);
            let slow = naive_average(&preds, len);
            assert_eq!(fast.len(), slow.len());
            for (a, b) in fast.iter().zip(&slow) {
                match (a, b) {
                    (Some(a), Some(b)) => {
                        assert!((a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12)
                    }
                    (None, None) => {}
                    _ => panic!("len {len}, {n_preds} preds: {a:?} vs {b:?}"),
                }
            }
        }
    }
}

/// A straight line at 1 m/s in x, 0.5 m/s in y, z = 1.5, yaw 0.2, 0.1 s spacing.
fn window(tick: u64, len: usize) -> ReferenceWindow {
    let mut w = ReferenceWindow {
        header: SeqStamp::at(tick * 100_000_000),
        tick,
        dt_s: 0.1,
        len: len as u32,
        ..Default::default()
    };
    for i in 0..len {
        let t = (tick as usize + i) as f64 * 0.1;
        w.points[i] = RefPoint {
            pos_m: [t, 0.5 * t, 1.5],
            vel_mps: [1.0, 0.5, 0.0],
            yaw_rad: 0.2,
            ..Default::default()
        };
    }
    w
}

/// Predicts sigma_{t+k} = z_t + k (z_{t+1} - z_t) + offset: exact extrapolation on a line.
fn extrapolate(offset: f32) -> impl Fn(&[f32; INPUT_DIM]) -> [f32; OUTPUT_DIM] + Send {
    move |x| {
        std::array::from_fn(|o| {
            let (k, axis) = (o / 2 + 1, o % 2);
            k as f32 * x[6 + 3 * axis] + if axis == 0 { offset } else { 0.0 }
        })
    }
}

#[test]
fn an_exact_network_leaves_a_straight_line_unchanged_and_other_axes_pass_through() {
    let mut s = LearnedShaper::new(extrapolate(0.0));
    let raw = window(0, 21);
    let out = s.shape(&raw);
    assert_eq!((out.shaped, out.fallback), (1, 0));
    for (a, b) in out.valid().iter().zip(raw.valid()) {
        assert!((a.pos_m[0] - b.pos_m[0]).abs() < 1e-5 && (a.pos_m[1] - b.pos_m[1]).abs() < 1e-5);
        assert_eq!(
            (a.pos_m[2], a.yaw_rad, a.vel_mps),
            (b.pos_m[2], b.yaw_rad, b.vel_mps)
        );
    }
}

#[test]
fn offsets_are_averaged_and_history_covers_the_first_point_on_consecutive_ticks() {
    let mut s = LearnedShaper::new(extrapolate(0.1));
    let first = s.shape(&window(0, 21));
    // Point 0 of the first window has no earlier pair: unchanged; every other point +0.1.
    assert!((first.points[0].pos_m[0] - 0.0).abs() < 1e-9);
    for (i, p) in first.valid().iter().enumerate().skip(1) {
        assert!(
            (p.pos_m[0] - (i as f64 * 0.1 + 0.1)).abs() < 1e-5,
            "point {i}: {p:?}"
        );
    }
    let second = s.shape(&window(1, 21));
    assert!(
        (second.points[0].pos_m[0] - 0.2).abs() < 1e-5,
        "history covers point 0"
    );
    let jumped = s.shape(&window(5, 21));
    assert!(
        (jumped.points[0].pos_m[0] - 0.5).abs() < 1e-9,
        "a skipped tick resets the history"
    );
    assert_eq!(s.stats().shaped, 3);
}

#[test]
fn nan_or_far_predictions_fall_back_to_the_raw_window_and_are_counted() {
    let raw = window(0, 21);
    let mut nan = LearnedShaper::new(|_: &[f32; INPUT_DIM]| [f32::NAN; OUTPUT_DIM]);
    let out = nan.shape(&raw);
    assert_eq!((out.shaped, out.fallback), (0, 1));
    assert_eq!(out, ReferenceWindow { fallback: 1, ..raw });
    let mut far = LearnedShaper::new(extrapolate(2.0));
    assert_eq!(far.shape(&raw).fallback, 1);
    assert_eq!(far.shape(&window(1, 21)).fallback, 1);
    assert_eq!(
        (
            far.stats().fallbacks,
            far.stats().shaped,
            far.stats().windows
        ),
        (2, 0, 2)
    );
    let mut near = LearnedShaper::new(extrapolate(2.0)).with_max_offset(3.0);
    assert_eq!(near.shape(&raw).shaped, 1);
}

#[test]
fn a_bad_model_file_is_a_clear_startup_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dnn.onnx");
    std::fs::write(&path, b"not a model").unwrap();
    match LearnedShaper::load(&path) {
        Err(e @ ShaperError::Model { .. }) => {
            assert!(e.to_string().contains("dnn.onnx"), "{e}")
        }
        Ok(_) => panic!("garbage loaded"),
    }
    assert!(LearnedShaper::load(&dir.path().join("absent.onnx")).is_err());
}
