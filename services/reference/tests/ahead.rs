//! The reference answers clock `k` with the windows up to tick `k + 1` (within the flight),
//! each once, in tick order, stamped like the plant's ticks; given the plant's go, it sends
//! the windows of ticks 0 and 1 before clock 0.

use flatflow_bus::inproc::InProcBus;
use flatflow_bus::{Bus, Publisher, Subscriber};
use flatflow_core::trajectory::{Trajectory, TrajectoryOptions, TrajectorySpec};
use flatflow_msgs::{self as msg, topics, SeqStamp};
use flatflow_reference::ReferenceService;
use flatflow_service::{Go, ServiceOptions};
use std::path::Path;
use std::time::Duration;

fn trajectory() -> Trajectory {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/trajectories/test-1.toml");
    let spec = TrajectorySpec::load(&path).expect("committed trajectory");
    Trajectory::generate(&spec, &TrajectoryOptions::default()).expect("generates")
}

fn clock(tick: u64, phase: u8) -> msg::Clock {
    msg::Clock {
        header: SeqStamp::at(tick * 100_000_000),
        tick,
        phase,
    }
}

/// The windows published so far.
fn drain(sub: &mut impl Subscriber<msg::ReferenceWindow>) -> Vec<msg::ReferenceWindow> {
    let mut out = Vec::new();
    while let Some(w) = sub.recv_timeout(Duration::from_millis(200)).unwrap() {
        out.push(w);
    }
    out
}

fn ticks(windows: &[msg::ReferenceWindow]) -> Vec<(u64, u64)> {
    windows
        .iter()
        .map(|w| (w.tick, w.header.stamp_ns))
        .collect()
}

#[test]
fn windows_go_out_one_tick_ahead_each_once_and_not_past_the_flight() {
    let bus = InProcBus::new();
    let mut clocks = bus.publisher(topics::CLOCK).unwrap();
    let mut windows = bus.subscriber(topics::REFERENCE_RAW).unwrap();
    let service =
        ReferenceService::new(&bus, trajectory(), 0.1, 21, 3, ServiceOptions::default()).unwrap();
    let expected = service.window(1, 100_000_000);
    let handle = std::thread::spawn(move || service.run());
    let stamp = |k: u64| k * 100_000_000;

    clocks.publish(clock(0, msg::PHASE_RUNNING)).unwrap();
    let first = drain(&mut windows);
    assert_eq!(ticks(&first), [(0, stamp(0)), (1, stamp(1))]);
    // The window sent ahead is the one its own tick's clock asks for (seq aside: the bus's).
    let sent = msg::ReferenceWindow {
        header: expected.header,
        ..first[1]
    };
    assert!(sent == expected, "window 1 sent ahead differs");
    clocks.publish(clock(1, msg::PHASE_RUNNING)).unwrap();
    assert_eq!(ticks(&drain(&mut windows)), [(2, stamp(2))]);
    // A stale clock publishes nothing, and the next one repeats no window.
    clocks.publish(clock(0, msg::PHASE_RUNNING)).unwrap();
    assert_eq!(ticks(&drain(&mut windows)), []);
    // Tick 2 (its window already out) is the last of a 3-tick flight: nothing goes out.
    clocks.publish(clock(2, msg::PHASE_RUNNING)).unwrap();
    assert_eq!(ticks(&drain(&mut windows)), []);
    clocks.publish(clock(3, msg::PHASE_END)).unwrap();
    assert_eq!(handle.join().unwrap().unwrap(), 3);
}

/// A clock publisher, a window subscriber, and a 3-tick reference listening for `go`.
fn with_go(
    bus: &InProcBus,
) -> (
    impl Publisher<msg::Clock>,
    impl Subscriber<msg::ReferenceWindow>,
    Go,
    ReferenceService<InProcBus>,
) {
    let clocks = bus.publisher(topics::CLOCK).unwrap();
    let windows = bus.subscriber(topics::REFERENCE_RAW).unwrap();
    let go = Go::default();
    let service = ReferenceService::new(bus, trajectory(), 0.1, 21, 3, ServiceOptions::default())
        .unwrap()
        .with_go(go.clone());
    (clocks, windows, go, service)
}

#[test]
fn the_go_sends_the_first_two_windows_before_any_clock() {
    let bus = InProcBus::new();
    let (mut clocks, mut windows, go, service) = with_go(&bus);
    let expected = [service.window(0, 0), service.window(1, 100_000_000)];
    let handle = std::thread::spawn(move || service.run());
    let stamp = |k: u64| k * 100_000_000;

    // Waiting for its first clock, nothing goes out before the go; at the go, ticks 0 and 1.
    assert_eq!(ticks(&drain(&mut windows)), []);
    go.give();
    let first = drain(&mut windows);
    assert_eq!(ticks(&first), [(0, stamp(0)), (1, stamp(1))]);
    for (sent, want) in first.iter().zip(&expected) {
        let sent = msg::ReferenceWindow {
            header: want.header,
            ..*sent
        };
        assert!(sent == *want, "window {} sent at the go differs", want.tick);
    }
    // Clock 0 then repeats nothing; clock 1 asks for tick 2 only.
    clocks.publish(clock(0, msg::PHASE_RUNNING)).unwrap();
    assert_eq!(ticks(&drain(&mut windows)), []);
    clocks.publish(clock(1, msg::PHASE_RUNNING)).unwrap();
    assert_eq!(ticks(&drain(&mut windows)), [(2, stamp(2))]);
    clocks.publish(clock(3, msg::PHASE_END)).unwrap();
    assert_eq!(handle.join().unwrap().unwrap(), 3);
}

#[test]
fn a_go_seen_after_clock_0_repeats_no_window() {
    let bus = InProcBus::new();
    let (mut clocks, mut windows, go, service) = with_go(&bus);
    let handle = std::thread::spawn(move || service.run());
    let stamp = |k: u64| k * 100_000_000;

    // Clock 0 before the go: windows 0 and 1 answer it; the go afterwards sends nothing more.
    clocks.publish(clock(0, msg::PHASE_RUNNING)).unwrap();
    assert_eq!(ticks(&drain(&mut windows)), [(0, stamp(0)), (1, stamp(1))]);
    go.give();
    assert_eq!(ticks(&drain(&mut windows)), []);
    clocks.publish(clock(1, msg::PHASE_RUNNING)).unwrap();
    assert_eq!(ticks(&drain(&mut windows)), [(2, stamp(2))]);
    clocks.publish(clock(3, msg::PHASE_END)).unwrap();
    assert_eq!(handle.join().unwrap().unwrap(), 3);
}
