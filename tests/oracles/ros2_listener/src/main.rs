//! A ROS 2 node over rmw_zenoh's wire format, written with hiroz and nothing of flatflow's:
//! given a router's endpoint and a flatflow namespace, it lists the topics the liveliness
//! graph shows, prints every `/flatflow/<ns>/plant/measurement` it receives as one JSON
//! line, and can publish reference windows on `/flatflow/<ns>/reference/raw`.
//!
//! Its message types are written here from ros2/flatflow_msgs/msg/*.msg; hiroz derives
//! their RIHS01 type hashes itself (printed first, as `{"kind":"types",...}`).
//!
//! Lines on stdout (JSON, one object each): `types`, `ready` (subscribed), `topic` (a topic
//! newly seen in the graph), `measurement`, `published`, `end`.

use clap::Parser;
use hiroz::context::{ZContext, ZContextBuilder};
use hiroz::entity::EndpointKind;
use hiroz::msg::{SerdeCdrSerdes, ZDeserializer, ZMessage};
use hiroz::qos::{QosHistory, QosProfile};
use hiroz::{Builder, MessageTypeInfo};
use serde::{Deserialize, Serialize};
use serde_big_array::BigArray;
use serde_json::json;
use std::collections::BTreeSet;
use std::time::{Duration, Instant};

/// flatflow_msgs/msg/SeqStamp.msg.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, MessageTypeInfo)]
#[ros_msg(type_name = "flatflow_msgs/msg/SeqStamp")]
pub struct SeqStamp {
    pub seq: u64,
    pub stamp_ns: u64,
}

/// flatflow_msgs/msg/Measurement.msg.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, MessageTypeInfo)]
#[ros_msg(type_name = "flatflow_msgs/msg/Measurement")]
pub struct Measurement {
    pub header: SeqStamp,
    pub pos_m: [f64; 3],
    pub vel_mps: [f64; 3],
    pub att_rad: [f64; 3],
}

impl ZMessage for Measurement {
    type Serdes = SerdeCdrSerdes<Measurement>;
}

/// flatflow_msgs/msg/RefPoint.msg.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, MessageTypeInfo)]
#[ros_msg(type_name = "flatflow_msgs/msg/RefPoint")]
pub struct RefPoint {
    pub pos_m: [f64; 3],
    pub vel_mps: [f64; 3],
    pub acc_mps2: [f64; 3],
    pub jerk_mps3: [f64; 3],
    pub yaw_rad: f64,
    pub yaw_rate_radps: f64,
}

/// flatflow_msgs/msg/ReferenceWindow.msg.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, MessageTypeInfo)]
#[ros_msg(type_name = "flatflow_msgs/msg/ReferenceWindow")]
pub struct ReferenceWindow {
    pub header: SeqStamp,
    pub tick: u64,
    pub dt_s: f64,
    pub len: u32,
    pub shaped: u8,
    pub fallback: u8,
    #[serde(with = "BigArray")]
    pub points: [RefPoint; 128],
}

impl ZMessage for ReferenceWindow {
    type Serdes = SerdeCdrSerdes<ReferenceWindow>;
}

/// Command line.
#[derive(Debug, Parser)]
struct Args {
    /// The zenoh router to connect to, e.g. tcp/127.0.0.1:7447.
    #[arg(long)]
    router: String,
    /// flatflow's namespace: the topics are /flatflow/<namespace>/...
    #[arg(long, default_value = "default")]
    namespace: String,
    /// ROS domain id.
    #[arg(long, default_value_t = 0)]
    domain: usize,
    /// Stop after this long at most, s.
    #[arg(long, default_value_t = 120.0)]
    seconds: f64,
    /// Stop once this long passed without a measurement, after the first one, s.
    #[arg(long, default_value_t = 5.0)]
    idle: f64,
    /// Publish this many reference windows (ticks 0, 1, ...) instead of listening.
    #[arg(long)]
    publish_references: Option<u64>,
    /// With --publish-references: then this many windows whose dt_s is NaN, and one payload
    /// that is no CDR at all.
    #[arg(long, default_value_t = 0)]
    publish_malformed: u64,
    /// The windows' tick period, ns (stamp = tick * tick_ns).
    #[arg(long, default_value_t = 100_000_000)]
    tick_ns: u64,
    /// The windows' point count.
    #[arg(long, default_value_t = 20)]
    window_len: u32,
    /// The windows' point spacing, s.
    #[arg(long, default_value_t = 0.1)]
    window_dt: f64,
}

fn main() {
    let args = Args::parse();
    if let Err(e) = run(&args) {
        eprintln!("ros2_listener: {e}");
        std::process::exit(1);
    }
}

type Failure = Box<dyn std::error::Error + Send + Sync>;

fn run(args: &Args) -> Result<(), Failure> {
    line(json!({
        "kind": "types",
        "measurement": type_line::<Measurement>(),
        "reference_window": type_line::<ReferenceWindow>(),
    }));
    let ctx = ZContextBuilder::default()
        .with_domain_id(args.domain)
        .with_router_endpoint(args.router.as_str())?
        .build()?;
    match args.publish_references {
        Some(n) => publish(&ctx, args, n),
        None => listen(&ctx, args),
    }
}

/// A type's ROS name, DDS name and the type hash hiroz derives for it.
fn type_line<T: MessageTypeInfo>() -> serde_json::Value {
    json!({
        "dds": T::type_name(),
        "ros": hiroz_protocol::format::rmw_zenoh::ros_type_name(T::type_name()),
        "hash": T::type_hash().to_rihs_string(),
    })
}

fn line(v: serde_json::Value) {
    println!("{v}");
}

fn topic(args: &Args, name: &str) -> String {
    format!("/flatflow/{}/{name}", args.namespace)
}

/// Unbounded: nothing the bridge sends is dropped on this side.
fn keep_all() -> QosProfile {
    QosProfile {
        history: QosHistory::KeepAll,
        ..Default::default()
    }
}

fn listen(ctx: &ZContext, args: &Args) -> Result<(), Failure> {
    let node = ctx.create_node("flatflow_listener").build()?;
    let name = topic(args, "plant/measurement");
    let sub = node
        .create_sub::<Measurement>(&name)
        .with_qos(keep_all())
        .build()?;
    line(json!({ "kind": "ready", "topic": name }));
    let started = Instant::now();
    let (mut seen, mut received, mut last) = (BTreeSet::new(), 0u64, None::<Instant>);
    while started.elapsed().as_secs_f64() < args.seconds {
        print_new_topics(ctx, &mut seen);
        if let Ok(sample) = sub.recv_serialized_timeout(Duration::from_millis(100)) {
            print_measurement(&sample)?;
            received += 1;
            last = Some(Instant::now());
        }
        if last.is_some_and(|t| t.elapsed().as_secs_f64() > args.idle) {
            break;
        }
    }
    print_new_topics(ctx, &mut seen);
    line(json!({ "kind": "end", "measurements": received, "topics": seen.len() }));
    Ok(())
}

/// Every topic of the graph not printed before, with its type as the graph has it (the DDS
/// name of the liveliness token) and as ROS 2 tools show it.
fn print_new_topics(ctx: &ZContext, seen: &mut BTreeSet<String>) {
    for (name, graph_type) in ctx.graph().get_topic_names_and_types() {
        if seen.insert(name.clone()) {
            let ros = hiroz_protocol::format::rmw_zenoh::ros_type_name(&graph_type);
            line(json!({ "kind": "topic", "name": name, "type": ros, "graph_type": graph_type }));
        }
    }
}

fn print_measurement(sample: &zenoh::sample::Sample) -> Result<(), Failure> {
    let payload = sample.payload().to_bytes();
    let m = <Measurement as ZMessage>::Serdes::deserialize(&payload)?;
    let floats: Vec<f64> = [m.pos_m, m.vel_mps, m.att_rad].concat();
    let bits: Vec<u64> = floats.iter().map(|f| f.to_bits()).collect();
    let attachment = sample
        .attachment()
        .and_then(|a| hiroz::attachment::Attachment::try_from(a).ok())
        .map(|a| {
            let gid: String = a.source_gid.iter().map(|b| format!("{b:02x}")).collect();
            json!({ "seq": a.sequence_number, "stamp_ns": a.source_timestamp, "gid": gid })
        });
    line(json!({
        "kind": "measurement",
        "seq": m.header.seq,
        "stamp_ns": m.header.stamp_ns,
        "pos_m": m.pos_m,
        "vel_mps": m.vel_mps,
        "att_rad": m.att_rad,
        "bits": bits,
        "bytes": payload.len(),
        "attachment": attachment,
    }));
    Ok(())
}

fn publish(ctx: &ZContext, args: &Args, n: u64) -> Result<(), Failure> {
    let node = ctx.create_node("flatflow_reference").build()?;
    let name = topic(args, "reference/raw");
    let publisher = node
        .create_pub::<ReferenceWindow>(&name)
        .with_qos(keep_all())
        .build()?;
    wait_for_subscription(ctx, &name, Duration::from_secs(30))?;
    for tick in 0..n {
        publisher.publish(&window(args, tick, args.window_dt))?;
    }
    for k in 0..args.publish_malformed {
        publisher.publish(&window(args, n + k, f64::NAN))?;
    }
    if args.publish_malformed > 0 {
        publisher.publish_serialized(vec![0u8, 1, 0, 0, 7, 7, 7])?;
    }
    let malformed = args.publish_malformed + u64::from(args.publish_malformed > 0);
    line(json!({ "kind": "published", "references": n, "malformed": malformed }));
    // What is still queued leaves before the context closes.
    std::thread::sleep(Duration::from_secs(1));
    Ok(())
}

/// Waits until the graph shows a subscription on `name` (the bridge's), then a little more
/// for its zenoh subscriber to be known here too.
fn wait_for_subscription(ctx: &ZContext, name: &str, limit: Duration) -> Result<(), Failure> {
    let started = Instant::now();
    while ctx.graph().count(EndpointKind::Subscription, name) == 0 {
        if started.elapsed() > limit {
            return Err(format!("no subscription on {name} within {limit:?}").into());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(500));
    Ok(())
}

/// The window of `tick`: stamped at `tick * tick_ns`, `window_len` points, the first ones
/// along x at 1 m/s.
fn window(args: &Args, tick: u64, dt_s: f64) -> ReferenceWindow {
    let mut points = [RefPoint::default(); 128];
    let len = args.window_len.min(128) as usize;
    for (i, p) in points.iter_mut().take(len).enumerate() {
        let t = tick as f64 * args.tick_ns as f64 * 1e-9 + i as f64 * args.window_dt;
        p.pos_m = [t, 0.0, 1.0];
        p.vel_mps = [1.0, 0.0, 0.0];
    }
    ReferenceWindow {
        header: SeqStamp {
            seq: tick,
            stamp_ns: tick * args.tick_ns,
        },
        tick,
        dt_s,
        len: args.window_len,
        shaped: 0,
        fallback: 0,
        points,
    }
}
