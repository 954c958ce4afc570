//! Whether two bags recorded the same flight: every topic's messages identical to the byte,
//! wall-clock topics aside. Threads, processes and hosts interleave topics (and the
//! publishers of a shared topic such as /system/report) differently from run to run, so each
//! topic is compared in a canonical order: by (log time, bytes), which keeps a single
//! publisher's order.

use crate::Bag;
use std::collections::BTreeMap;

/// Each topic's (log time, bytes), sorted, without the wall-clock topics.
pub type Content = BTreeMap<String, Vec<(u64, Vec<u8>)>>;

/// The content of `bag` that must repeat from flight to flight.
pub fn content(bag: &Bag) -> Content {
    let wall = flatflow_msgs::topics::WALL_CLOCK_TOPICS;
    let mut per_topic = Content::new();
    for m in (bag.messages.iter()).filter(|m| !wall.contains(&m.topic.as_str())) {
        let topic = per_topic.entry(m.topic.clone()).or_default();
        topic.push((m.log_time_ns, m.data.clone()));
    }
    per_topic.values_mut().for_each(|v| v.sort());
    per_topic
}

/// What differs between two bags' contents, one line each; empty when they are the same
/// flight. A truncated bag differs from every bag.
pub fn differences(a: &Bag, b: &Bag) -> Vec<String> {
    let mut d: Vec<String> = [(a, "first"), (b, "second")]
        .iter()
        .filter(|(bag, _)| bag.truncated)
        .map(|(_, which)| format!("the {which} bag is truncated"))
        .collect();
    let (ca, cb) = (content(a), content(b));
    if !ca.keys().eq(cb.keys()) {
        let names = |c: &Content| c.keys().cloned().collect::<Vec<_>>().join(", ");
        d.push(format!("topics: {} against {}", names(&ca), names(&cb)));
    }
    for (topic, ma) in ca.iter().filter(|(t, _)| cb.contains_key(*t)) {
        let mb = &cb[topic];
        if ma.len() != mb.len() {
            d.push(format!(
                "{topic}: {} messages against {}",
                ma.len(),
                mb.len()
            ));
        } else if let Some(i) = (0..ma.len()).find(|&i| ma[i] != mb[i]) {
            d.push(format!("{topic}: message {i} of {} differs", ma.len()));
        }
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::BagWriter;

    /// A bag of `/a` messages `a` (logged at 1, 2, ...) and one wall-clock message `wall`.
    fn bag(dir: &std::path::Path, name: &str, a: &[&[u8]], wall: &[u8]) -> Bag {
        let path = dir.join(name);
        let mut w = BagWriter::create(&path, &Default::default()).unwrap();
        for (i, bytes) in a.iter().enumerate() {
            w.write("/a", "t/A", "uint8 x", i as u64 + 1, bytes)
                .unwrap();
        }
        let wall_topic = flatflow_msgs::topics::WALL_CLOCK_TOPICS[0];
        w.write(wall_topic, "t/W", "uint8 x", 9, wall).unwrap();
        w.finish().unwrap();
        Bag::open(&path).unwrap()
    }

    #[test]
    fn bags_differ_by_topic_count_or_bytes_but_not_by_wall_clock() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let one = bag(d, "1.mcap", &[b"x", b"y"], b"w1");
        assert_eq!(
            differences(&one, &bag(d, "2.mcap", &[b"x", b"y"], b"w2")),
            Vec::<String>::new()
        );
        assert_eq!(
            differences(&one, &bag(d, "3.mcap", &[b"x"], b"w1")),
            ["/a: 2 messages against 1"]
        );
        assert_eq!(
            differences(&one, &bag(d, "4.mcap", &[b"x", b"z"], b"w1")),
            ["/a: message 1 of 2 differs"]
        );
    }
}
