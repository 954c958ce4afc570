//! Real-time mode across processes, over zenoh and over iceoryx2: the controller process is
//! killed mid-flight; the plant must hold hover (failsafe) while commands are missing, record
//! the gap, and hand control back to a restarted controller. A stand-in controller that answers
//! after a known delay shows when a command is applied. `--rt-priority P` puts the control
//! path under SCHED_FIFO at P, the reference and the shaper at P - 1, the logger at 1.

mod common;

use common::*;
use flatflow_bag::Bag;
use flatflow_core::config::ControllerKind;
use flatflow_msgs::topics;
use std::path::Path;
use std::process::Child;
use std::time::Duration;

fn failsafe_flags(bag: &Path) -> Vec<(u64, u8)> {
    let bag = Bag::open(bag).unwrap();
    bag.decode(&topics::REALTIME)
        .unwrap()
        .iter()
        .map(|d| (d.tick, d.failsafe))
        .collect()
}

#[test]
fn killed_controller_means_hover_then_a_restarted_one_takes_over_zenoh() {
    killed_controller_then_restarted("zenoh");
}

#[test]
fn killed_controller_means_hover_then_a_restarted_one_takes_over_iceoryx2() {
    killed_controller_then_restarted("iceoryx2");
}

fn killed_controller_then_restarted(transport: &'static str) {
    let dir = tmp();
    let mut cfg = short_config(ControllerKind::Fmpc, false, 1);
    cfg.settle_s = 2.0;
    let config = run_file(&dir, &cfg);
    let bag = dir.path().join("rt.mcap");
    let s = Processes::new(transport, config, "rt", true);
    let mut logger = s.start_logger(&bag);
    let mut others: Vec<Child> = s.start_services(&["estimator", "reference", "shaper"]);
    let mut controller = s.start("controller", &s.connect());
    let mut plant = s.start("plant", &s.connect());
    std::thread::sleep(Duration::from_millis(2500));
    controller.kill().unwrap();
    controller.wait().unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let mut restarted = s.start("controller", &s.connect());
    assert!(
        plant.wait().unwrap().success(),
        "the plant flies through the gap"
    );
    for c in others.iter_mut().chain([&mut restarted, &mut logger]) {
        assert!(c.wait().unwrap().success());
    }
    let flags = failsafe_flags(&bag);
    let first = flags
        .iter()
        .position(|f| f.1 == 1)
        .expect("the gap is recorded as failsafe ticks");
    let last = flags.iter().rposition(|f| f.1 == 1).unwrap();
    assert!(
        first > 5,
        "the controller was flying before it was killed: {flags:?}"
    );
    assert!(
        flags[first..=last].iter().all(|f| f.1 == 1),
        "one contiguous gap: {flags:?}"
    );
    assert!(
        last + 5 < flags.len() && flags[last + 1..].iter().all(|f| f.1 == 0),
        "the restarted controller took over: {flags:?}"
    );
    // During the failsafe the plant applied the hover command.
    let b = Bag::open(&bag).unwrap();
    let truth = b.decode(&topics::TRUE_STATE).unwrap();
    let gap_ns = flags[last].0 * 100_000_000;
    let at_gap = truth
        .iter()
        .rfind(|t| t.header.stamp_ns + 50_000_000 == gap_ns)
        .expect("true state in the gap");
    assert!(
        at_gap.cmd_applied.iter().all(|c| *c == 0.0),
        "{:?}",
        at_gap.cmd_applied
    );
}

/// A stand-in controller in this process: greets like a service, answers every clock with a
/// hover command for its tick `delay` after the clock arrived, reports at the END clock.
fn delayed_controller(p: &Processes, delay: Duration) -> std::thread::JoinHandle<u64> {
    use flatflow_bus::{Bus, Publisher, Subscriber};
    use flatflow_bus_zenoh::{ZenohBus, ZenohOptions};
    use flatflow_msgs::{Command, Hello, Report, SeqStamp, ServiceKind, PHASE_END};
    let bus = ZenohBus::open(&ZenohOptions {
        connect: vec![p.endpoint.clone()],
        namespace: p.ns.clone(),
        drop_when_congested: true,
        ..Default::default()
    })
    .expect("the stand-in controller connects");
    std::thread::spawn(move || {
        let mut hello = bus.publisher(topics::HELLO).unwrap();
        let mut clocks = bus.subscriber(topics::CLOCK).unwrap();
        let mut commands = bus.publisher(topics::COMMAND).unwrap();
        let mut report = bus.publisher(topics::REPORT).unwrap();
        loop {
            // Greets (having "heard" everyone) until the flight's first clock.
            let greeting = Hello {
                heard: u8::MAX,
                ..Hello::from(ServiceKind::Controller)
            };
            hello.publish(greeting).unwrap();
            let Some(c) = clocks.recv_timeout(Duration::from_millis(5)).unwrap() else {
                continue;
            };
            let mut c = c;
            loop {
                if c.phase == PHASE_END {
                    let n = commands.published();
                    let r = Report::new(
                        "controller",
                        c.header.stamp_ns,
                        &[(topics::COMMAND.name, n)],
                        &[],
                    )
                    .unwrap();
                    report.publish(r).unwrap();
                    return n;
                }
                let heard = flatflow_service::wall_ns();
                std::thread::sleep(delay);
                commands
                    .publish(Command {
                        header: SeqStamp::at(c.header.stamp_ns),
                        tick: c.tick,
                        flat_published_wall_ns: heard,
                        published_wall_ns: flatflow_service::wall_ns(),
                        ..Default::default()
                    })
                    .unwrap();
                c = clocks
                    .recv_timeout(Duration::from_secs(10))
                    .unwrap()
                    .expect("next clock");
            }
        }
    })
}

#[test]
fn a_command_is_applied_from_the_instant_it_arrives() {
    let dir = tmp();
    let cfg = short_config(ControllerKind::Pd, false, 1);
    let config = run_file(&dir, &cfg);
    let bag = dir.path().join("delay.mcap");
    let p = Processes::new("zenoh", config, "delay", true);
    let delay = Duration::from_millis(4);
    let mut children = vec![p.start_logger(&bag)];
    let controller = delayed_controller(&p, delay);
    children.extend(p.start_services(&["estimator", "reference", "shaper", "plant"]));
    wait_all_ok(children);
    assert!(controller.join().unwrap() > 0);

    let step_ns = (1e9 / cfg.vehicle.physics_hz) as i64;
    let diags = Bag::open(&bag).unwrap().decode(&topics::REALTIME).unwrap();
    let measured: Vec<_> = diags.iter().filter(|d| d.command_applied_ns != 0).collect();
    assert!(
        measured.len() * 10 >= diags.len() * 9,
        "most ticks' commands applied within them"
    );
    for d in &measured {
        // The stand-in stamps "flat published" when it heard the clock, then waits `delay`.
        let (heard, sent, got, applied) = (
            d.flat_published_ns,
            d.command_published_ns,
            d.command_received_ns,
            d.command_applied_ns,
        );
        assert!(0 < heard && heard < sent && sent <= got, "{d:?}");
        assert!(sent - heard >= delay.as_nanos() as i64, "{d:?}");
        // Not at the next step boundary: from the arrival, inside the step.
        assert_eq!(applied, got, "{d:?}");
    }
    // On the median tick: received one transport hop after the delay.
    let mut received: Vec<i64> = measured
        .iter()
        .map(|d| d.command_received_ns - d.flat_published_ns)
        .collect();
    received.sort();
    let (received, delay_ns) = (received[received.len() / 2], delay.as_nanos() as i64);
    assert!(
        (delay_ns..delay_ns + step_ns).contains(&received),
        "median from clock to command received {received} ns, the delay is {delay_ns} ns"
    );
}

fn children_of(pid: u32) -> Vec<(u32, u32, u32)> {
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    dir.filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter_map(|p| sched_of(p).filter(|s| s.0 == pid).map(|s| (p, s.1, s.2)))
        .collect()
}

#[test]
fn rt_priority_ranks_the_control_path_first_then_the_next_ticks_work_then_the_logger() {
    let dir = tmp();
    let bag = bag_in(&dir, "fifo.mcap");
    let mut run = std::process::Command::new(env!("CARGO_BIN_EXE_flatflow"))
        .args([
            "run",
            "--realtime",
            "--rt-priority",
            "7",
            "--controller",
            "pd",
        ])
        .args(["--trajectory", &short_trajectory(), "--settle", "1"])
        .args([
            "--transport",
            "iceoryx2",
            "--bag",
            bag.to_str().unwrap(),
            "--json",
        ])
        .args(["--report", dir.path().join("report").to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("flatflow run starts");
    // Each service sets its own policy once started: look (at most 200 times) until all six
    // show theirs, or the flight is over; the last look is what is judged.
    // The ranks of `flatflow_service::priority_for` for P = 7, written out.
    let wanted = |service: &str| match service {
        "logger" => (SCHED_FIFO, 1),
        "reference" | "shaper" => (SCHED_FIFO, 6),
        _ => (SCHED_FIFO, 7),
    };
    let settled = |seen: &[(u32, String, u32, u32)]| {
        seen.len() == 6 && seen.iter().all(|s| (s.2, s.3) == wanted(&s.1))
    };
    let mut seen = Vec::new();
    for _ in 0..200 {
        // Which service each is, read while it runs (its /proc entry goes with it).
        seen = children_of(run.id())
            .into_iter()
            .map(|(pid, policy, prio)| (pid, service_of(pid), policy, prio))
            .collect::<Vec<_>>();
        if settled(&seen) || run.try_wait().ok().flatten().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let out = run.wait_with_output().expect("flatflow run ends");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(seen.len(), 6, "six service processes: {seen:?}");
    let mut names: Vec<&str> = seen.iter().map(|s| s.1.as_str()).collect();
    names.sort_unstable();
    let all = [
        "controller",
        "estimator",
        "logger",
        "plant",
        "reference",
        "shaper",
    ];
    assert_eq!(names, all, "one process per service: {seen:?}");
    for (pid, service, policy, prio) in &seen {
        assert_eq!(
            (*policy, *prio),
            wanted(service),
            "process {pid} ({service})"
        );
    }
}

/// The service a `flatflow service NAME` process runs (from its command line; "" if none).
fn service_of(pid: u32) -> String {
    let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
    let args: Vec<&[u8]> = cmdline.split(|b| *b == 0).collect();
    args.windows(2)
        .find(|w| w[0] == b"service")
        .map(|w| String::from_utf8_lossy(w[1]).into_owned())
        .unwrap_or_default()
}

/// A logger that lags at the end (stopped for 3 s from 2 s before the flight's last tick, so
/// that a backlog fills its links) still records every report: over zenoh a peer keeps its
/// session open until the logger's token is gone, since a closing link drops what its peer has
/// not read yet (ARCHITECTURE.md, Clocks and the lock-step protocol). Without that, such a
/// flight lost the reference's and the shaper's reports every time (stopped 1.1 s or more
/// before the end; from 0.9 s on, not).
#[test]
fn a_logger_that_lags_at_the_end_still_gets_every_report_over_zenoh() {
    let choice = flatflow_runtime::setup::RunChoice {
        controller: Some(ControllerKind::Fmpc),
        constrained: Some(true),
        trajectory: "1".into(),
        ..Default::default()
    };
    let cfg = flatflow_runtime::setup::build(&choice).unwrap();
    let trajectory = flatflow_runtime::services::trajectory(&cfg).unwrap();
    let flight_s = cfg.run_ticks(trajectory.duration_s()) as f64 / cfg.controller.rate_hz;
    let dir = tmp();
    let (bag, logs) = (dir.path().join("lag.mcap"), dir.path().join("logs"));
    let mut run = std::process::Command::new(env!("CARGO_BIN_EXE_flatflow"))
        .args([
            "run",
            "--realtime",
            "--transport",
            "zenoh",
            "--trajectory",
            "1",
        ])
        .args(["--constrained", "--bag", bag.to_str().unwrap(), "--logs"])
        .arg(&logs)
        .env("RUST_LOG", "warn,flatflow=info,flatflow_plant=info")
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let plant_log = || std::fs::read_to_string(logs.join("plant.stderr")).unwrap_or_default();
    let tick0 = |log: String| -> Option<f64> {
        let at = log.split("tick 0 at unix time ").nth(1)?;
        at.split(' ').next()?.parse().ok()
    };
    let mut t0 = None;
    for _ in 0..1200 {
        t0 = tick0(plant_log());
        if t0.is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let t0 = t0.expect("the plant's flight starts within 60 s");
    let logger = children_of(run.id())
        .into_iter()
        .map(|(pid, _, _)| pid)
        .find(|&pid| service_of(pid) == "logger")
        .expect("the logger runs");
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH);
    let lag_in = t0 + flight_s - 2.0 - now.unwrap().as_secs_f64();
    std::thread::sleep(Duration::from_secs_f64(lag_in.max(0.0)));
    assert!(
        !plant_log().contains("flight over"),
        "the logger stops first"
    );
    run_ok("kill", &["-STOP", &logger.to_string()]);
    std::thread::sleep(Duration::from_secs(3));
    run_ok("kill", &["-CONT", &logger.to_string()]);
    assert!(run.wait().unwrap().success(), "the flight ends well");
    let reports = Bag::open(&bag).unwrap().decode(&topics::REPORT).unwrap();
    let mut from: Vec<String> = reports.iter().map(|r| r.service().to_string()).collect();
    from.sort();
    let all = ["controller", "estimator", "plant", "reference", "shaper"];
    assert_eq!(from, all, "every report recorded");
}

/// The 100 Hz flight of docs/guide.md, `--rate 100 --horizon 100 --constrained` (controller.rate_hz,
/// controller.fmpc.horizon and .constrained of the run config: the constrained QP of a 1 s
/// horizon solved every 10 ms), over iceoryx2 on the short trajectory (6 s + 1 s settle,
/// 700 ticks): every tick recorded, none flown on the failsafe hover (a command at most
/// `--max-command-age` ticks old in force), and the bag holds every message the services
/// say they published.
#[test]
fn a_100_hz_constrained_flight_with_a_1_s_horizon_has_no_failsafe_tick_over_iceoryx2() {
    let choice = flatflow_runtime::setup::RunChoice {
        controller: Some(ControllerKind::Fmpc),
        constrained: Some(true),
        horizon: Some(100),
        rate_hz: Some(100.0),
        trajectory: short_trajectory(),
        settle_s: 1.0,
        ..Default::default()
    };
    let cfg = flatflow_runtime::setup::build(&choice).unwrap();
    let ticks = cfg.run_ticks(
        flatflow_runtime::services::trajectory(&cfg)
            .unwrap()
            .duration_s(),
    );
    let dir = tmp();
    let bag = dir.path().join("rt100.mcap");
    let s = Processes::new("iceoryx2", run_file(&dir, &cfg), "rt100", true);
    let mut children = vec![s.start_logger(&bag)];
    children.extend(s.start_services(&AFTER_LOGGER));
    wait_all_ok(children);
    let flags = failsafe_flags(&bag);
    let tick_numbers: Vec<u64> = flags.iter().map(|f| f.0).collect();
    assert_eq!(
        tick_numbers,
        (0..ticks).collect::<Vec<_>>(),
        "one record per tick"
    );
    let failsafe: Vec<u64> = flags.iter().filter(|f| f.1 != 0).map(|f| f.0).collect();
    assert!(
        failsafe.is_empty(),
        "ticks flown on the failsafe: {failsafe:?}"
    );
    assert_bag_holds_every_report(&bag);
}

/// The bag is whole: not cut, one report from each publishing service, and each topic holds
/// what its publisher reports having published. (Not one command per tick: a controller
/// that fell behind answers the newest clock, and the plant flies on within the command age
/// limit; under load a flight here published 683 commands in 700 ticks, none failsafe.)
fn assert_bag_holds_every_report(path: &Path) {
    let bag = Bag::open(path).unwrap();
    assert!(!bag.truncated, "the bag was cut");
    let counts = bag.topics();
    let reports = bag.decode(&topics::REPORT).unwrap();
    let mut from: Vec<&str> = reports.iter().map(|r| r.service()).collect();
    from.sort_unstable();
    let all = ["controller", "estimator", "plant", "reference", "shaper"];
    assert_eq!(from, all, "one report per publishing service");
    for r in &reports {
        for (topic, published) in r.entries() {
            let recorded = counts.get(topic).copied().unwrap_or(0) as u64;
            assert_eq!(recorded, published, "{topic}: {} published", r.service());
        }
    }
}
