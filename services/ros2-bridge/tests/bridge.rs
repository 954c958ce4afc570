//! The bridge over real zenoh sessions through an in-process router, seen with plain zenoh
//! (the independent check with a ROS 2 implementation is the root package's tests/ros2.rs):
//! its liveliness tokens are in the graph, our messages arrive on the ROS 2 key byte for byte
//! with rmw_zenoh's attachment, and of what a ROS 2 node publishes on an accepted topic only
//! what decodes reaches our side, once.

use flatflow_bus::{Bus, Publisher, Subscriber};
use flatflow_bus_zenoh::{Mode, ZenohBus, ZenohOptions};
use flatflow_msgs::{encode, topics, Measurement, ReferenceWindow, SeqStamp, TopicInfo};
use flatflow_ros2_bridge::attachment::Attachment;
use flatflow_ros2_bridge::graph::{gid, Node, FLATFLOW_QOS};
use flatflow_ros2_bridge::{Bridge, BridgeOptions, Route};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;
use zenoh::handlers::FifoChannel;
use zenoh::Wait;

const DOMAIN: u32 = 7;

fn endpoint() -> String {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("a free port");
    format!(
        "tcp/127.0.0.1:{}",
        l.local_addr().expect("its address").port()
    )
}

fn client(endpoint: &str, ns: &str) -> ZenohOptions {
    ZenohOptions {
        mode: Mode::Client,
        connect: vec![endpoint.to_owned()],
        namespace: ns.to_owned(),
        ..Default::default()
    }
}

fn route_of<'a>(routes: &[&'a Route], topic: &str) -> &'a Route {
    routes
        .iter()
        .find(|r| r.topic.name == topic)
        .unwrap_or_else(|| panic!("a route for {topic}"))
}

fn measurement(seq: u64) -> Measurement {
    Measurement {
        header: SeqStamp {
            seq,
            stamp_ns: seq * 10_000_000,
        },
        pos_m: [seq as f64, -0.5, 1.0 / 3.0],
        ..Default::default()
    }
}

/// The keys of every live token under `@ros2_lv/<DOMAIN>/`.
fn tokens(session: &zenoh::Session) -> Vec<String> {
    let replies = session
        .liveliness()
        .get(format!("@ros2_lv/{DOMAIN}/**"))
        .timeout(Duration::from_secs(2))
        .wait()
        .expect("liveliness query");
    let keys = replies.iter().filter_map(|r| r.into_result().ok());
    keys.map(|s| s.key_expr().to_string()).collect()
}

#[test]
fn both_ways_through_a_router() {
    let ep = endpoint();
    let _router = ZenohBus::open(&ZenohOptions {
        mode: Mode::Router,
        listen: vec![ep.clone()],
        ..Default::default()
    })
    .expect("router");
    let ns = format!("bridged{}", std::process::id());
    let options = BridgeOptions {
        zenoh: client(&ep, &ns),
        domain: DOMAIN,
        accept: vec![TopicInfo::of(topics::REFERENCE_RAW)],
    };
    let bridge = Bridge::open(&options).expect("the bridge opens");
    let out = route_of(&bridge.outbound(), topics::MEASUREMENT.name).clone();
    let back = route_of(&bridge.inbound(), topics::REFERENCE_RAW.name).clone();
    let node = bridge.node().clone();
    let stop = AtomicBool::new(false);
    std::thread::scope(|s| {
        let running = s.spawn(|| bridge.run(&stop));
        let ros = zenoh::open(client(&ep, &ns).to_config().unwrap())
            .wait()
            .expect("a ROS 2 side zenoh session");
        check_tokens(&ros, &node, &out, &back);
        check_outbound(&ros, &ep, &ns, &node, &out);
        check_inbound(&ros, &ep, &ns, &back);
        stop.store(true, Ordering::SeqCst);
        let stats = running.join().expect("no panic").expect("the bridge ran");
        assert_eq!(stats.to_ros[topics::MEASUREMENT.name], 3, "{stats:?}");
        assert_eq!(stats.from_ros[topics::REFERENCE_RAW.name], 1, "{stats:?}");
        assert_eq!(stats.malformed[topics::REFERENCE_RAW.name], 2, "{stats:?}");
        // What came from ROS 2 was not sent back to it.
        assert_eq!(stats.to_ros[topics::REFERENCE_RAW.name], 0, "{stats:?}");
    });
}

fn check_tokens(ros: &zenoh::Session, node: &Node, out: &Route, back: &Route) {
    let live = tokens(ros);
    assert!(live.contains(&node.token()), "{live:?}");
    let publishers = live.iter().filter(|t| t.contains("/MP/")).count();
    assert_eq!(publishers, topics::ALL.len(), "{live:?}");
    assert!(
        live.iter()
            .any(|t| t.contains("/MS/") && t.contains(&back.dds_type)),
        "{live:?}"
    );
    assert!(
        live.iter()
            .any(|t| t.ends_with(&format!("{}/{}", out.type_hash, FLATFLOW_QOS.encode()))),
        "{live:?}"
    );
}

fn check_outbound(ros: &zenoh::Session, ep: &str, ns: &str, node: &Node, out: &Route) {
    let sub = ros
        .declare_subscriber(out.ros_key.clone())
        .with(FifoChannel::new(16))
        .wait()
        .expect("subscriber on the ROS 2 key");
    let live = tokens(ros);
    let mine = live
        .iter()
        .find(|t| t.contains("/MP/") && t.contains(&out.dds_type))
        .expect("the publisher's token");
    assert!(mine.starts_with(&format!("@ros2_lv/{DOMAIN}/{}/0/", node.zid)));
    let ours = ZenohBus::open(&client(ep, ns)).expect("our side");
    let mut p = ours.publisher(topics::MEASUREMENT).unwrap();
    assert!(p.wait_for_subscribers(Duration::from_secs(10)).unwrap());
    for seq in 0..3 {
        p.publish(measurement(seq)).unwrap();
    }
    for seq in 0..3 {
        let sample = sub
            .recv_timeout(Duration::from_secs(10))
            .unwrap()
            .unwrap_or_else(|| panic!("measurement {seq} on {}", out.ros_key));
        assert_eq!(
            sample.payload().to_bytes().as_ref(),
            encode(&measurement(seq)).as_slice()
        );
        let a = sample.attachment().expect("an attachment").to_bytes();
        let a = Attachment::parse(&a).expect("rmw_zenoh's attachment");
        assert_eq!(a.seq, seq as i64 + 1);
        assert_eq!(a.gid, gid(mine));
        assert!(a.stamp_ns > 0);
    }
}

fn check_inbound(ros: &zenoh::Session, ep: &str, ns: &str, back: &Route) {
    let ours = ZenohBus::open(&client(ep, ns)).expect("our side");
    let mut sub = ours.subscriber(topics::REFERENCE_RAW).unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let mut w = ReferenceWindow {
        tick: 4,
        dt_s: 0.1,
        len: 20,
        ..Default::default()
    };
    let good = encode(&w);
    w.dt_s = f64::NAN;
    for bytes in [vec![0u8, 1, 0, 0, 9], encode(&w), good.clone()] {
        ros.put(back.ros_key.clone(), bytes).wait().unwrap();
    }
    let got = sub
        .recv_timeout(Duration::from_secs(10))
        .unwrap()
        .expect("the good window");
    assert_eq!(encode(&got), good);
    assert!(
        sub.recv_timeout(Duration::from_millis(500))
            .unwrap()
            .is_none(),
        "only once"
    );
    assert_eq!(sub.rejected(), 0, "nothing malformed was forwarded");
}
