//! Dataset extraction against a hand-built bag whose tuples are known in closed form.

use flatflow_bag::{Bag, BagWriter};
use flatflow_learn::dataset::{Dataset, StateSource};
use flatflow_msgs::{topics, FlatState, RefPoint, ReferenceWindow, SeqStamp, TrueState};
use std::collections::BTreeMap;

const TICK_NS: u64 = 100_000_000;

/// True state at tick k: x = k, y = 10 k, vel = (k, 2k), acc = (0.5, -0.5); the estimator
/// reports the same plus 100 in x so that the two sources are told apart.
fn truth(k: u64) -> TrueState {
    let kf = k as f64;
    TrueState {
        header: SeqStamp::at(k * TICK_NS),
        pos_m: [kf, 10.0 * kf, 1.5],
        vel_mps: [kf, 2.0 * kf, 0.0],
        acc_mps2: [0.5, -0.5, 0.0],
        ..Default::default()
    }
}

/// Window of tick k: point i at x = k + 0.1 i + 7, y = 10 k - i.
fn window(k: u64) -> ReferenceWindow {
    let mut w = ReferenceWindow {
        header: SeqStamp::at(k * TICK_NS),
        tick: k,
        dt_s: 0.1,
        len: 5,
        ..Default::default()
    };
    for i in 0..5 {
        w.points[i] = RefPoint {
            pos_m: [
                k as f64 + 0.1 * i as f64 + 7.0,
                10.0 * k as f64 - i as f64,
                1.5,
            ],
            ..Default::default()
        };
    }
    w
}

fn write_bag(path: &std::path::Path, ticks: u64) {
    let mut w = BagWriter::create(path, &BTreeMap::new()).unwrap();
    for k in 0..=ticks {
        let t = truth(k);
        w.write_msg(&topics::TRUE_STATE, &t).unwrap();
        let est = FlatState {
            header: t.header,
            pos_m: [t.pos_m[0] + 100.0, t.pos_m[1], t.pos_m[2]],
            vel_mps: t.vel_mps,
            acc_mps2: t.acc_mps2,
            ..Default::default()
        };
        w.write_msg(&topics::FLAT_STATE, &est).unwrap();
        if k < ticks {
            w.write_msg(&topics::REFERENCE_SHAPED, &window(k)).unwrap();
        }
    }
    w.finish().unwrap();
}

#[test]
fn tuples_pair_reached_states_with_the_reference_that_produced_them() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("hand.mcap");
    write_bag(&path, 4);
    let bag = Bag::open(&path).unwrap();
    let mut ds = Dataset::default();
    let ex = ds.extend_from_bag(&bag, StateSource::True).unwrap();
    // Windows 0..=3, each with the state of the next tick present.
    assert_eq!((ex.tuples, ex.skipped), (4, 0));
    let s = ds.samples[2];
    // cur = truth(2), next = truth(3): relative next position (1, 10).
    let want_in = [
        0.0, 2.0, 0.5, 0.0, 4.0, -0.5, 1.0, 3.0, 0.5, 10.0, 6.0, -0.5,
    ];
    assert_eq!(s.input, want_in);
    // Labels: window 2 points 1..=3 minus pos (2, 20): x = 7 + 0.1 i, y = -i.
    let want = [7.1, -1.0, 7.2, -2.0, 7.3, -3.0];
    for (a, b) in s.label.iter().zip(want) {
        assert!((a - b).abs() < 1e-5, "{:?} vs {want:?}", s.label);
    }
}

#[test]
fn the_estimator_source_reads_the_flat_state_topic() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("hand.mcap");
    write_bag(&path, 2);
    let bag = Bag::open(&path).unwrap();
    let mut ds = Dataset::default();
    ds.extend_from_bag(&bag, StateSource::Estimator).unwrap();
    // Positions are relative, so the +100 offset cancels in the input but not in the label.
    assert_eq!(ds.samples[0].input[6], 1.0);
    assert!((ds.samples[0].label[0] - (7.1 - 100.0)).abs() < 1e-4);
}

#[test]
fn ticks_without_a_next_state_are_skipped_and_csv_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("hand.mcap");
    let mut w = BagWriter::create(&path, &BTreeMap::new()).unwrap();
    w.write_msg(&topics::TRUE_STATE, &truth(0)).unwrap();
    w.write_msg(&topics::REFERENCE_SHAPED, &window(0)).unwrap();
    w.finish().unwrap();
    let mut ds = Dataset::default();
    let ex = ds
        .extend_from_bag(&Bag::open(&path).unwrap(), StateSource::True)
        .unwrap();
    assert_eq!((ex.tuples, ex.skipped), (0, 1));

    let full = dir.path().join("full.mcap");
    write_bag(&full, 6);
    ds.extend_from_bag(&Bag::open(&full).unwrap(), StateSource::True)
        .unwrap();
    let csv = dir.path().join("d.csv");
    ds.write_csv(&csv).unwrap();
    assert_eq!(Dataset::read_csv(&csv).unwrap(), ds);
    std::fs::write(&csv, "header\n1,2,3\n").unwrap();
    let err = Dataset::read_csv(&csv).unwrap_err().to_string();
    assert!(err.contains("line 2"), "{err}");
}
