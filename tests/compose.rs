//! compose.yaml without containers: its zenoh router and each of its services started as a
//! process with the file's own command line (its host names, ports and volume paths mapped
//! onto this host), the run configuration written by its `config` service, in its start
//! order. The bag must equal the in-process run of that configuration. What this cannot
//! show: the image build and Docker's network (there is no Docker engine on the build
//! machines).

mod common;

use common::*;
use flatflow::pipeline::run_inproc;
use flatflow_core::config::RunConfig;
use flatflow_service::ServiceOptions;
use serde_yaml::Value;
use std::path::Path;
use std::process::{Child, Command, Stdio};

fn compose() -> Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/compose.yaml");
    serde_yaml::from_str(&std::fs::read_to_string(path).unwrap()).expect("compose.yaml parses")
}

fn strings(v: &Value, what: &str) -> Vec<String> {
    v.as_sequence()
        .unwrap_or_else(|| panic!("{what} is a list"))
        .iter()
        .map(|s| s.as_str().expect("string").to_string())
        .collect()
}

/// The file's paths and addresses on this host; any other absolute path fails the test, so a
/// change to compose.yaml that this test does not map is noticed.
fn mapped(arg: &str, endpoint: &str, config: &Path, bag: &Path) -> String {
    match arg {
        "tcp/0.0.0.0:7447" | "tcp/router:7447" => endpoint.to_string(),
        "/shared/run.toml" => config.display().to_string(),
        "/flatflow/bags/compose.mcap" => bag.display().to_string(),
        a if a.starts_with('/') => panic!("compose.yaml path {a} is not mapped by this test"),
        a => a.to_string(),
    }
}

fn start(argv: &[String], namespace: &str) -> Child {
    let mut c = Command::new(env!("CARGO_BIN_EXE_flatflow"));
    c.args(argv);
    if argv[0] == "service" {
        // One host runs many tests at once; compose runs one flight per network.
        c.args(["--namespace", namespace]);
    }
    let c = c.stdout(Stdio::piped()).spawn().expect("service starts");
    ready(c, &argv[..2].join(" "))
}

#[test]
fn the_compose_services_fly_the_in_process_flight() {
    let file = compose();
    let services = &file["services"];
    let dir = tmp();
    let (config, bag) = (dir.path().join("run.toml"), bag_in(&dir, "compose.mcap"));
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());

    // The `config` service: `sh -c "flatflow config ... > /shared/run.toml"`, defaults only.
    assert_eq!(
        strings(&services["config"]["entrypoint"], "entrypoint"),
        ["sh", "-c"]
    );
    let script = strings(&services["config"]["command"], "config command").join(" ");
    let script = script
        .replace("flatflow ", &format!("{} ", env!("CARGO_BIN_EXE_flatflow")))
        .replace("/shared/run.toml", &config.display().to_string());
    let status = Command::new("sh")
        .args(["-c", &script])
        .env_remove("FLATFLOW_CONTROLLER")
        .env_remove("FLATFLOW_SHAPER")
        .env_remove("FLATFLOW_TRAJECTORY")
        .status()
        .unwrap();
    assert!(status.success(), "{script}");
    let cfg = RunConfig::from_toml(&std::fs::read_to_string(&config).unwrap(), "run.toml").unwrap();

    // The router first, then what the plant depends on, then the plant.
    let plant_deps = strings(&services["plant"]["depends_on"], "plant depends_on");
    let order: Vec<&str> = ["router"]
        .into_iter()
        .chain(
            plant_deps
                .iter()
                .map(String::as_str)
                .filter(|s| *s != "router"),
        )
        .chain(["plant"])
        .collect();
    assert_eq!(order.len(), 7, "{order:?}");
    let namespace = format!("compose{}", std::process::id());
    let mut children: Vec<Child> = order
        .iter()
        .map(|name| {
            let argv: Vec<String> = strings(&services[*name]["command"], name)
                .iter()
                .map(|a| mapped(a, &endpoint, &config, &bag))
                .collect();
            start(&argv, &namespace)
        })
        .collect();
    let mut router = children.remove(0);
    for c in children.iter_mut().rev() {
        assert!(c.wait().unwrap().success());
    }
    // The router keeps running after the flight (compose: until Ctrl-C); SIGTERM ends it.
    let pid = router.id().to_string();
    assert!(Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .unwrap()
        .success());
    assert!(
        router.wait().unwrap().success(),
        "the router ends cleanly on SIGTERM"
    );

    let reference = bag_in(&dir, "inproc.mcap");
    run_inproc(&cfg, &reference, ServiceOptions::default()).unwrap();
    assert_same_bags(&reference, &bag, "in-process vs compose services");
}
