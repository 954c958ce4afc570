//! A bag cut short (what SIGKILL leaves) opens with every message of its complete chunks.

mod common;

use common::*;
use flatflow_bag::{Bag, BagError, BagWriter, BagWriterOptions};
use flatflow_msgs::*;
use std::path::Path;

/// A finished bag's bytes, and for each chunk the offset where it ends and the number of
/// messages up to and including it.
fn finished_bag(path: &Path) -> (Vec<u8>, Vec<(usize, usize)>) {
    write_all(path, small_chunks(), &run(6));
    let bytes = std::fs::read(path).expect("read");
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("a summary");
    let mut total = 0;
    let mut ends = Vec::new();
    for index in &summary.chunk_indexes {
        total += summary.stream_chunk(&bytes, index).expect("chunk").count();
        ends.push((
            (index.chunk_start_offset + index.chunk_length) as usize,
            total,
        ));
    }
    (bytes, ends)
}

/// Messages a reader must return for a file cut at `cut`.
fn complete_before(ends: &[(usize, usize)], cut: usize) -> usize {
    ends.iter()
        .take_while(|&&(end, _)| end <= cut)
        .last()
        .map_or(0, |&(_, n)| n)
}

fn open_cut(dir: &Path, bytes: &[u8], cut: usize) -> Result<Bag, BagError> {
    let path = dir.join(format!("cut_{cut}.mcap"));
    std::fs::write(&path, &bytes[..cut]).expect("write cut");
    Bag::open(&path)
}

#[test]
fn a_cut_file_reads_up_to_the_last_complete_chunk() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (bytes, ends) = finished_bag(&dir.path().join("full.mcap"));
    assert!(ends.len() >= 4, "{} chunks", ends.len());
    let all = expected(&run(6));
    let (last_end, _) = ends[ends.len() - 1];
    let (before_last, _) = ends[ends.len() - 2];
    let cuts = [
        8 + 20,                       // inside the header record
        ends[0].0 - 1,                // inside the first chunk
        ends[1].0,                    // right after the second chunk
        (ends[1].0 + ends[2].0) / 2,  // inside the third chunk
        before_last + 10,             // inside the last chunk's header
        (before_last + last_end) / 2, // inside the last chunk
        last_end - 1,                 // one byte short of the last chunk
        last_end + 5,                 // inside the last message index
        bytes.len() - 30,             // inside the summary
        bytes.len() - 1,              // inside the end magic
    ];
    for cut in cuts {
        let bag = open_cut(dir.path(), &bytes, cut).unwrap_or_else(|e| panic!("cut {cut}: {e}"));
        assert!(bag.truncated, "cut at {cut} of {}", bytes.len());
        assert_eq!(
            bag.messages,
            all[..complete_before(&ends, cut)],
            "cut at {cut}"
        );
        if cut >= ends[0].0 {
            assert_eq!(bag.metadata, metadata(), "cut at {cut}");
        }
    }
    assert_eq!(complete_before(&ends, bytes.len() - 1), all.len());
}

#[test]
fn every_cut_opens_with_a_prefix_of_the_messages() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (bytes, ends) = finished_bag(&dir.path().join("full.mcap"));
    let all = expected(&run(6));
    for cut in (0..bytes.len()).step_by(97) {
        match open_cut(dir.path(), &bytes, cut) {
            Ok(bag) => {
                assert!(bag.truncated, "cut at {cut}");
                assert_eq!(
                    bag.messages,
                    all[..complete_before(&ends, cut)],
                    "cut at {cut}"
                );
            }
            Err(BagError::NotMcap { .. }) => assert!(cut < 8, "cut at {cut}"),
            Err(e) => panic!("cut at {cut}: {e}"),
        }
    }
}

#[test]
fn a_killed_writer_leaves_its_flushed_chunks() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("killed.mcap");
    let samples = run(4);
    let (flushed, in_flight) = samples.split_at(40);
    let options = BagWriterOptions {
        compress: false,
        flush_every_ns: u64::MAX,
        ..Default::default()
    };
    let mut writer = BagWriter::create_with(&path, &metadata(), options).expect("create");
    write_samples(&mut writer, flushed);
    writer.flush().expect("flush");
    write_samples(&mut writer, in_flight);
    // What SIGKILL does: no drop, no finish; only what reached the OS is in the file.
    std::mem::forget(writer);
    let size = std::fs::metadata(&path).expect("stat").len();
    assert!(
        size > 30_000,
        "part of the open chunk reached the file ({size} bytes)"
    );

    let bag = Bag::open(&path).expect("open");
    assert!(bag.truncated);
    assert_eq!(bag.messages, expected(&samples)[..40]);
    assert_eq!(bag.metadata, metadata());
    assert_eq!(bag.decode(&topics::MEASUREMENT).expect("decode").len(), 18);
}

#[test]
fn a_writer_killed_before_any_message_leaves_an_empty_bag() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("early.mcap");
    std::mem::forget(BagWriter::create(&path, &metadata()).expect("create"));
    let bag = Bag::open(&path).expect("open");
    assert!(bag.truncated && bag.messages.is_empty());
    assert_eq!(bag.metadata, metadata());
}

/// Set in the child process of [`sigkill_leaves_the_flushed_chunks`]: the bag to write.
const CHILD_ENV: &str = "FLATFLOW_BAG_SIGKILL_CHILD";
/// How long either process waits for the other before giving up.
const DEADLINE: std::time::Duration = std::time::Duration::from_secs(60);

/// The child: writes and flushes 5 ticks, writes 3 more without flushing, says it is ready by
/// creating `<bag>.ready`, then waits to be killed (and exits after [`DEADLINE`] if it is not).
fn sigkill_child(path: &Path) {
    let samples = run(8);
    let options = BagWriterOptions {
        compress: false,
        flush_every_ns: u64::MAX,
        ..Default::default()
    };
    let mut writer = BagWriter::create_with(path, &metadata(), options).expect("create");
    write_samples(&mut writer, &samples[..5 * 23]);
    writer.flush().expect("flush");
    write_samples(&mut writer, &samples[5 * 23..]);
    std::fs::write(path.with_extension("ready"), b"").expect("ready marker");
    std::thread::sleep(DEADLINE);
}

#[test]
fn sigkill_leaves_the_flushed_chunks() {
    if let Some(path) = std::env::var_os(CHILD_ENV) {
        return sigkill_child(Path::new(&path));
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("sigkill.mcap");
    let exe = std::env::current_exe().expect("test binary");
    let mut child = std::process::Command::new(exe)
        .args([
            "sigkill_leaves_the_flushed_chunks",
            "--exact",
            "--nocapture",
        ])
        .env(CHILD_ENV, &path)
        .stdout(std::process::Stdio::null())
        .spawn()
        .expect("spawn the writer");
    let start = std::time::Instant::now();
    while !path.with_extension("ready").exists() {
        if start.elapsed() > DEADLINE || child.try_wait().ok().flatten().is_some() {
            let _ = child.kill();
            panic!("the writer did not get ready within {DEADLINE:?}");
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    child.kill().expect("SIGKILL"); // Child::kill sends SIGKILL on Unix
    child.wait().expect("reap");

    let bag = Bag::open(&path).expect("open");
    assert!(bag.truncated);
    assert_eq!(bag.messages, expected(&run(8))[..5 * 23]);
    assert_eq!(bag.metadata, metadata());
}
