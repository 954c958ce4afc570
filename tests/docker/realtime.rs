//! compose.realtime.yaml as a user runs it (`scripts/compose_realtime up`): each container
//! under the scheduling policy of its rank, read from the host's /proc while the flight runs,
//! and the flight complete with no failsafe tick.

use super::common::{sched_of, SCHED_FIFO};
use super::project::{engine, skip, Project};
use flatflow_bag::Bag;
use flatflow_msgs::{topics, RealtimeDiag};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

/// Docker's parent cgroup under RT group scheduling (cgroup v1, cgroupfs driver).
const DOCKER_RT_RUNTIME: &str = "/sys/fs/cgroup/cpu/docker/cpu.rt_runtime_us";

/// Puts Docker's real-time budget back as it was (scripts/compose_realtime raises it) once
/// the project's containers are gone: declare it before the project.
struct SavedBudget(Option<String>);

impl SavedBudget {
    fn now() -> Self {
        Self(std::fs::read_to_string(DOCKER_RT_RUNTIME).ok())
    }
}

impl Drop for SavedBudget {
    fn drop(&mut self) {
        if !Path::new(DOCKER_RT_RUNTIME).exists() {
            return;
        }
        let was = self.0.as_deref().unwrap_or("0").trim().to_string();
        if let Err(e) = std::fs::write(DOCKER_RT_RUNTIME, &was) {
            eprintln!("warning: Docker's real-time budget not restored to {was}: {e}");
        }
    }
}

/// Why scripts/compose_realtime would stop on this host, if it would: under RT group
/// scheduling it raises Docker's real-time budget, which only root may do.
fn budget_unavailable() -> Option<String> {
    if !Path::new("/sys/fs/cgroup/cpu/cpu.rt_runtime_us").exists() || effective_uid() == Some(0) {
        return None;
    }
    let have = std::fs::read_to_string(DOCKER_RT_RUNTIME).ok();
    let have: u64 = have.and_then(|s| s.trim().parse().ok()).unwrap_or(0);
    let need = budgeted_containers() * PER_CONTAINER_RT_RUNTIME;
    (have < need)
        .then(|| format!("not root, and Docker's real-time budget, {have} µs/s, is under {need}"))
}

/// The real-time budget this test asks scripts/compose_realtime for per container, µs/s.
const PER_CONTAINER_RT_RUNTIME: u64 = 100_000;

/// Containers compose.realtime.yaml gives a budget (the `*realtime` anchor), counted as
/// scripts/compose_realtime's grep counts them: `  NAME: *realtime`, NAME in [a-z_-].
fn budgeted_containers() -> u64 {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("compose.realtime.yaml");
    let yaml = std::fs::read_to_string(&path).expect("compose.realtime.yaml is readable");
    let name = |n: &str| {
        !n.is_empty()
            && n.bytes()
                .all(|b| b.is_ascii_lowercase() || b == b'_' || b == b'-')
    };
    let anchored = |l: &&str| {
        l.strip_prefix("  ")
            .and_then(|r| r.strip_suffix(": *realtime"))
            .is_some_and(name)
    };
    yaml.lines().filter(anchored).count() as u64
}

/// This process's effective user id, from /proc/self/status.
fn effective_uid() -> Option<u32> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("Uid:"))?;
    line.split_whitespace().nth(2)?.parse().ok()
}

/// (policy, priority) of each running container's main process (the flatflow binary: the
/// image has no init), by compose service.
fn policies(p: &Project) -> BTreeMap<String, (u32, u32)> {
    p.running()
        .into_iter()
        .filter_map(|(service, pid)| {
            let (_, policy, prio) = sched_of(pid)?;
            Some((service, (policy, prio)))
        })
        .collect()
}

#[test]
fn the_realtime_override_ranks_each_container_and_flies_without_failsafe() {
    let Some(engine) = engine() else { return };
    if let Some(why) = budget_unavailable() {
        return skip(&why);
    }
    // Restored after the project's `down` (dropped first), read under the test lock.
    let _budget = SavedBudget::now();
    let p = Project::new(engine, "rt");
    // The ranks of `flatflow_service::priority_for` for P = 7, written out; the router
    // forwards every hop of the path and takes P.
    let wanted = BTreeMap::from([
        ("controller".to_string(), (SCHED_FIFO, 7)),
        ("estimator".to_string(), (SCHED_FIFO, 7)),
        ("logger".to_string(), (SCHED_FIFO, 1)),
        ("plant".to_string(), (SCHED_FIFO, 7)),
        ("reference".to_string(), (SCHED_FIFO, 6)),
        ("router".to_string(), (SCHED_FIFO, 7)),
        ("shaper".to_string(), (SCHED_FIFO, 6)),
    ]);
    let log = std::fs::File::create(p.dir.path().join("up.log")).unwrap();
    let mut up = p
        .compose_realtime(
            &[
                ("FLATFLOW_RT_PRIORITY", "7"),
                (
                    "FLATFLOW_CPU_RT_RUNTIME",
                    &PER_CONTAINER_RT_RUNTIME.to_string(),
                ),
                ("RUST_LOG", "warn,flatflow_plant=info"),
            ],
            &["up"],
        )
        .stdout(log.try_clone().unwrap())
        .stderr(log)
        .spawn()
        .expect("scripts/compose_realtime runs");
    // Each container's policy as last seen while it ran; looked at until all seven are
    // as wanted or `up` is over (at most three minutes).
    let mut seen = BTreeMap::new();
    let deadline = Instant::now() + Duration::from_secs(180);
    let status = loop {
        seen.extend(
            policies(&p)
                .into_iter()
                .filter(|(s, _)| wanted.contains_key(s)),
        );
        if let Some(status) = up.try_wait().unwrap() {
            break Some(status);
        }
        if Instant::now() > deadline {
            let _ = up.kill();
            break None;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let text = std::fs::read_to_string(p.dir.path().join("up.log")).unwrap_or_default();
    assert!(
        status.is_some_and(|s| s.success()),
        "the real-time compose flight failed:\n{text}"
    );
    assert_eq!(seen, wanted, "each container's (policy, priority)");
    let bag = Bag::open(&p.bag("compose")).expect("the bag opens");
    let diags: Vec<RealtimeDiag> = bag.decode(&topics::REALTIME).unwrap();
    assert!(diags.len() > 100, "{} real-time records", diags.len());
    let failsafe = diags.iter().filter(|d| d.failsafe != 0).count();
    assert_eq!(failsafe, 0, "failsafe ticks in a real-time compose flight");
}
