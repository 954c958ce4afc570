//! Sample runs shared by the bag tests.
#![allow(dead_code)] // each test file uses a different part

use flatflow_bag::{BagStats, BagWriter, BagWriterOptions, RawMessage};
use flatflow_msgs::*;
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// One message to write, already encoded.
#[derive(Debug, Clone)]
pub struct Sample {
    pub topic: &'static str,
    pub type_name: &'static str,
    pub schema: &'static str,
    pub log_time_ns: u64,
    pub bytes: Vec<u8>,
}

fn sample<M: Message>(topic: Topic<M>, msg: M) -> Sample {
    Sample {
        topic: topic.name,
        type_name: M::TYPE_NAME,
        schema: M::SCHEMA,
        log_time_ns: msg.header().stamp_ns,
        bytes: encode(&msg),
    }
}

/// `ticks` control ticks of a fake run: per tick a clock, a raw reference window, ten
/// measurements and true states, and a command.
pub fn run(ticks: u64) -> Vec<Sample> {
    (0..ticks).flat_map(tick).collect()
}

fn tick(tick: u64) -> Vec<Sample> {
    let stamp = SeqStamp {
        seq: tick,
        stamp_ns: tick * 100_000_000,
    };
    let clock = Clock {
        header: stamp,
        tick,
        phase: PHASE_RUNNING,
    };
    let mut window = ReferenceWindow {
        header: stamp,
        tick,
        dt_s: 0.1,
        len: 2,
        ..Default::default()
    };
    window.points[1].pos_m = [tick as f64, 0.0, 1.0];
    let mut out = vec![
        sample(topics::CLOCK, clock),
        sample(topics::REFERENCE_RAW, window),
    ];
    for k in 0..10 {
        let header = SeqStamp {
            seq: tick * 10 + k,
            stamp_ns: stamp.stamp_ns + k * 10_000_000,
        };
        let pos_m = [header.t_s(), 0.5, 1.0];
        let measurement = Measurement {
            header,
            pos_m,
            ..Default::default()
        };
        out.push(sample(topics::MEASUREMENT, measurement));
        out.push(sample(
            topics::TRUE_STATE,
            TrueState {
                header,
                pos_m,
                ..Default::default()
            },
        ));
    }
    let command = Command {
        header: stamp,
        tick,
        zd_cmd_mps: 0.1 * tick as f64,
        ..Default::default()
    };
    out.push(sample(topics::COMMAND, command));
    out
}

/// Options that make many small chunks (two per tick of [`run`]).
pub fn small_chunks() -> BagWriterOptions {
    BagWriterOptions {
        flush_every_ns: 50_000_000,
        ..Default::default()
    }
}

pub fn metadata() -> BTreeMap<String, String> {
    [
        ("run", "test"),
        ("seed", "42"),
        ("config", "a = 1\nb = \"é\""),
        ("empty", ""),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_owned(), v.to_owned()))
    .collect()
}

pub fn write_all(path: &Path, options: BagWriterOptions, samples: &[Sample]) -> BagStats {
    let mut writer = BagWriter::create_with(path, &metadata(), options).expect("create");
    write_samples(&mut writer, samples);
    writer.finish().expect("finish")
}

pub fn write_samples(writer: &mut BagWriter, samples: &[Sample]) {
    for s in samples {
        writer
            .write(s.topic, s.type_name, s.schema, s.log_time_ns, &s.bytes)
            .expect("write");
    }
}

/// What a reader should return for these samples (sequence: per-topic counter).
pub fn expected(samples: &[Sample]) -> Vec<RawMessage> {
    let mut sequences: HashMap<&str, u32> = HashMap::new();
    samples
        .iter()
        .map(|s| {
            let seq = sequences.entry(s.topic).or_insert(0);
            *seq += 1;
            RawMessage {
                topic: s.topic.to_owned(),
                type_name: s.type_name.to_owned(),
                log_time_ns: s.log_time_ns,
                sequence: *seq - 1,
                data: s.bytes.clone(),
            }
        })
        .collect()
}
