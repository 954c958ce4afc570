//! The recorder: pipeline topics recorded as they came, bad input counted, Foxglove channels
//! derived.

use flatflow_bag::Bag;
use flatflow_logger::{Recorder, RecorderError, RecorderOptions};
use flatflow_msgs::viz::{self, RosMessage};
use flatflow_msgs::*;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

const MS: u64 = 1_000_000;

fn metadata() -> BTreeMap<String, String> {
    BTreeMap::from([("run".to_owned(), "recorder test".to_owned())])
}

fn true_state(k: u64) -> TrueState {
    let t = k as f64 * 0.01;
    TrueState {
        header: SeqStamp {
            seq: k,
            stamp_ns: k * 10 * MS,
        },
        pos_m: [t, 2.0 * t, 1.0],
        att_rad: [0.0, 0.0, t],
        ..Default::default()
    }
}

fn window(tick: u64, shaped: u8) -> ReferenceWindow {
    let mut w = ReferenceWindow {
        header: SeqStamp {
            seq: tick,
            stamp_ns: tick * 100 * MS,
        },
        tick,
        dt_s: 0.1,
        len: 2,
        shaped,
        ..Default::default()
    };
    w.points[0].pos_m = [tick as f64, 0.0, 1.0];
    w.points[1].pos_m = [99.0, 99.0, 99.0];
    w
}

/// 2.5 s of a run: true states at 100 Hz, raw and shaped windows and clocks at 10 Hz (the
/// shaper changed the odd ticks only). Returns every (topic, bytes) in order.
fn run() -> Vec<(&'static str, Vec<u8>)> {
    let mut out = Vec::new();
    for k in 0..=250_u64 {
        if k.is_multiple_of(10) {
            let tick = k / 10;
            let header = SeqStamp {
                seq: tick,
                stamp_ns: tick * 100 * MS,
            };
            out.push((
                topics::CLOCK.name,
                encode(&Clock {
                    header,
                    tick,
                    phase: 0,
                }),
            ));
            out.push((topics::REFERENCE_RAW.name, encode(&window(tick, 0))));
            out.push((
                topics::REFERENCE_SHAPED.name,
                encode(&window(tick, (tick % 2) as u8)),
            ));
        }
        out.push((topics::TRUE_STATE.name, encode(&true_state(k))));
    }
    out
}

fn record_all(
    path: &std::path::Path,
    messages: &[(&str, Vec<u8>)],
) -> flatflow_logger::RecorderStats {
    let mut recorder =
        Recorder::create(path, &metadata(), RecorderOptions::default()).expect("create");
    for (topic, bytes) in messages {
        recorder.record(topic, bytes).expect("record");
    }
    recorder.finish().expect("finish")
}

#[test]
fn pipeline_topics_are_recorded_as_they_came() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.mcap");
    let messages = run();
    let stats = record_all(&path, &messages);
    assert_eq!(stats.recorded(topics::TRUE_STATE.name), 251);
    assert_eq!(stats.recorded(topics::CLOCK.name), 26);
    assert_eq!(stats.total_rejected(), 0);

    let bag = Bag::open(&path).expect("open");
    let mut expected = metadata();
    expected.insert("logger.rejected".into(), "0".into());
    assert_eq!(
        bag.metadata, expected,
        "the run's, and what the logger refused"
    );
    let pipeline: Vec<_> = bag
        .messages
        .iter()
        .filter(|m| !m.topic.starts_with("/viz") && m.topic != "/tf")
        .collect();
    assert_eq!(pipeline.len(), messages.len());
    for (got, (topic, bytes)) in pipeline.iter().zip(&messages) {
        assert_eq!((got.topic.as_str(), &got.data), (*topic, bytes));
    }
    let states = bag.decode(&topics::TRUE_STATE).expect("decode");
    let log_times: Vec<u64> = bag
        .on(topics::TRUE_STATE.name)
        .map(|m| m.log_time_ns)
        .collect();
    assert_eq!(
        log_times,
        states.iter().map(|s| s.header.stamp_ns).collect::<Vec<_>>()
    );
}

#[test]
fn tf_follows_every_true_state() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("tf.mcap");
    let stats = record_all(&path, &run());
    assert_eq!(stats.recorded(viz::TF_TOPIC), 251);
    let bag = Bag::open(&path).expect("open");
    let tfs = bag.decode_ros::<viz::TFMessage>(viz::TF_TOPIC).expect("tf");
    assert_eq!(tfs.len(), 251);
    assert_eq!(tfs[100], viz::tf_from_true_state(&true_state(100)));
    let log_times: Vec<u64> = bag.on(viz::TF_TOPIC).map(|m| m.log_time_ns).collect();
    assert_eq!(log_times[250], 2500 * MS);
    assert_eq!(
        bag.schemas[viz::TFMessage::TYPE_NAME],
        viz::TFMessage::SCHEMA
    );
}

#[test]
fn paths_grow_at_10_hz_and_are_republished_every_second() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("paths.mcap");
    record_all(&path, &run());
    let bag = Bag::open(&path).expect("open");
    let lengths = |topic| -> Vec<usize> {
        let paths = bag.decode_ros::<viz::Path>(topic).expect("paths");
        paths.iter().map(|p| p.poses.len()).collect()
    };
    // Published at 0 s, 1 s, 2 s, and by finish at 2.5 s.
    assert_eq!(lengths(viz::FLOWN_PATH_TOPIC), [1, 11, 21, 26]);
    assert_eq!(lengths(viz::DESIRED_PATH_TOPIC), [1, 11, 21, 26]);
    // Only the odd ticks were shaped: first at 0.1 s, then 1.1 s, 2.1 s, and 2.5 s.
    assert_eq!(lengths(viz::SHAPED_PATH_TOPIC), [1, 6, 11, 13]);

    let flown = bag
        .decode_ros::<viz::Path>(viz::FLOWN_PATH_TOPIC)
        .expect("flown");
    let last = flown.last().expect("a path");
    assert_eq!(last.header.frame_id, "world");
    assert_eq!(
        last.poses[10].pose.position,
        viz::Point {
            x: 1.0,
            y: 2.0,
            z: 1.0
        }
    );
    let desired = bag
        .decode_ros::<viz::Path>(viz::DESIRED_PATH_TOPIC)
        .expect("desired");
    let xs: Vec<f64> = desired[1].poses.iter().map(|p| p.pose.position.x).collect();
    assert_eq!(
        xs,
        (0..=10).map(f64::from).collect::<Vec<_>>(),
        "point 0 of each window"
    );
    let shaped_times: Vec<u64> = bag
        .on(viz::SHAPED_PATH_TOPIC)
        .map(|m| m.log_time_ns / MS)
        .collect();
    assert_eq!(shaped_times, [100, 1100, 2100, 2500]);
}

#[test]
fn malformed_and_unknown_messages_are_rejected_and_counted() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("bad.mcap");
    let good = encode(&true_state(1));
    let mut nan = true_state(2);
    nan.pos_m[1] = f64::NAN;
    let clock = encode(&Clock::default());
    let messages: Vec<(&str, Vec<u8>)> = vec![
        (topics::TRUE_STATE.name, good.clone()),
        ("/not/a/topic", good.clone()),
        (topics::TRUE_STATE.name, encode(&nan)),
        (topics::TRUE_STATE.name, good[..good.len() - 3].to_vec()),
        (topics::TRUE_STATE.name, clock.clone()),
        (topics::TRUE_STATE.name, Vec::new()),
        (topics::CLOCK.name, [&clock[..], &[1, 2, 3]].concat()),
        (topics::CLOCK.name, clock),
    ];
    let stats = record_all(&path, &messages);
    assert_eq!(stats.recorded(topics::TRUE_STATE.name), 1);
    assert_eq!(stats.rejected(topics::TRUE_STATE.name), 4);
    assert_eq!(stats.rejected("/not/a/topic"), 1);
    assert_eq!(
        (
            stats.recorded(topics::CLOCK.name),
            stats.rejected(topics::CLOCK.name)
        ),
        (1, 1)
    );
    assert_eq!(stats.total_rejected(), 6);

    let bag = Bag::open(&path).expect("open");
    let topics_in_bag = bag.topics();
    assert_eq!(topics_in_bag.get("/not/a/topic"), None);
    assert_eq!(topics_in_bag[topics::TRUE_STATE.name], 1);
    assert_eq!(
        topics_in_bag[viz::TF_TOPIC],
        1,
        "no /tf from rejected states"
    );
    assert_eq!(
        bag.on(topics::TRUE_STATE.name).next().map(|m| &m.data),
        Some(&good)
    );
}

/// Counts WARN events; enough of a tracing subscriber for one test.
struct WarnCounter(Arc<AtomicUsize>);

impl tracing::Subscriber for WarnCounter {
    fn enabled(&self, _: &tracing::Metadata<'_>) -> bool {
        true
    }
    fn new_span(&self, _: &tracing::span::Attributes<'_>) -> tracing::span::Id {
        tracing::span::Id::from_u64(1)
    }
    fn record(&self, _: &tracing::span::Id, _: &tracing::span::Record<'_>) {}
    fn record_follows_from(&self, _: &tracing::span::Id, _: &tracing::span::Id) {}
    fn event(&self, event: &tracing::Event<'_>) {
        if *event.metadata().level() == tracing::Level::WARN {
            self.0.fetch_add(1, Ordering::SeqCst);
        }
    }
    fn enter(&self, _: &tracing::span::Id) {}
    fn exit(&self, _: &tracing::span::Id) {}
}

#[test]
fn a_rejection_is_logged_once_per_topic() {
    let dir = tempfile::tempdir().expect("tempdir");
    let warnings = Arc::new(AtomicUsize::new(0));
    let subscriber = WarnCounter(warnings.clone());
    tracing::subscriber::with_default(subscriber, || {
        let mut recorder = Recorder::create(
            &dir.path().join("w.mcap"),
            &metadata(),
            RecorderOptions::default(),
        )
        .expect("create");
        for _ in 0..5 {
            recorder
                .record(topics::COMMAND.name, &[0, 1, 0, 0])
                .expect("record");
            recorder.record("/unknown", &[]).expect("record");
        }
        assert_eq!(recorder.stats().rejected(topics::COMMAND.name), 5);
        recorder.finish().expect("finish");
    });
    assert_eq!(warnings.load(Ordering::SeqCst), 2);
}

#[test]
fn zero_periods_are_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let options = RecorderOptions {
        path_publish_period_ns: 0,
        ..Default::default()
    };
    match Recorder::create(&dir.path().join("z.mcap"), &metadata(), options) {
        Err(RecorderError::BadOption {
            name: "path_publish_period_ns",
            value: 0,
        }) => {}
        other => panic!("expected BadOption, got {:?}", other.map(|_| ())),
    }
}

#[test]
fn a_flush_makes_the_recording_readable_before_finish() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("live.mcap");
    let mut recorder =
        Recorder::create(&path, &metadata(), RecorderOptions::default()).expect("create");
    for (topic, bytes) in run().iter().take(30) {
        recorder.record(topic, bytes).expect("record");
    }
    recorder.flush().expect("flush");
    let bag = Bag::open(&path).expect("open");
    assert!(bag.truncated);
    assert_eq!(bag.topics()[topics::TRUE_STATE.name], 21);
    assert_eq!(bag.topics()[viz::TF_TOPIC], 21);
    recorder.finish().expect("finish");
}
