//! Topic tools, like `ros2 topic`: [`list`] the registry's topics, [`echo`] a topic's messages
//! decoded with its type, [`hz`] its rate, [`delay`] its messages' age on arrival. They only
//! listen: they open subscribers and never publish (no hello, no report), so a flight with them
//! attached is the flight without them.

use flatflow_bus::{Bus, BusError, RawSample, RawSubscriber};
use flatflow_msgs::{decode, graph, topics, Message, Topic};
use flatflow_service::wall_ns;
use serde::Serialize;
use std::io::Write;
use std::time::{Duration, Instant};

/// Why a tool stopped.
#[derive(Debug, thiserror::Error)]
pub enum ToolError {
    /// Not a topic of the registry.
    #[error("unknown topic {0:?} (flatflow topic list)")]
    UnknownTopic(String),
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// `delay` on a topic whose type carries no publish time.
    #[error(
        "{0} carries no publish time: delay needs a type with a `{PUBLISHED_FIELD}` field ({1})"
    )]
    NoPublishTime(String, String),
    /// Writing the output failed (a closed pipe ends a tool quietly).
    #[error("output: {0}")]
    Output(#[from] std::io::Error),
    /// A window that is too short, too long or not a number.
    #[error("--window must be between 0.01 and 3600 s, not {0}")]
    Window(f64),
    /// The tools were asked to listen in-process, where no flight is to be heard.
    #[error("the topic tools listen on iceoryx2 or zenoh")]
    Inproc,
}

/// One row of [`list`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct TopicRow {
    /// Topic name.
    pub name: &'static str,
    /// ROS 2 type name.
    pub type_name: &'static str,
    /// The service that produces it (`every publishing service` for the report).
    pub producer: String,
    /// The services that consume it.
    pub consumers: Vec<&'static str>,
}

/// Who publishes `topic`: its producer in the registry, or every publishing service (reports).
pub(crate) fn publisher_of(topic: &str) -> String {
    graph::producer(topic).map_or("every publishing service".into(), |s| s.name.into())
}

/// Every recorded topic of the registry with its type, producer and consumers.
pub fn list() -> Vec<TopicRow> {
    topics::ALL
        .iter()
        .map(|t| TopicRow {
            name: t.name,
            type_name: t.type_name,
            producer: publisher_of(t.name),
            consumers: graph::services()
                .iter()
                .filter(|s| s.consumes.iter().any(|c| c.name == t.name))
                .map(|s| s.name)
                .collect(),
        })
        .collect()
}

/// A message of `topic` as JSON, from its CDR bytes (the schema's field names).
pub fn to_json(topic: &str, bytes: &[u8]) -> Result<serde_json::Value, ToolError> {
    struct Json<'a>(&'a [u8]);
    impl topics::Visit for Json<'_> {
        type Out = Result<serde_json::Value, String>;
        fn visit<M: Message>(self, _: Topic<M>) -> Self::Out {
            let m: M = decode(self.0).map_err(|e| e.to_string())?;
            serde_json::to_value(m).map_err(|e| e.to_string())
        }
    }
    match topics::visit(topic, Json(bytes)) {
        None => Err(ToolError::UnknownTopic(topic.into())),
        Some(Ok(v)) => Ok(v),
        Some(Err(why)) => Ok(serde_json::json!({ "malformed": why })),
    }
}

/// One line for a person: `topic  field=value ...`, fields in alphabetical order, arrays of
/// more than 8 items as their length.
pub fn human(topic: &str, v: &serde_json::Value) -> String {
    let mut line = topic.to_string();
    if let Some(map) = v.as_object() {
        for (k, x) in map {
            line.push_str(&format!("  {k}={}", compact(x)));
        }
    }
    line
}

fn compact(x: &serde_json::Value) -> String {
    match x {
        serde_json::Value::Object(m) => {
            let inner: Vec<String> = m
                .iter()
                .map(|(k, v)| format!("{k}={}", compact(v)))
                .collect();
            format!("{{{}}}", inner.join(" "))
        }
        serde_json::Value::Array(a) if a.len() > 8 => format!("[{} items]", a.len()),
        other => other.to_string(),
    }
}

/// Prints messages of `topic` as they arrive until `count` were printed (or forever), one
/// line each: JSON with `json`, else [`human`]. Returns how many were printed.
pub fn echo<B: Bus>(
    bus: &B,
    topic: &str,
    count: Option<u64>,
    json: bool,
    out: &mut impl Write,
) -> Result<u64, ToolError> {
    let info = info_of(topic)?;
    let mut sub = subscribe(bus, info.name)?;
    let mut printed = 0;
    while count.is_none_or(|c| printed < c) {
        let Some(sample) = sub.recv_timeout(Duration::from_millis(200))? else {
            continue;
        };
        let v = to_json(info.name, &sample.bytes)?;
        let line = if json {
            serde_json::json!({ "topic": info.name, "message": v }).to_string()
        } else {
            human(info.name, &v)
        };
        writeln!(out, "{line}")?;
        printed += 1;
    }
    Ok(printed)
}

/// The registry's entry of `topic`.
fn info_of(topic: &str) -> Result<&'static flatflow_msgs::TopicInfo, ToolError> {
    topics::info(topic).ok_or_else(|| ToolError::UnknownTopic(topic.into()))
}

/// A subscriber to `topic`, then says so on stderr (what a script waits for before it starts
/// a flight it wants to see from its first message).
fn subscribe<B: Bus>(bus: &B, topic: &'static str) -> Result<B::Raw, ToolError> {
    let sub = bus.raw_subscriber(&[topic])?;
    eprintln!("listening to {topic}");
    Ok(sub)
}

/// Waits, however long, for the first message.
fn first_sample(sub: &mut impl RawSubscriber) -> Result<RawSample, ToolError> {
    loop {
        if let Some(sample) = sub.recv_timeout(Duration::from_millis(200))? {
            return Ok(sample);
        }
    }
}

/// The rate of a topic over one window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rate {
    /// Messages in the window.
    pub messages: u64,
    /// The window, s.
    pub window_s: f64,
    /// Messages per second.
    pub hz: f64,
}

/// Measures the rate of `topic` over `windows` windows of `window` each (the first starts
/// with the first message), calling `report` after each.
pub fn hz<B: Bus>(
    bus: &B,
    topic: &str,
    window: Duration,
    windows: u64,
    mut report: impl FnMut(&Rate) -> Result<(), ToolError>,
) -> Result<Vec<Rate>, ToolError> {
    let info = info_of(topic)?;
    let mut sub = subscribe(bus, info.name)?;
    first_sample(&mut sub)?;
    let mut rates = Vec::new();
    for _ in 0..windows {
        let start = Instant::now();
        let mut messages = 0;
        while let Some(left) = window.checked_sub(start.elapsed()) {
            if sub.recv_timeout(left)?.is_some() {
                messages += 1;
            }
        }
        let window_s = start.elapsed().as_secs_f64();
        let r = Rate {
            messages,
            window_s,
            hz: messages as f64 / window_s,
        };
        report(&r)?;
        rates.push(r);
    }
    Ok(rates)
}

/// The field a message's publish time is read from (wall clock, Unix ns; 0 in lock-step).
pub const PUBLISHED_FIELD: &str = "published_wall_ns";

/// The delay of a topic's messages over one window: arrival wall time minus the message's
/// own publish time ([`PUBLISHED_FIELD`]), ms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Delay {
    /// Messages with a publish time in the window.
    pub messages: u64,
    /// Messages without one (0: lock-step).
    pub unstamped: u64,
    /// Messages that did not decode.
    pub malformed: u64,
    /// Mean, ms (0 without messages).
    pub mean_ms: f64,
    /// Smallest, ms.
    pub min_ms: f64,
    /// Largest, ms.
    pub max_ms: f64,
}

/// The topics [`delay`] works on: those whose type has a [`PUBLISHED_FIELD`] field.
pub fn stamped_topics() -> Vec<&'static str> {
    let field = format!("uint64 {PUBLISHED_FIELD}\n");
    (topics::ALL.iter())
        .filter(|t| {
            t.schema
                .split("=====")
                .next()
                .is_some_and(|own| own.contains(&field))
        })
        .map(|t| t.name)
        .collect()
}

/// Measures the delay of `topic`'s messages over `windows` windows of `window` each,
/// calling `report` after each. Clocks of other machines count: the delay is only as good as
/// their agreement with this one's.
pub fn delay<B: Bus>(
    bus: &B,
    topic: &str,
    window: Duration,
    windows: u64,
    mut report: impl FnMut(&Delay) -> Result<(), ToolError>,
) -> Result<Vec<Delay>, ToolError> {
    let info = info_of(topic)?;
    if !stamped_topics().contains(&info.name) {
        return Err(ToolError::NoPublishTime(
            topic.into(),
            stamped_topics().join(", "),
        ));
    }
    let mut sub = subscribe(bus, info.name)?;
    // The first window starts with the first message, as hz's do.
    let sample = first_sample(&mut sub)?;
    let mut first = Some((wall_ns(), sample));
    let mut out = Vec::new();
    for _ in 0..windows {
        let start = Instant::now();
        let mut ages = Ages::default();
        if let Some((arrived, sample)) = first.take() {
            ages.take(info.name, &sample.bytes, arrived)?;
        }
        while let Some(left) = window.checked_sub(start.elapsed()) {
            if let Some(sample) = sub.recv_timeout(left)? {
                ages.take(info.name, &sample.bytes, wall_ns())?;
            }
        }
        let d = ages.delay();
        report(&d)?;
        out.push(d);
    }
    Ok(out)
}

/// The ages of one window's messages.
#[derive(Default)]
struct Ages {
    ms: Vec<f64>,
    unstamped: u64,
    malformed: u64,
}

impl Ages {
    fn take(&mut self, topic: &str, bytes: &[u8], arrived_ns: u64) -> Result<(), ToolError> {
        let v = to_json(topic, bytes)?;
        match v[PUBLISHED_FIELD].as_u64() {
            _ if v.get("malformed").is_some() => self.malformed += 1,
            Some(t) if t > 0 => self.ms.push((arrived_ns as f64 - t as f64) * 1e-6),
            _ => self.unstamped += 1,
        }
        Ok(())
    }

    fn delay(&self) -> Delay {
        let n = self.ms.len();
        let fold = |init: f64, f: fn(f64, f64) -> f64| self.ms.iter().copied().fold(init, f);
        Delay {
            messages: n as u64,
            unstamped: self.unstamped,
            malformed: self.malformed,
            mean_ms: if n == 0 {
                0.0
            } else {
                fold(0.0, |a, b| a + b) / n as f64
            },
            min_ms: if n == 0 {
                0.0
            } else {
                fold(f64::INFINITY, f64::min)
            },
            max_ms: if n == 0 {
                0.0
            } else {
                fold(f64::NEG_INFINITY, f64::max)
            },
        }
    }
}

/// [`list`] as a table: a header and a row per topic.
pub fn list_table() -> Vec<String> {
    let mut lines = vec![format!(
        "{:<26} {:<36} {:<24} consumers",
        "topic", "type", "producer"
    )];
    lines.extend(list().iter().map(|r| {
        format!(
            "{:<26} {:<36} {:<24} {}",
            r.name,
            r.type_name,
            r.producer,
            r.consumers.join(", ")
        )
    }));
    lines
}

impl Rate {
    /// The window in words: `10.00 Hz (10 messages in 1.000 s)`.
    pub fn human(&self) -> String {
        format!(
            "{:.2} Hz ({} messages in {:.3} s)",
            self.hz, self.messages, self.window_s
        )
    }
}

impl Delay {
    /// The window in words: mean, min, max and the messages counted.
    pub fn human(&self) -> String {
        format!(
            "mean {:.3} ms, min {:.3} ms, max {:.3} ms ({} messages, {} without a publish time, {} malformed)",
            self.mean_ms, self.min_ms, self.max_ms, self.messages, self.unstamped, self.malformed
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flatflow_bus::inproc::InProcBus;
    use flatflow_bus::Publisher;
    use flatflow_msgs::{encode, Clock};

    #[test]
    fn the_list_is_the_registry_and_messages_decode_to_their_fields() {
        let rows = list();
        assert_eq!(rows.len(), topics::ALL.len());
        let clock = rows.iter().find(|r| r.name == topics::CLOCK.name).unwrap();
        assert_eq!(clock.producer, "plant");
        assert!(clock.consumers.contains(&"controller"));
        let c = Clock {
            tick: 7,
            phase: 1,
            ..Default::default()
        };
        let v = to_json(topics::CLOCK.name, &encode(&c)).unwrap();
        assert_eq!(v["tick"], 7);
        assert_eq!(
            human(topics::CLOCK.name, &v),
            "/plant/clock  header={seq=0 stamp_ns=0}  phase=1  tick=7"
        );
        assert!(to_json(topics::CLOCK.name, &[1, 2]).unwrap()["malformed"].is_string());
        assert!(matches!(
            to_json("/nope", &[]),
            Err(ToolError::UnknownTopic(_))
        ));
    }

    #[test]
    fn delay_works_on_the_types_with_a_publish_time_only() {
        assert_eq!(
            stamped_topics(),
            [topics::FLAT_STATE.name, topics::COMMAND.name]
        );
        let bus = InProcBus::new();
        let e = delay(
            &bus,
            topics::CLOCK.name,
            Duration::from_millis(1),
            1,
            |_| Ok(()),
        );
        assert!(matches!(e, Err(ToolError::NoPublishTime(..))), "{e:?}");
    }

    #[test]
    fn echo_prints_what_arrives() {
        let bus = InProcBus::new();
        let mut p = bus.publisher(topics::CLOCK).unwrap();
        let mut out = Vec::new();
        let printed = std::thread::scope(|s| {
            let bus = &bus;
            let echo = s.spawn(move || {
                let mut out = Vec::new();
                let n = echo(bus, topics::CLOCK.name, Some(2), true, &mut out);
                (n, out)
            });
            for tick in 0..50 {
                p.publish(Clock {
                    tick,
                    ..Default::default()
                })
                .unwrap();
                std::thread::sleep(Duration::from_millis(5));
                if echo.is_finished() {
                    break;
                }
            }
            let (n, o) = echo.join().unwrap();
            out = o;
            n.unwrap()
        });
        assert_eq!(printed, 2);
        let lines: Vec<serde_json::Value> = String::from_utf8(out)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(lines.len(), 2);
        assert_eq!(lines[0]["topic"], topics::CLOCK.name);
    }
}
