//! End-to-end: `flatflow seeds` on a small data set (one training loop each way, two
//! training seeds of two epochs, one flight seed): the study's files, model reuse on a second
//! run, the report rebuilt from study.json alone, and a wrong trajectory refused up front.

mod common;

use flatflow_seedstudy::{Shaper, StudyData};
use std::path::Path;

const FLATFLOW: &str = env!("CARGO_BIN_EXE_flatflow");

fn ok(args: &[&str]) -> String {
    common::run_ok(FLATFLOW, args)
}

fn path(p: &Path) -> &str {
    p.to_str().expect("UTF-8 temp path")
}

#[test]
fn a_small_study_writes_its_report_reuses_its_models_and_rebuilds_from_its_data() {
    let dir = tempfile::tempdir().unwrap();
    let (data, work, out) = (
        dir.path().join("dataset.csv"),
        dir.path().join("work"),
        dir.path().join("out"),
    );
    ok(&[
        "collect",
        "--trajectories",
        "train-1",
        "--loops",
        "1",
        "--bags",
        path(&dir.path().join("train")),
        "--out",
        path(&data),
    ]);
    let study = [
        "seeds",
        "--k",
        "2",
        "--flight-seeds",
        "1",
        "--epochs",
        "2",
        "--test",
        "test-1",
        "--unseen",
        "unseen-1",
        "--data",
        path(&data),
        "--work",
        path(&work),
        "--out",
        path(&out),
    ];
    let first = ok(&study);
    assert!(!first.contains("reusing"), "{first}");
    let s = StudyData::read(&out.join("study.json")).unwrap();
    // per trajectory: PD, FMPC, FMPC-c once; four shaped methods once per training seed
    assert_eq!(s.flights.len(), 2 * (3 + 4 * 2));
    assert_eq!(s.models.len(), 4);
    assert!(s
        .flights
        .iter()
        .all(|f| f.rms_m.is_some_and(|r| r.is_finite() && r > 0.0)));
    let shaped = s.flights.iter().filter(|f| f.method.shaper.is_some());
    assert!(shaped
        .clone()
        .all(|f| f.shaped_windows + f.shaper_fallbacks > 0));
    let hashes: std::collections::BTreeSet<_> = s.models.iter().map(|m| &m.weights_fnv1a).collect();
    assert_eq!(
        hashes.len(),
        4,
        "two seeds of two architectures: four different networks"
    );
    for m in &s.models {
        let dir = work.join("models").join(format!("seed-{:02}", m.seed));
        assert!(dir.join(format!("{}.onnx", m.shaper.file_stem())).exists());
    }
    assert!(s.models.iter().any(|m| m.shaper == Shaper::Densenet));
    let readme = std::fs::read_to_string(out.join("README.md")).unwrap();
    for part in [
        "## Verdicts",
        "### test-1",
        "### unseen-1",
        "FMPC+DenseNet - FMPC+DNN",
        "## The models",
    ] {
        assert!(readme.contains(part), "{part:?} in\n{readme}");
    }
    assert!(out.join("test-1.svg").exists() && out.join("unseen-1.svg").exists());
    assert_eq!(
        std::fs::read_dir(work.join("flights")).unwrap().count(),
        0,
        "bags removed"
    );

    let second = ok(&study);
    assert_eq!(second.matches("reusing").count(), 4, "{second}");
    let again = StudyData::read(&out.join("study.json")).unwrap();
    assert_eq!(
        again.flights, s.flights,
        "same models, same seeds: the same flights"
    );
    assert_eq!(again.seconds.train_s, 0.0);

    let written = std::fs::read_to_string(out.join("README.md")).unwrap();
    std::fs::remove_file(out.join("README.md")).unwrap();
    ok(&["seeds", "--report-only", "--out", path(&out)]);
    let rebuilt = std::fs::read_to_string(out.join("README.md")).unwrap();
    assert_eq!(rebuilt, written, "the report is a function of study.json");

    let mut wrong = study.to_vec();
    let i = wrong.iter().position(|a| *a == "unseen-1").unwrap();
    wrong[i] = "no-such-trajectory";
    let refused = std::process::Command::new(FLATFLOW)
        .args(&wrong)
        .output()
        .expect("flatflow runs");
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(
        !refused.status.success() && err.contains("no-such-trajectory"),
        "{err}"
    );
}
