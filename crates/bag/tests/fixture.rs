//! The committed fixture `bags/fixtures/tiny.mcap` reads back as the messages generated here.
//!
//! Regenerate it with
//! `FLATFLOW_REGEN_FIXTURES=1 cargo test -p flatflow-bag --test fixture`.

use flatflow_bag::{Bag, BagError, BagWriter, BagWriterOptions};
use flatflow_msgs::viz::{self, RosMessage};
use flatflow_msgs::*;
use std::collections::BTreeMap;
use std::path::PathBuf;

fn fixture_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../bags/fixtures/tiny.mcap")
}

fn fixture_metadata() -> BTreeMap<String, String> {
    [
        ("fixture", "tiny"),
        (
            "description",
            "1 s circle of radius 1 m at 1 m altitude, 20 Hz plant, 10 Hz control",
        ),
        (
            "generator",
            "FLATFLOW_REGEN_FIXTURES=1 cargo test -p flatflow-bag --test fixture",
        ),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_owned(), v.to_owned()))
    .collect()
}

/// The true state at step `k` (20 Hz) of a circle flown at 1 rad/s.
fn true_state(k: u64) -> TrueState {
    let t = k as f64 * 0.05;
    TrueState {
        header: SeqStamp {
            seq: k,
            stamp_ns: k * 50_000_000,
        },
        pos_m: [t.cos(), t.sin(), 1.0],
        vel_mps: [-t.sin(), t.cos(), 0.0],
        acc_mps2: [-t.cos(), -t.sin(), 0.0],
        att_rad: [
            0.1 * t.cos(),
            0.1 * t.sin(),
            t + std::f64::consts::FRAC_PI_2,
        ],
        ..Default::default()
    }
}

/// The messages of plant step `k` (20 Hz), with a clock and a command every other step.
fn write_step(writer: &mut BagWriter, k: u64) -> Result<(), BagError> {
    let state = true_state(k);
    let header = state.header;
    let tick = k / 2;
    let tick_header = SeqStamp {
        seq: tick,
        ..header
    };
    if k.is_multiple_of(2) {
        writer.write_msg(
            &topics::CLOCK,
            &Clock {
                header: tick_header,
                tick,
                phase: 0,
            },
        )?;
    }
    let measurement = Measurement {
        header,
        pos_m: state.pos_m,
        vel_mps: state.vel_mps,
        att_rad: state.att_rad,
    };
    writer.write_msg(&topics::MEASUREMENT, &measurement)?;
    writer.write_msg(&topics::TRUE_STATE, &state)?;
    writer.write_ros(
        viz::TF_TOPIC,
        header.stamp_ns,
        &viz::tf_from_true_state(&state),
    )?;
    if k.is_multiple_of(2) {
        let command = Command {
            header: tick_header,
            tick,
            phi_cmd_rad: 0.1,
            ..Default::default()
        };
        writer.write_msg(&topics::COMMAND, &command)?;
    }
    Ok(())
}

fn write_fixture(writer: &mut BagWriter) -> Result<(), BagError> {
    let steps: Vec<(u64, [f64; 3])> = (0..=20)
        .map(|k| (k * 50_000_000, true_state(k).pos_m))
        .collect();
    writer.write_ros(
        viz::DESIRED_PATH_TOPIC,
        0,
        &viz::path(viz::WORLD_FRAME, 0, &steps),
    )?;
    for k in 0..=20 {
        write_step(writer, k)?;
    }
    let end = 20 * 50_000_000;
    writer.write_ros(
        viz::FLOWN_PATH_TOPIC,
        end,
        &viz::path(viz::WORLD_FRAME, end, &steps),
    )
}

/// Writes the fixture to `path` and returns what was written, as a fresh read of it.
fn generate(path: &std::path::Path) -> Bag {
    let mut writer = BagWriter::create_with(path, &fixture_metadata(), BagWriterOptions::default())
        .expect("create");
    write_fixture(&mut writer).expect("write");
    writer.finish().expect("finish");
    Bag::open(path).expect("open the generated bag")
}

#[test]
fn the_fixture_matches_its_generator() {
    if std::env::var_os("FLATFLOW_REGEN_FIXTURES").is_some() {
        generate(&fixture_path());
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let fresh = generate(&dir.path().join("tiny.mcap"));
    let committed = Bag::open(&fixture_path()).expect("bags/fixtures/tiny.mcap (see its README)");
    assert!(!committed.truncated);
    assert_eq!(
        committed, fresh,
        "regenerate with FLATFLOW_REGEN_FIXTURES=1"
    );
    let topics = committed.topics();
    assert_eq!(topics["/plant/true_state"], 21);
    assert_eq!(topics[viz::TF_TOPIC], 21);
    assert_eq!(topics["/controller/command"], 11);
    let flown = committed
        .decode_ros::<viz::Path>(viz::FLOWN_PATH_TOPIC)
        .expect("path");
    assert_eq!(flown[0].poses.len(), 21);
    assert_eq!(committed.schemas[viz::Path::TYPE_NAME], viz::Path::SCHEMA);
    let size = std::fs::metadata(fixture_path()).expect("stat").len();
    assert!(
        size < 64 * 1024,
        "the fixture should stay tiny ({size} bytes)"
    );
}
