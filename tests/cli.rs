//! End-to-end through the real `flatflow` binary.

mod common;

use std::process::Command;

fn flatflow() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_flatflow"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

#[test]
fn run_json_then_analyze_the_bag() {
    let dir = common::tmp();
    let bag = dir.path().join("cli.mcap");
    let out = flatflow()
        .args([
            "run",
            "--controller",
            "pd",
            "--trajectory",
            &common::short_trajectory(),
            "--settle",
            "0.5",
            "--json",
            "--bag",
        ])
        .arg(&bag)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rms = v["metrics"]["rms_7hz"].as_f64().unwrap();
    assert!(rms > 0.0 && rms < 0.5, "{v}");
    let report = dir.path().join("report");
    let out = flatflow()
        .arg("analyze")
        .arg(&bag)
        .arg("--out")
        .arg(&report)
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let again: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        again[0]["rms_7hz"].as_f64().unwrap(),
        rms,
        "offline analysis equals the run's own"
    );
    assert!(report.join("report.md").exists());
}

#[test]
fn bad_input_gives_a_clear_error_and_exit_code() {
    let cases: [(&[&str], &str); 4] = [
        (
            &["run", "--trajectory", "/nonexistent/t.toml"],
            "cannot read /nonexistent/t.toml",
        ),
        (&["run", "--vehicle", "Cargo.toml"], "vehicle file"),
        (&["analyze", "/nonexistent.mcap"], "nonexistent.mcap"),
        (&["run", "--wind", "1,2"], "three comma-separated numbers"),
    ];
    for (args, needle) in cases {
        let out = flatflow().args(args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} should fail");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}
