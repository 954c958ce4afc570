//! End-to-end: a flight with the committed DenseNet shapes every window, and the data set
//! extracted from an FMPC flight has one tuple per tick.

mod common;

use common::*;
use flatflow::pipeline::run_inproc;
use flatflow_bag::Bag;
use flatflow_core::config::{ControllerKind, ShaperKind};
use flatflow_learn::dataset::{Dataset, StateSource};
use flatflow_msgs::topics;
use flatflow_service::ServiceOptions;

#[test]
fn the_committed_densenet_shapes_every_window_without_fallback() {
    let dir = tmp();
    let mut cfg = short_config(ControllerKind::Fmpc, false, 1);
    cfg.shaper = ShaperKind::Densenet;
    let bag_path = bag_in(&dir, "densenet.mcap");
    run_inproc(&cfg, &bag_path, ServiceOptions::default()).unwrap();
    let bag = Bag::open(&bag_path).unwrap();
    let raw = bag.decode(&topics::REFERENCE_RAW).unwrap();
    let shaped = bag.decode(&topics::REFERENCE_SHAPED).unwrap();
    assert_eq!(raw.len(), shaped.len());
    for (r, s) in raw.iter().zip(&shaped) {
        assert_eq!((s.shaped, s.fallback), (1, 0), "tick {}", s.tick);
        for (p, q) in r.valid().iter().zip(s.valid()) {
            assert_eq!(
                (p.pos_m[2], p.yaw_rad),
                (q.pos_m[2], q.yaw_rad),
                "z and yaw pass through"
            );
            assert!((p.pos_m[0] - q.pos_m[0]).hypot(p.pos_m[1] - q.pos_m[1]) <= 1.0);
        }
    }
}

#[test]
fn an_fmpc_bag_gives_one_tuple_per_tick() {
    let dir = tmp();
    let cfg = short_config(ControllerKind::Fmpc, false, 1);
    let bag_path = bag_in(&dir, "fmpc.mcap");
    let summary = run_inproc(&cfg, &bag_path, ServiceOptions::default()).unwrap();
    let mut ds = Dataset::default();
    let ex = ds
        .extend_from_bag(&Bag::open(&bag_path).unwrap(), StateSource::True)
        .unwrap();
    assert_eq!((ex.tuples, ex.skipped), (summary.ticks as usize, 0));
}
