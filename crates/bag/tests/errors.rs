//! Bags that cannot be read, and messages that do not decode, give specific errors.

mod common;

use common::*;
use flatflow_bag::{Bag, BagError, BagWriter, BagWriterOptions};
use flatflow_msgs::*;
use std::collections::BTreeMap;

#[test]
fn a_missing_file_is_not_found() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("nope.mcap");
    match Bag::open(&path) {
        Err(BagError::NotFound { path: p }) => assert_eq!(p, path),
        other => panic!("expected NotFound, got {other:?}"),
    }
}

#[test]
fn a_file_that_is_not_mcap_is_rejected() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cases: [&[u8]; 3] = [b"", b"\x89MCA", b"# not a bag, a config file\nkp = 1.0\n"];
    for (i, content) in cases.into_iter().enumerate() {
        let path = dir.path().join(format!("garbage_{i}.mcap"));
        std::fs::write(&path, content).expect("write");
        match Bag::open(&path) {
            Err(BagError::NotMcap { found, .. }) => {
                assert_eq!(found, content[..content.len().min(8)])
            }
            other => panic!("{content:?}: expected NotMcap, got {other:?}"),
        }
    }
}

#[test]
fn a_damaged_chunk_is_corrupt_not_truncated() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("damaged.mcap");
    write_all(&path, small_chunks(), &run(3));
    let mut bytes = std::fs::read(&path).expect("read");
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("a summary");
    let chunk = &summary.chunk_indexes[1];
    let middle = (chunk.chunk_start_offset + chunk.chunk_length / 2) as usize;
    bytes[middle] ^= 0xff;
    std::fs::write(&path, &bytes).expect("write");
    match Bag::open(&path) {
        Err(BagError::Corrupt { path: p, .. }) => assert_eq!(p, path),
        other => panic!("expected Corrupt, got {other:?}"),
    }
}

#[test]
fn a_bad_payload_names_its_topic_and_index() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("bad.mcap");
    let mut writer = BagWriter::create_with(&path, &BTreeMap::new(), BagWriterOptions::default())
        .expect("create");
    let info = flatflow_msgs::TopicInfo::of(topics::COMMAND);
    writer
        .write_msg(&topics::COMMAND, &Command::default())
        .expect("write");
    writer
        .write(
            info.name,
            info.type_name,
            info.schema,
            1,
            &[0x00, 0x01, 0x00, 0x00, 0x07],
        )
        .expect("write");
    writer.finish().expect("finish");

    let err = Bag::open(&path)
        .expect("open")
        .decode(&topics::COMMAND)
        .expect_err("a bad payload");
    match &err {
        BagError::Decode {
            topic,
            index: 1,
            source: MsgError::Malformed { .. },
        } => {
            assert_eq!(topic, "/controller/command")
        }
        other => panic!("expected Decode at #1, got {other:?}"),
    }
    let text = err.to_string();
    assert!(
        text.contains("/controller/command") && text.contains("#1"),
        "{text}"
    );
}

#[test]
fn decoding_as_another_type_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("typed.mcap");
    write_all(&path, BagWriterOptions::default(), &run(1));
    let bag = Bag::open(&path).expect("open");
    match bag.decode(&Topic::<Clock>::new(topics::COMMAND.name)) {
        Err(BagError::WrongType {
            topic,
            expected,
            found,
        }) => {
            assert_eq!(
                (topic.as_str(), expected),
                ("/controller/command", Clock::TYPE_NAME)
            );
            assert_eq!(found, Command::TYPE_NAME);
        }
        other => panic!("expected WrongType, got {other:?}"),
    }
}

#[test]
fn a_bag_cannot_be_created_where_a_file_blocks_the_directory() {
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(dir.path().join("file"), b"x").expect("write");
    match BagWriter::create(&dir.path().join("file/run.mcap"), &BTreeMap::new()) {
        Err(BagError::Create { .. }) => {}
        other => panic!("expected Create, got {:?}", other.map(|_| ())),
    }
}

/// Regressions (cargo fuzz, target `bag`; the inputs are the fuzzer's): a chunk whose header
/// claims an enormous decompressed size, and a record inside a chunk claiming an enormous
/// length, made the MCAP reader allocate what they claimed and panic (capacity overflow, or
/// an allocation too large); a string claiming 4 GiB in a small record. Each is an error.
#[test]
fn forged_lengths_are_corrupt_bags_not_panics() {
    for name in [
        "chunk-claims-huge-size",
        "record-in-chunk-claims-huge-length",
        "string-claims-4gib",
    ] {
        let path = format!("{}/tests/fuzz/{name}.mcap", env!("CARGO_MANIFEST_DIR"));
        match Bag::open(std::path::Path::new(&path)) {
            Err(BagError::Corrupt { .. }) => {}
            other => panic!("{name}: expected Corrupt, got {other:?}"),
        }
    }
}

/// Regression (cargo fuzz, target `bag`, the fuzzer's input): an attachment record too short
/// for its own header made mcap's record parser index past its end and panic. Bags have no
/// attachments: the reader skips records it does not read, so this file opens, empty and cut.
#[test]
fn a_short_attachment_record_is_skipped_not_a_panic() {
    let path = format!(
        "{}/tests/fuzz/short-attachment.mcap",
        env!("CARGO_MANIFEST_DIR")
    );
    match Bag::open(std::path::Path::new(&path)) {
        Ok(bag) => assert!(bag.truncated && bag.messages.is_empty(), "{bag:?}"),
        Err(BagError::Corrupt { .. }) => {}
        Err(other) => panic!("expected a cut bag or Corrupt, got {other:?}"),
    }
}
