//! Writing a bag and reading it back gives the same messages, byte for byte.

mod common;

use common::*;
use flatflow_bag::{
    Bag, BagError, BagWriter, BagWriterOptions, MESSAGE_ENCODING, PROFILE, SCHEMA_ENCODING,
};
use flatflow_msgs::viz::{self, RosMessage};
use flatflow_msgs::*;
use std::collections::BTreeMap;

#[test]
fn messages_read_back_byte_for_byte() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.mcap");
    let samples = run(20);
    let stats = write_all(&path, small_chunks(), &samples);
    assert!(stats.chunks > 10, "{} chunks", stats.chunks);
    assert_eq!(stats.total(), samples.len() as u64);
    assert_eq!(stats.topics["/plant/measurement"], 200);

    let bag = Bag::open(&path).expect("open");
    assert!(!bag.truncated);
    assert_eq!(bag.messages.len(), samples.len());
    for (i, (got, want)) in bag.messages.iter().zip(expected(&samples)).enumerate() {
        assert_eq!(*got, want, "message #{i}");
    }
    let counts: BTreeMap<String, usize> = stats
        .topics
        .iter()
        .map(|(t, &n)| (t.clone(), n as usize))
        .collect();
    assert_eq!(bag.topics(), counts);
}

#[test]
fn uncompressed_bags_read_back_too() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("plain.mcap");
    let samples = run(3);
    write_all(
        &path,
        BagWriterOptions {
            compress: false,
            ..small_chunks()
        },
        &samples,
    );
    assert_eq!(Bag::open(&path).expect("open").messages, expected(&samples));
}

#[test]
fn metadata_round_trips() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("meta.mcap");
    write_all(&path, BagWriterOptions::default(), &run(1));
    assert_eq!(Bag::open(&path).expect("open").metadata, metadata());

    let empty = dir.path().join("empty.mcap");
    BagWriter::create(&empty, &BTreeMap::new())
        .expect("create")
        .finish()
        .expect("finish");
    let bag = Bag::open(&empty).expect("open");
    assert!(bag.metadata.is_empty() && bag.messages.is_empty() && !bag.truncated);
}

#[test]
fn typed_messages_decode() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("typed.mcap");
    let mut writer = BagWriter::create(&path, &metadata()).expect("create");
    let commands: Vec<Command> = (0..5)
        .map(|tick| Command {
            header: SeqStamp {
                seq: tick,
                stamp_ns: tick * 7,
            },
            tick,
            mode: 2,
            ..Default::default()
        })
        .collect();
    for c in &commands {
        writer.write_msg(&topics::COMMAND, c).expect("write");
    }
    let tf = viz::tf_from_true_state(&TrueState::default());
    writer.write_ros(viz::TF_TOPIC, 3, &tf).expect("write tf");
    writer.finish().expect("finish");

    let bag = Bag::open(&path).expect("open");
    assert_eq!(bag.decode(&topics::COMMAND).expect("decode"), commands);
    assert_eq!(
        bag.on(topics::COMMAND.name)
            .map(|m| m.log_time_ns)
            .collect::<Vec<_>>(),
        [0, 7, 14, 21, 28]
    );
    assert_eq!(
        bag.decode_ros::<viz::TFMessage>(viz::TF_TOPIC).expect("tf"),
        [tf]
    );
    assert!(bag.decode(&topics::CLOCK).expect("absent topic").is_empty());
    assert_eq!(bag.schemas[Command::TYPE_NAME], Command::SCHEMA);
    assert_eq!(
        bag.schemas[viz::TFMessage::TYPE_NAME],
        viz::TFMessage::SCHEMA
    );
}

#[test]
fn bags_follow_the_ros2_mcap_conventions() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("conv.mcap");
    write_all(&path, BagWriterOptions::default(), &run(2));
    let bytes = std::fs::read(&path).expect("read");
    let header = mcap::read::LinearReader::new(&bytes)
        .expect("reader")
        .next();
    match header {
        Some(Ok(mcap::records::Record::Header(h))) => assert_eq!(h.profile, PROFILE),
        other => panic!("expected a header record, got {other:?}"),
    }
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("a summary");
    assert_eq!(summary.channels.len(), 5);
    for channel in summary.channels.values() {
        assert_eq!(channel.message_encoding, MESSAGE_ENCODING);
        let schema = channel.schema.as_ref().expect("a schema");
        assert_eq!(schema.encoding, SCHEMA_ENCODING);
        assert!(
            schema.name.starts_with("flatflow_msgs/msg/"),
            "{}",
            schema.name
        );
    }
    assert_eq!(summary.stats.expect("stats").message_count, 2 * 23);
}

#[test]
fn the_writer_flushes_on_its_own() {
    let dir = tempfile::tempdir().expect("tempdir");
    let by_time = write_all(
        &dir.path().join("a.mcap"),
        BagWriterOptions {
            flush_every_ns: 100_000_000,
            ..Default::default()
        },
        &run(3),
    );
    // A tick's clock at t, its measurements at t + 0..90 ms, the next tick's clock at
    // t + 100 ms: that one ends the chunk, the last chunk ends at finish.
    assert_eq!(
        by_time.chunks, 3,
        "three ticks of 100 ms, a chunk per 100 ms"
    );
    let by_size = write_all(
        &dir.path().join("c.mcap"),
        BagWriterOptions {
            chunk_size_bytes: 4096,
            ..Default::default()
        },
        &run(2),
    );
    assert!(by_size.chunks >= 2, "{} chunks", by_size.chunks);
}

/// The writer keeps an index per chunk until the end (the MCAP summary), so chunks must come
/// with the log time, not with the message rate: 20 s at 2 000 messages a second make as
/// many chunks with the defaults as 20 s at 20 a second.
#[test]
fn chunks_follow_the_log_time_not_the_message_rate() {
    let dir = tempfile::tempdir().expect("tempdir");
    let chunks_at = |per_second: u64| {
        let path = dir.path().join(format!("rate{per_second}.mcap"));
        let mut writer =
            BagWriter::create_with(&path, &BTreeMap::new(), BagWriterOptions::default())
                .expect("create");
        let bytes = flatflow_msgs::encode(&Clock::default());
        for k in 0..20 * per_second {
            let stamp = k * 1_000_000_000 / per_second;
            writer
                .write(
                    "/plant/clock",
                    Clock::TYPE_NAME,
                    Clock::SCHEMA,
                    stamp,
                    &bytes,
                )
                .expect("write");
        }
        writer.finish().expect("finish").chunks
    };
    let slow = chunks_at(20);
    assert_eq!(slow, 10, "20 s in chunks of 2 s");
    assert_eq!(chunks_at(2_000), slow, "a hundred times the messages");
}

#[test]
fn parent_directories_are_created() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("a/b/c.mcap");
    write_all(&path, BagWriterOptions::default(), &run(1));
    assert_eq!(Bag::open(&path).expect("open").messages.len(), 23);
}

#[test]
fn a_topic_keeps_its_type() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut writer =
        BagWriter::create(&dir.path().join("t.mcap"), &BTreeMap::new()).expect("create");
    writer
        .write_msg(&topics::CLOCK, &Clock::default())
        .expect("write");
    let wrong = Topic::<Command>::new(topics::CLOCK.name);
    match writer.write_msg(&wrong, &Command::default()) {
        Err(BagError::TypeMismatch {
            topic,
            registered,
            given,
        }) => {
            assert_eq!(topic, "/plant/clock");
            assert_eq!(registered, Clock::TYPE_NAME);
            assert_eq!(given, Command::TYPE_NAME);
        }
        other => panic!("expected TypeMismatch, got {other:?}"),
    }
}

#[test]
fn zero_options_are_rejected() {
    let dir = tempfile::tempdir().expect("tempdir");
    let options = BagWriterOptions {
        flush_every_ns: 0,
        ..Default::default()
    };
    match BagWriter::create_with(&dir.path().join("o.mcap"), &BTreeMap::new(), options) {
        Err(BagError::BadOption {
            name: "flush_every_ns",
            value: 0,
        }) => {}
        other => panic!("expected BadOption, got {:?}", other.map(|_| ())),
    }
}
