//! The Foxglove protocol client of the live-view tests: `clients/python/examples/foxglove_probe.py`
//! in the project's virtual environment, and the check of what it decoded against a bag.

use flatflow_bag::Bag;
use flatflow_msgs::{decode, topics, TrueState};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Child, Command, Stdio};

/// Messages of each topic the probe waits for.
pub const COUNT: usize = 15;

/// The probe against `ws://127.0.0.1:PORT`, subscribed to `/plant/true_state` and `/tf`
/// until [`COUNT`] of each arrived (60 s at most, connecting included).
pub fn probe(python: &Path, port: u16) -> Child {
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("clients/python/examples/foxglove_probe.py");
    Command::new(python)
        .arg(script)
        .arg(format!("ws://127.0.0.1:{port}"))
        .args([
            topics::TRUE_STATE.name,
            "/tf",
            "--count",
            &COUNT.to_string(),
        ])
        .args(["--timeout", "60"])
        .stdout(Stdio::piped())
        .spawn()
        .expect("the probe starts")
}

/// The probe's decoded messages, after it succeeded.
pub fn received(probe: Child) -> Vec<Value> {
    let out = probe.wait_with_output().expect("the probe ends");
    assert!(
        out.status.success(),
        "the probe failed (its stderr is above)"
    );
    let text = String::from_utf8(out.stdout).expect("utf-8");
    text.lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect()
}

/// The bag's true positions by stamp.
fn positions(bag: &Path) -> BTreeMap<u64, [f64; 3]> {
    let bag = Bag::open(bag).expect("bag opens");
    (bag.messages.iter())
        .filter(|m| m.topic == topics::TRUE_STATE.name)
        .map(|m| {
            let s: TrueState = decode(&m.data).expect("a true state");
            (s.header.stamp_ns, s.pos_m)
        })
        .collect()
}

fn vec3(v: &Value, keys: [&str; 3]) -> [f64; 3] {
    keys.map(|k| v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}")))
}

/// Every received message is the bag's: each true state's stamp and position, each /tf the
/// true position at its stamp in the world -> base_link frames; COUNT of each arrived.
pub fn check_against_bag(received: &[Value], bag: &Path, what: &str) {
    let truth = positions(bag);
    let mut seen = BTreeMap::<&str, usize>::new();
    for r in received {
        let topic = r["topic"].as_str().expect("topic");
        let m = &r["message"];
        let log_time = r["log_time_ns"].as_u64().expect("log time");
        let (stamp, pos) = match topic {
            "/plant/true_state" => {
                assert_eq!(r["schema_name"], "flatflow_msgs/msg/TrueState", "{what}");
                let pos = m["pos_m"].as_array().expect("pos_m");
                let pos: Vec<f64> = pos.iter().map(|x| x.as_f64().unwrap()).collect();
                (
                    m["header"]["stamp_ns"].as_u64().unwrap(),
                    [pos[0], pos[1], pos[2]],
                )
            }
            "/tf" => {
                let t = &m["transforms"][0];
                assert_eq!(t["header"]["frame_id"], "world", "{what}");
                assert_eq!(t["child_frame_id"], "base_link", "{what}");
                let stamp = &t["header"]["stamp"];
                let ns = stamp["sec"].as_u64().unwrap() * 1_000_000_000
                    + stamp["nanosec"].as_u64().unwrap();
                (ns, vec3(&t["transform"]["translation"], ["x", "y", "z"]))
            }
            other => panic!("{what}: unexpected topic {other}"),
        };
        assert_eq!(log_time, stamp, "{what}: {topic} logged at its stamp");
        let want = truth
            .get(&stamp)
            .unwrap_or_else(|| panic!("{what}: {topic} at {stamp} ns is not in the bag"));
        assert_eq!(&pos, want, "{what}: {topic} at {stamp} ns");
        *seen.entry(topic).or_default() += 1;
    }
    assert_eq!(seen.get("/tf"), Some(&COUNT), "{what}");
    assert_eq!(seen.get("/plant/true_state"), Some(&COUNT), "{what}");
}
