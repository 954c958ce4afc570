//! End-to-end through the real `flatflow` binary.

mod common;

use std::process::Command;

fn flatflow() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_flatflow"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

/// Fails the test with the command's stderr unless it exited 0.
fn succeeded(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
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
    succeeded(&out);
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
    succeeded(&out);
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
    let fox = ["--transport", "inproc", "--foxglove", "127.0.0.1:0"];
    let tiny = "bags/fixtures/tiny.mcap";
    let twice = [&["replay", tiny, tiny][..], &fox].concat();
    let unprefixed = [&["replay", tiny, "--prefix", "x"][..], &fox].concat();
    let lost = [&["replay", "/nonexistent.mcap"][..], &fox].concat();
    let cases: [(&[&str], &str); 14] = [
        (
            &["run", "--trajectory", "/nonexistent/t.toml"],
            "cannot read /nonexistent/t.toml",
        ),
        (&["run", "--vehicle", "Cargo.toml"], "vehicle file"),
        (&["analyze", "/nonexistent.mcap"], "nonexistent.mcap"),
        (&["run", "--wind", "1,2"], "three comma-separated numbers"),
        (
            &["run", "--physics-hz", "150"],
            "must be in [200, 10000] Hz",
        ),
        (
            &["run", "--physics-hz", "450"],
            "physics_hz must be a whole multiple of it",
        ),
        (
            &["run", "--shaper", "dnn", "--models", "/nonexistent"],
            "shaper model /nonexistent/dnn.onnx (from --models)",
        ),
        (
            &["study", "/nonexistent/study.toml"],
            "reading /nonexistent/study.toml",
        ),
        (
            &[
                "study",
                "config/studies/robustness.toml",
                "--only",
                "hurricane",
            ],
            "--only \"hurricane\": no such condition",
        ),
        (&lost, "nonexistent.mcap"),
        (&twice, "give each its own --prefix"),
        (&unprefixed, "a prefix starts with /"),
        (
            &["replay", tiny, tiny],
            "several bags are replayed to Foxglove only",
        ),
        (
            &["review", tiny, "--foxglove", "127.0.0.1:0"],
            "no `run_config` metadata",
        ),
    ];
    for (args, needle) in cases {
        let out = flatflow().args(args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} should fail");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

#[test]
fn a_file_that_is_not_mcap_is_said_once() {
    let dir = common::tmp();
    let notes = dir.path().join("notes.txt");
    std::fs::write(&notes, "hello\n").unwrap();
    let out = flatflow().arg("analyze").arg(&notes).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.matches("is not an MCAP file").count(), 1, "{err}");
}

/// The study runs every condition (wind, another vehicle) and summarizes them; the conditions
/// really reach the plant (different errors) and the shaped method gets its improvement.
#[test]
fn study_flies_every_condition_and_writes_the_summary() {
    let dir = common::tmp();
    let file = dir.path().join("study.toml");
    let study = format!(
        r#"description = "test study"
methods = ["fmpc", "fmpc-dnn"]
trajectories = ["{}"]
trials = 1
[[conditions]]
name = "calm"
note = "nominal"
[[conditions]]
name = "windy"
note = "3 m/s"
wind_mps = [3.0, 0.0, 0.0]
[[conditions]]
name = "drag"
note = "twice the drag"
vehicle = "vehicles/ardrone-drag.toml"
"#,
        common::short_trajectory()
    );
    std::fs::write(&file, study).unwrap();
    let out_dir = dir.path().join("out");
    let out = flatflow()
        .arg("study")
        .arg(&file)
        .arg("--bags")
        .arg(dir.path().join("bags"))
        .arg("--out")
        .arg(&out_dir)
        .args(["--settle", "0.5"])
        .output()
        .unwrap();
    succeeded(&out);
    let summary = std::fs::read_to_string(out_dir.join("summary.md")).unwrap();
    let mut fmpc_rms = Vec::new();
    for name in ["calm", "windy", "drag"] {
        let row = summary
            .lines()
            .find(|l| l.starts_with(&format!("| {name} |")))
            .unwrap_or_else(|| panic!("no {name} row in\n{summary}"));
        assert!(
            row.contains(" %)"),
            "shaped method without improvement: {row}"
        );
        let m: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out_dir.join(name).join("metrics.json")).unwrap(),
        )
        .unwrap();
        let runs = m["runs"].as_array().unwrap();
        assert_eq!(runs.len(), 2, "{name}: one run per method");
        fmpc_rms.push(runs[0]["rms_7hz"].as_f64().unwrap());
    }
    assert!(
        fmpc_rms[0] != fmpc_rms[1] && fmpc_rms[0] != fmpc_rms[2],
        "conditions must change the flight: {fmpc_rms:?}"
    );
}

#[test]
fn physics_hz_sets_the_vehicles_step_in_the_run_file() {
    let toml = |extra: &[&str]| {
        let out = flatflow().arg("config").args(extra).output().unwrap();
        succeeded(&out);
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let line = |t: &str| {
        t.lines()
            .find(|l| l.trim_start().starts_with("physics_hz"))
            .map(str::to_owned)
    };
    assert_eq!(line(&toml(&[])).as_deref(), Some("physics_hz = 400.0"));
    let fast = toml(&["--physics-hz", "4000"]);
    assert_eq!(
        line(&fast).as_deref(),
        Some("physics_hz = 4000.0"),
        "{fast}"
    );
}

/// `--logs` keeps service processes' stderr: an in-process flight has none and says so
/// before it flies.
#[test]
fn logs_are_refused_in_process() {
    let out = flatflow()
        .args(["run", "--transport", "inproc", "--logs", "unused-logs"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "accepted: {err}");
    assert!(
        err.contains("--logs needs the services as processes"),
        "{err}"
    );
}

/// `flatflow config` takes what the run file holds, and refuses what only a flight uses
/// rather than drop it unseen.
#[test]
fn config_refuses_options_of_the_flight_only() {
    for extra in [["--realtime"], ["--json"]] {
        let out = flatflow().arg("config").args(extra).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{extra:?} accepted");
        assert!(
            err.contains(&format!("unexpected argument '{}'", extra[0])),
            "{err}"
        );
    }
    let out = flatflow()
        .args(["config", "--controller", "pd", "--seed", "7"])
        .output()
        .unwrap();
    succeeded(&out);
    let toml = String::from_utf8_lossy(&out.stdout);
    assert!(toml.contains("seed = 7"), "{toml}");
}
