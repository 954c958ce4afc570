//! The logger's end-of-run rule on a bus: a complete run ends the bag at once; messages lost
//! on the way end it once every report is in and nothing more arrives, with the shortfall.

use flatflow_bus::inproc::InProcBus;
use flatflow_bus::{Bus, Publisher};
use flatflow_logger::{LoggerService, Recorder, RecorderOptions, Shortfall};
use flatflow_msgs::{topics, Clock, Report, SeqStamp, PHASE_RUNNING};
use std::collections::BTreeMap;
use std::sync::atomic::AtomicBool;

fn flight(published: u64, reported: u64) -> Vec<Shortfall> {
    let dir = tempfile::tempdir().unwrap();
    let bus = InProcBus::new();
    let recorder = Recorder::create(
        &dir.path().join("b.mcap"),
        &BTreeMap::new(),
        RecorderOptions::default(),
    )
    .unwrap();
    let logger = LoggerService::new(&bus, recorder).unwrap();
    let mut clock = bus.publisher(topics::CLOCK).unwrap();
    let mut report = bus.publisher(topics::REPORT).unwrap();
    for tick in 0..published {
        let c = Clock {
            header: SeqStamp::at(tick * 100_000_000),
            tick,
            phase: PHASE_RUNNING,
        };
        clock.publish(c).unwrap();
    }
    let counts = [(topics::CLOCK.name, reported)];
    report
        .publish(Report::new("plant", 0, &counts, &[]))
        .unwrap();
    let outcome = logger.run(&["plant"], &AtomicBool::new(false)).unwrap();
    outcome.shortfalls
}

#[test]
fn a_complete_run_ends_the_bag_without_shortfalls() {
    assert_eq!(flight(5, 5), []);
}

#[test]
fn lost_messages_end_the_bag_with_their_shortfall() {
    let lost = flight(3, 5);
    assert_eq!(
        lost,
        [Shortfall {
            topic: "/plant/clock".into(),
            reported: 5,
            recorded: 3
        }]
    );
}
