//! `flatflow bench compose --quick` and `flatflow bench swarm --quick` as a user runs them,
//! from the repository's root on the image built once for these tests: one real-time compose
//! project flown, its bag read, and no project left behind; the swarm stack on two engines,
//! its lock-step bag equal to the in-process flight, and no swarm left.

use super::project::{clear_variables, engine};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Removes the bag the benchmark leaves in the repository's ./bags, on every path.
struct RemoveBag(PathBuf);

impl Drop for RemoveBag {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

#[test]
fn the_compose_benchmark_flies_a_vehicle_and_brings_its_project_down() {
    let Some(_serial) = engine() else { return };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let _bag = RemoveBag(root.join("bags/compose-fleet-1.mcap"));
    let dir = tempfile::tempdir().unwrap();
    let mut c = Command::new(env!("CARGO_BIN_EXE_flatflow"));
    clear_variables(&mut c);
    let out = c
        .args(["bench", "compose", "--quick", "--out"])
        .arg(dir.path())
        .current_dir(root)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "flatflow bench compose: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let md = std::fs::read_to_string(dir.path().join("compose.md")).unwrap();
    assert!(md.contains("`flatflow bench compose --vehicles 1`"), "{md}");
    assert!(md.contains("\nVerdict: "), "{md}");
    let json = std::fs::read_to_string(dir.path().join("compose.json")).unwrap();
    let doc: serde_json::Value = serde_json::from_str(&json).unwrap();
    let vehicles = doc["figures"]["vehicles"].as_array().expect("vehicles");
    assert_eq!(vehicles.len(), 1, "{doc}");
    let v = &vehicles[0];
    assert_eq!(v["up_ok"], true, "{v}");
    assert_eq!(v["transport"], "zenoh", "{v}");
    assert!(v["rms_m"].as_f64().unwrap() > 0.0, "{v}");
    assert!(v["ticks"].as_u64().unwrap() > 0, "a real-time bag: {v}");
    assert!(v["to_plant_p99_ms"].as_f64().unwrap() > 0.0, "{v}");
    let left = Command::new("docker")
        .args(["ps", "-a", "-q", "--filter"])
        .arg("label=com.docker.compose.project=flatflow-fleet-1")
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&left.stdout).trim().is_empty(),
        "the project's containers are gone"
    );
}

#[test]
fn the_swarm_benchmark_flies_on_two_engines_and_leaves_no_swarm() {
    let Some(_serial) = engine() else { return };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let mut c = Command::new(env!("CARGO_BIN_EXE_flatflow"));
    clear_variables(&mut c);
    let out = (c.args(["bench", "swarm", "--quick", "--out"]))
        .arg(dir.path())
        .current_dir(root)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "flatflow bench swarm: {stderr}");
    let md = std::fs::read_to_string(dir.path().join("swarm.md")).unwrap();
    assert!(
        md.contains("`flatflow bench swarm --min 1 --max 1`"),
        "{md}"
    );
    assert!(md.contains("lock-step bag is **identical**"), "{md}");
    assert!(md.contains("every task ran on its role's node"), "{md}");
    let json = std::fs::read_to_string(dir.path().join("swarm.json")).unwrap();
    let doc: serde_json::Value = serde_json::from_str(&json).unwrap();
    let flights = doc["figures"]["flights"].as_array().expect("flights");
    assert_eq!(
        flights.len(),
        2,
        "lock-step, then one real-time vehicle: {doc}"
    );
    let rt = &flights[1]["report"];
    assert!(rt["worst_to_plant_p99_ms"].as_f64().unwrap() > 0.0, "{rt}");
    let state = Command::new("docker")
        .args(["info", "--format", "{{.Swarm.LocalNodeState}}"])
        .output()
        .unwrap();
    assert_eq!(String::from_utf8_lossy(&state.stdout).trim(), "inactive");
}
