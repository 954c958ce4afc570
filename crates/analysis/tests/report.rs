//! `write_report` and `write_json` on runs with known errors.

mod common;

use common::*;
use flatflow_analysis::{
    analyze_bag, write_report, write_report_with, AnalysisError, AnalyzeOptions, ReportOptions,
    RunAnalysis,
};
use std::path::Path;

/// PD and FMPC on two trajectories, two seeds each: PD off by 0.2 / 0.4 m, FMPC by 0.1 /
/// 0.2 m, so FMPC is exactly 50 % better; a third method flies test-1 only.
fn runs(dir: &Path) -> Vec<RunAnalysis> {
    let mut out = Vec::new();
    for trajectory in ["test-1", "test-2"] {
        for (label, base) in [("PD", 0.2), ("FMPC", 0.1)] {
            for seed in 1..=2u64 {
                let cfg = config(label, seed, trajectory);
                let name = format!("{label}-{trajectory}-{seed}.mcap");
                let bag = offset_bag(dir, &name, &cfg, [base * seed as f64, 0.0, 0.0]);
                out.push(analyze_bag(&bag, &AnalyzeOptions::default()).expect("analyze"));
            }
        }
    }
    let cfg = config("FMPC+DenseNet", 1, "test-1");
    let bag = offset_bag(dir, "dense.mcap", &cfg, [0.0, 0.03, 0.0]);
    out.push(analyze_bag(&bag, &AnalyzeOptions::default()).expect("analyze"));
    out
}

fn non_empty_svg(path: &Path) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        text.len() > 1000 && text.contains("<svg"),
        "{}",
        path.display()
    );
    assert!(text.contains("<text"), "{} has no text", path.display());
}

#[test]
fn the_report_has_the_tables_the_improvements_and_the_figures() {
    let dir = tempfile::tempdir().expect("tempdir");
    let runs = runs(dir.path());
    let out = dir.path().join("report");
    let path = write_report(&runs, &out, "Test report", "Hand-made runs.").expect("report");
    assert_eq!(path, out.join("report.md"));
    let md = std::fs::read_to_string(&path).expect("read report");
    assert!(md.starts_with("# Test report\n\nHand-made runs."), "{md}");
    assert!(md.contains("| Method | test-1 | test-2 |"), "{md}");
    // PD: 0.2 and 0.4 m -> mean 0.3, sample std 0.1414; FMPC half of it.
    assert!(
        md.contains("| PD | 0.3000 ± 0.1414 (2) | 0.3000 ± 0.1414 (2) |"),
        "{md}"
    );
    assert!(md.contains("| FMPC | 0.1500 ± 0.0707 (2) |"), "{md}");
    assert!(md.contains("| FMPC+DenseNet | 0.0300 (1) | – |"), "{md}");
    assert!(md.contains("## Improvement over PD"), "{md}");
    assert!(
        md.contains("| FMPC | +50.0 % | +50.0 % | +50.0 % |"),
        "{md}"
    );
    assert!(md.contains("## Improvement over FMPC"), "{md}");
    assert!(
        md.contains("| PD | -100.0 % | -100.0 % | -100.0 % |"),
        "{md}"
    );
    assert!(
        md.contains("| FMPC+DenseNet | +80.0 % | – | +80.0 % |"),
        "{md}"
    );
    assert!(
        md.contains("| PD | test-2 | 2 | 0.4000 | 0.4000 | 0.4000 | 0 | 0 / 0 | no |"),
        "{md}"
    );
    for file in ["rms_bars.svg", "xy_1_test-1.svg", "xy_2_test-2.svg"] {
        assert!(
            md.contains(&format!("]({file})")),
            "{file} not linked:\n{md}"
        );
        non_empty_svg(&out.join(file));
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).expect("json"))
            .expect("parse json");
    assert_eq!(json["runs"].as_array().map(Vec::len), Some(9));
    assert_eq!(json["summary"]["methods"][2], "FMPC+DenseNet");
}

#[test]
fn a_report_needs_runs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let err = write_report(&[], dir.path(), "t", "").expect_err("no runs");
    assert!(matches!(err, AnalysisError::NoRuns), "{err:?}");
}

#[test]
fn options_leave_out_the_xy_plots_or_restrict_their_methods() {
    let dir = tempfile::tempdir().expect("tempdir");
    let runs = runs(dir.path());
    let bare = dir.path().join("bare");
    let opts = ReportOptions {
        no_xy_plots: true,
        ..Default::default()
    };
    let md =
        std::fs::read_to_string(write_report_with(&runs, &bare, "t", "", &opts).unwrap()).unwrap();
    assert!(
        !bare.join("xy_1_test-1.svg").exists() && !md.contains("xy_1_"),
        "{md}"
    );
    assert!(bare.join("rms_bars.svg").exists());

    let some = dir.path().join("some");
    let only_fmpc = ReportOptions {
        figure_methods: vec!["FMPC".into(), "not flown".into()],
        ..Default::default()
    };
    let md = std::fs::read_to_string(write_report_with(&runs, &some, "t", "", &only_fmpc).unwrap())
        .unwrap();
    let svg = std::fs::read_to_string(some.join("xy_1_test-1.svg")).unwrap();
    assert!(svg.contains("FMPC flown") && !svg.contains("PD flown"));
    let bars = std::fs::read_to_string(some.join("rms_bars.svg")).unwrap();
    let labels: Vec<&str> = bars.lines().map(str::trim).collect();
    assert!(
        labels.contains(&"FMPC") && !labels.contains(&"PD"),
        "bars show the chosen methods"
    );
    assert!(md.contains("| PD | 0.3000"), "the tables keep every method");
    // None of the listed methods flew: every method is drawn rather than an empty plot.
    let none = ReportOptions {
        figure_methods: vec!["LQR".into()],
        ..Default::default()
    };
    let other = dir.path().join("other");
    write_report_with(&runs, &other, "t", "", &none).unwrap();
    let svg = std::fs::read_to_string(other.join("xy_1_test-1.svg")).unwrap();
    assert!(svg.contains("PD flown") && svg.contains("FMPC flown"));
}
