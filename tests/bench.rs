//! `flatflow bench NAME --quick`: every benchmark of the harness at smoke-run size, as the
//! binary runs it, so that the harness cannot rot. The figures measure nothing here (a
//! loaded test machine, one short run); what is checked is that each benchmark flies, reads
//! its bags and writes its JSON, chart and markdown table, with the command line that flies
//! the same sizes again in it.
//! (The compose benchmark runs with the container tests, which build the image once.)

mod common;

use std::path::Path;
use std::process::Command;

/// Runs `flatflow bench NAME ARGS --quick --out DIR`; its JSON document.
fn quick(name: &str, args: &[&str], dir: &Path) -> serde_json::Value {
    bench(name, &[args, &["--quick"]].concat(), dir)
}

/// Runs `flatflow bench NAME ARGS --out DIR` (BENCHMARKS.md left alone); its JSON document,
/// after checking that the markdown names the command and has a table and a verdict.
fn bench(name: &str, args: &[&str], dir: &Path) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_flatflow"))
        .args(["bench", name])
        .args(args)
        .args(["--no-update", "--out"])
        .arg(dir)
        .output()
        .expect("flatflow bench runs");
    assert!(
        out.status.success(),
        "flatflow bench {name}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let md = std::fs::read_to_string(dir.join(format!("{name}.md"))).expect("NAME.md written");
    assert!(md.contains(&format!("`flatflow bench {name}")), "{md}");
    assert!(md.contains("\n|---"), "a table: {md}");
    assert!(md.contains("\nVerdict: "), "{md}");
    assert_eq!(
        String::from_utf8_lossy(&out.stdout),
        md,
        "stdout is NAME.md"
    );
    let json = std::fs::read_to_string(dir.join(format!("{name}.json"))).expect("NAME.json");
    let doc: serde_json::Value = serde_json::from_str(&json).expect("NAME.json parses");
    assert_eq!(doc["benchmark"], name);
    assert!(doc["machine"]["cores"].as_u64().unwrap_or(0) >= 1, "{doc}");
    doc
}

#[test]
fn throughput_flies_every_transport_once() {
    let dir = common::tmp();
    let doc = quick("throughput", &[], dir.path());
    let series = doc["figures"]["series"].as_array().expect("series");
    let transports: Vec<&str> = series
        .iter()
        .map(|s| s["transport"].as_str().unwrap())
        .collect();
    assert_eq!(transports, ["inproc", "iceoryx2", "zenoh"]);
    for s in series {
        let f = s["factors"].as_array().expect("factors");
        assert_eq!(f.len(), 1, "one quick run: {s}");
        assert!(f[0].as_f64().unwrap() > 0.0, "{s}");
        // Every service logged its stage times, over processes as in-process.
        let stages = &s["stages"];
        let services = stages["services"]
            .as_object()
            .expect("stage times per service");
        let names: Vec<&str> = services.keys().map(String::as_str).collect();
        let mut all: Vec<&str> = (flatflow_msgs::graph::services().iter())
            .map(|s| s.kind.name())
            .collect();
        all.sort_unstable();
        assert_eq!(names, all, "{s}");
        assert!(stages["ticks"].as_u64().unwrap_or(0) > 100, "{s}");
        for (name, t) in services {
            assert!(t["lifetime_us"].as_u64().unwrap_or(0) > 0, "{name}: {t}");
        }
    }
    assert!(dir.path().join("throughput.svg").exists());
    // The command recorded flies the quick sizes again, without --quick.
    let command = doc["command"].as_str().unwrap();
    assert_eq!(command, "flatflow bench throughput --runs 1 --loops 1");
    let args: Vec<&str> = command.split(' ').skip(3).collect();
    let again = bench("throughput", &args, &dir.path().join("again"));
    assert_eq!(again["figures"]["runs"], 1);
    assert_eq!(again["figures"]["loops"], 1);
    assert_eq!(again["command"], command);
}

#[test]
fn realtime_flies_both_transports_in_real_time_beside_a_lock_step_flight() {
    let dir = common::tmp();
    let doc = quick("realtime", &[], dir.path());
    let f = &doc["figures"];
    let lock = f["lock_step"].as_array().expect("lock_step");
    assert_eq!(lock.len(), 1, "one rate quick: {f}");
    assert_eq!(lock[0]["rate_hz"], 10);
    assert!(lock[0]["rms_7hz_m"].as_f64().unwrap() > 0.0, "{f}");
    let cases = f["cases"].as_array().expect("cases");
    let flown: Vec<(u64, &str, usize)> = cases
        .iter()
        .map(|c| {
            let n = c["flights"].as_array().map_or(0, Vec::len);
            (
                c["rate_hz"].as_u64().unwrap(),
                c["transport"].as_str().unwrap(),
                n,
            )
        })
        .collect();
    assert_eq!(flown, [(10, "iceoryx2", 1), (10, "zenoh", 1)]);
    let ticks = &cases[0]["flights"][0]["realtime"]["ticks"];
    for c in cases {
        let flight = &c["flights"][0];
        let rt = &flight["realtime"];
        // The plant ticks by the trajectory's length whatever the wall clock did.
        assert_eq!(&rt["ticks"], ticks, "{c}");
        let measured = rt["measured_ticks"].as_u64().unwrap();
        assert!(measured > 0 && measured <= ticks.as_u64().unwrap(), "{c}");
        assert!(rt["failsafe_ticks"].as_u64().unwrap() <= ticks.as_u64().unwrap());
        assert!(flight["rms_7hz_m"].as_f64().unwrap() > 0.0, "{c}");
        let hops = rt["hops"].as_array().expect("hops");
        let names: Vec<&str> = hops.iter().map(|h| h[0].as_str().unwrap()).collect();
        assert_eq!(names, flatflow_analysis::HOPS, "every hop measured: {c}");
        for h in &hops[4..] {
            let [p50, p99, max] = ["p50_ms", "p99_ms", "max_ms"].map(|k| h[1][k].as_f64().unwrap());
            assert!(0.0 < p50 && p50 <= p99 && p99 <= max, "{h}");
        }
    }
    assert_eq!(
        doc["command"],
        "flatflow bench realtime --runs 1 --rates 10"
    );
    assert!(dir.path().join("realtime.svg").exists());
}

#[test]
fn soak_flies_a_loop_reads_every_service_and_loses_nothing() {
    let dir = common::tmp();
    let keep = dir.path().join("kept");
    let doc = quick("soak", &["--keep", keep.to_str().unwrap()], dir.path());
    let s = &doc["figures"]["soak"];
    assert_eq!(s["loops"], 1, "{s}");
    assert_eq!(s["lost"], 0, "{s}");
    let ticks = s["ticks"].as_u64().unwrap();
    assert!(ticks > 0, "{s}");
    let messages = s["messages"].as_array().expect("messages");
    for m in messages {
        assert_eq!(m["published"], m["recorded"], "{m}");
    }
    let count = |topic: &str| {
        let m = messages.iter().find(|m| m["topic"] == topic);
        m.and_then(|m| m["recorded"].as_u64())
    };
    assert_eq!(
        count("/plant/realtime"),
        Some(ticks),
        "a record per tick: {s}"
    );
    assert!(count("/controller/command").unwrap_or(0) > 0, "{s}");
    let readings = s["services"]["readings"].as_object().expect("readings");
    let mut names: Vec<&str> = readings.keys().map(String::as_str).collect();
    let mut services: Vec<&str> = flatflow_msgs::ServiceKind::ALL
        .iter()
        .map(|k| k.name())
        .collect();
    names.sort_unstable();
    services.sort_unstable();
    assert_eq!(names, services, "every service process read");
    for (name, r) in readings {
        for at in ["first", "last"] {
            assert!(r[at]["rss_kib"].as_u64().unwrap() > 0, "{name}: {r}");
            assert!(r[at]["open_files"].as_u64().unwrap() > 0, "{name}: {r}");
        }
    }
    let windows = s["windows"].as_array().expect("windows");
    assert_eq!(windows.len(), 1, "one 5-minute window: {s}");
    assert_eq!(windows[0]["ticks"].as_u64(), Some(ticks));
    assert!(keep.join("soak.mcap").exists(), "--keep keeps the bag");
    let command = format!(
        "flatflow bench soak --loops 1 --transport iceoryx2 --keep {}",
        keep.display()
    );
    assert_eq!(doc["command"], command.as_str());
    assert!(dir.path().join("soak.svg").exists());
}

#[test]
fn fleet_flies_one_and_two_vehicles_over_both_transports() {
    let dir = common::tmp();
    let doc = quick("fleet", &[], dir.path());
    let cases = doc["figures"]["cases"].as_array().expect("cases");
    let flown: Vec<(u64, &str)> = cases
        .iter()
        .map(|c| {
            let case = &c["case"];
            (
                case["vehicles"].as_u64().unwrap(),
                case["transport"].as_str().unwrap(),
            )
        })
        .collect();
    assert_eq!(flown, [(1, "iceoryx2"), (2, "zenoh")]);
    for c in cases {
        let (case, summary) = (&c["case"], &c["summary"]);
        assert_eq!(
            (summary["ok"].as_u64(), summary["failed"].as_u64()),
            (Some(1), Some(0)),
            "{c}"
        );
        let report = &case["flights"][0]["report"];
        assert_eq!(
            report["vehicles"].as_array().map(Vec::len),
            case["vehicles"].as_u64().map(|n| n as usize),
            "{c}"
        );
        assert!(report["worst_rms_m"].as_f64().unwrap() > 0.0, "{c}");
        assert!(
            report["worst_to_plant_p99_ms"].as_f64().unwrap() > 0.0,
            "real time: {c}"
        );
    }
    assert_eq!(doc["command"], "flatflow bench fleet --quick");
    assert!(dir.path().join("fleet.svg").exists());
}

#[test]
fn secure_flies_plain_tcp_and_mutual_tls_once() {
    let dir = common::tmp();
    let doc = quick("secure", &[], dir.path());
    let series = doc["figures"]["series"].as_array().expect("series");
    let variants: Vec<&str> = series
        .iter()
        .map(|s| s["variant"].as_str().unwrap())
        .collect();
    assert_eq!(variants, ["plain", "tls"]);
    for s in series {
        let f = s["factors"].as_array().expect("factors");
        assert_eq!(f.len(), 1, "one quick run: {s}");
        assert!(f[0].as_f64().unwrap() > 0.0, "{s}");
        // One loop of test-1 and its clock's end, whatever the wall time.
        assert!(s["simulated_s"][0].as_f64().unwrap() > 1.0, "{s}");
    }
    let md = std::fs::read_to_string(dir.path().join("secure.md")).unwrap();
    assert!(
        md.contains("| plain TCP |") && md.contains("| mutual TLS + ACL |"),
        "{md}"
    );
    assert_eq!(doc["command"], "flatflow bench secure --runs 1 --loops 1");
    assert!(dir.path().join("secure.svg").exists());
}

#[test]
fn cvxopt_and_clarabel_solve_the_same_qp_to_the_same_objective() {
    let dir = common::tmp();
    let doc = quick("cvxopt", &[], dir.path());
    let f = &doc["figures"];
    assert_eq!(f["solves"], 50, "{f}");
    assert!(
        f["active_bounds"].as_u64().unwrap() > 0,
        "bounds active: {f}"
    );
    assert!(f["objectives_agree"].as_bool().unwrap(), "{f}");
    let solvers = f["solvers"].as_array().expect("solvers");
    assert_eq!(solvers.len(), 2);
    let objectives: Vec<f64> = solvers
        .iter()
        .map(|s| s["objective"].as_f64().unwrap())
        .collect();
    let diff = (objectives[0] - objectives[1]).abs() / objectives[0].abs();
    assert!(diff < 1e-6, "objectives {objectives:?}");
    for s in solvers {
        let times = s["times_us"].as_array().expect("times");
        assert_eq!(times.len(), 50, "every solve timed: {}", s["solver"]);
        assert!(
            times.iter().all(|t| t.as_f64().unwrap() > 0.0),
            "{}",
            s["solver"]
        );
    }
    assert!(solvers[0]["solver"]
        .as_str()
        .unwrap()
        .starts_with("CVXOPT 1."));
    assert_eq!(doc["command"], "flatflow bench cvxopt --solves 50");
    assert!(dir.path().join("cvxopt.svg").exists());
}

#[test]
fn review_serves_a_bag_times_its_seeks_and_a_whatif() {
    let dir = common::tmp();
    let doc = quick("review", &[], dir.path());
    let bags = doc["figures"]["bags"].as_array().expect("bags");
    assert_eq!(bags.len(), 1, "--quick: the short bag only");
    let b = &bags[0];
    assert_eq!(b["seek_ms"].as_array().map(Vec::len), Some(3), "{b}");
    assert_eq!(b["answer_ms"].as_array().map(Vec::len), Some(3), "{b}");
    assert!(b["messages"].as_u64().unwrap_or(0) > 1000, "{b}");
    assert!(b["whatif_ready_s"].as_f64().unwrap_or(0.0) > 0.0, "{b}");
}
