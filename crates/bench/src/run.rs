//! Running the `flatflow` binary (or another command) as a benchmark's flight: its output
//! captured, its failure an error that shows the end of its stderr, children stopped on every
//! way out, and the options the real-time benchmarks pass on to `flatflow run`.

use crate::{BenchError, Result};
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::{Duration, Instant};

/// Lines of a failed command's stderr an error shows.
pub const STDERR_LINES: usize = 12;

/// How long a child a [`Guard`] stops has between SIGTERM and SIGKILL.
const GRACE: Duration = Duration::from_secs(5);

/// `exe ARGS`, stdin closed.
pub fn command<S: AsRef<OsStr>>(exe: &Path, args: impl IntoIterator<Item = S>) -> Command {
    let mut cmd = Command::new(exe);
    cmd.args(args).stdin(Stdio::null());
    cmd
}

/// `flatflow ARGS` run by the binary `exe`, without the caller's FLATFLOW_* variables
/// (FLATFLOW_REALTIME, FLATFLOW_TRANSPORT, ...): a flight is the one its options describe;
/// its log without colours (`NO_COLOR`), so that the errors quoting it are plain text.
pub fn flatflow<S: AsRef<OsStr>>(exe: &Path, args: impl IntoIterator<Item = S>) -> Command {
    let mut cmd = command(exe, args);
    without_flatflow_env(&mut cmd).env("NO_COLOR", "1");
    cmd
}

/// `cmd` without the FLATFLOW_* variables of this process's environment.
pub fn without_flatflow_env(cmd: &mut Command) -> &mut Command {
    for (name, _) in std::env::vars_os() {
        if name.to_string_lossy().starts_with("FLATFLOW_") {
            cmd.env_remove(name);
        }
    }
    cmd
}

/// Starts `cmd`; an error naming `what` if it cannot be started.
pub fn spawn(cmd: &mut Command, what: &str) -> Result<Child> {
    cmd.spawn().map_err(|source| BenchError::Spawn {
        what: what.to_owned(),
        source,
    })
}

/// Runs `cmd` to its end, its output captured, whether it succeeded or not.
pub fn capture(cmd: &mut Command, what: &str) -> Result<Output> {
    cmd.output().map_err(|source| BenchError::Spawn {
        what: what.to_owned(),
        source,
    })
}

/// Runs `cmd` to its end; its output if it succeeded, else an error naming `what`.
pub fn output(cmd: &mut Command, what: &str) -> Result<Output> {
    let out = capture(cmd, what)?;
    if !out.status.success() {
        return Err(failed(
            what,
            out.status,
            &String::from_utf8_lossy(&out.stderr),
        ));
    }
    Ok(out)
}

/// The error of `what` ended by `status`, with the end of its `stderr`.
pub fn failed(what: &str, status: ExitStatus, stderr: &str) -> BenchError {
    BenchError::Failed {
        what: what.to_owned(),
        status,
        stderr: tail(stderr, STDERR_LINES),
    }
}

/// Runs `cmd`, which prints one JSON document on stdout, and parses it.
pub fn json(cmd: &mut Command, what: &str) -> Result<serde_json::Value> {
    parse_json(&output(cmd, what)?.stdout, what)
}

/// `stdout` of `what` as one JSON document.
pub fn parse_json(stdout: &[u8], what: &str) -> Result<serde_json::Value> {
    serde_json::from_slice(stdout)
        .map_err(|e| BenchError::output(what, format!("stdout is not one JSON document: {e}")))
}

/// The number at `pointer` (RFC 6901, e.g. `/realtime_factor`) in `value`.
pub fn number(value: &serde_json::Value, pointer: &str, what: &str) -> Result<f64> {
    value
        .pointer(pointer)
        .and_then(serde_json::Value::as_f64)
        .ok_or_else(|| BenchError::output(what, format!("no number at {pointer}")))
}

/// The last `n` lines of `text`.
pub fn tail(text: &str, n: usize) -> String {
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

/// The last `n` lines of the log file `path`, or why it could not be read.
pub fn log_tail(path: &Path, n: usize) -> String {
    match std::fs::read_to_string(path) {
        Ok(text) => tail(&text, n),
        Err(e) => format!("({} unreadable: {e})", path.display()),
    }
}

/// A new file at `path` for a child's output.
pub fn log_file(path: &Path) -> Result<std::fs::File> {
    std::fs::File::create(path).map_err(|e| BenchError::io(path.display().to_string(), e))
}

/// The project's Python: the virtual environment `scripts/python_env` makes (once per
/// machine) and prints. Run from the repository's root, which must be the current directory.
pub fn project_python() -> Result<PathBuf> {
    let script = Path::new("scripts/python_env");
    if !script.is_file() {
        return Err(BenchError::Options(format!(
            "{} not found: run this benchmark from the repository's root",
            script.display()
        )));
    }
    let what = "scripts/python_env";
    let python = String::from_utf8_lossy(
        &output(&mut command(script, std::iter::empty::<&str>()), what)?.stdout,
    )
    .trim()
    .to_owned();
    if python.is_empty() {
        return Err(BenchError::output(what, "printed no interpreter"));
    }
    Ok(python.into())
}

/// Children stopped when dropped, on every way out of a benchmark: SIGTERM first (a `flatflow
/// run` then stops its services, a logger finishes its bag), SIGKILL after [`GRACE`].
#[derive(Default)]
pub struct Guard(pub Vec<Child>);

impl Drop for Guard {
    fn drop(&mut self) {
        for c in &mut self.0 {
            if let Ok(None) = c.try_wait() {
                let _ = kill(Pid::from_raw(c.id() as i32), Signal::SIGTERM);
            }
        }
        let deadline = Instant::now() + GRACE;
        for c in &mut self.0 {
            while matches!(c.try_wait(), Ok(None)) && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(50));
            }
            // Errors here are of children already gone: nothing is left to stop.
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// What the real-time benchmarks pass on to their flights' `flatflow run`.
#[derive(Debug, Clone, Default, PartialEq, Eq, clap::Args, serde::Serialize)]
pub struct RunArgs {
    /// SCHED_FIFO priority of the real-time flights' control path (`flatflow run
    /// --rt-priority`; needs root or CAP_SYS_NICE); not passed unless given.
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=99))]
    pub rt_priority: Option<u8>,
    /// More arguments of each real-time flight's `flatflow run`, after `--` (lock-step
    /// comparison flights take none).
    #[arg(last = true)]
    pub run: Vec<String>,
}

impl RunArgs {
    /// Appends them to a real-time flight's `flatflow run` arguments.
    pub fn apply(&self, cmd: &mut Command) {
        if let Some(p) = self.rt_priority {
            cmd.args(["--rt-priority", &p.to_string()]);
        }
        cmd.args(&self.run);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_command_says_what_and_how() {
        let mut cmd = command(
            Path::new("sh"),
            ["-c", "echo one >&2; echo two >&2; exit 3"],
        );
        let err = output(&mut cmd, "the probe").unwrap_err().to_string();
        assert!(
            err.starts_with("the probe failed (exit status: 3)"),
            "{err}"
        );
        assert!(err.ends_with("one\ntwo"), "{err}");
        let err = output(
            &mut command(Path::new("/no/such"), std::iter::empty::<&str>()),
            "x",
        )
        .unwrap_err();
        assert_eq!(err.to_string(), "could not start x");
    }

    #[test]
    fn json_output_is_parsed_and_read() {
        let mut cmd = command(Path::new("sh"), ["-c", r#"echo '{"a": {"b": 2.5}}'"#]);
        let v = json(&mut cmd, "the probe").unwrap();
        assert_eq!(number(&v, "/a/b", "the probe").unwrap(), 2.5);
        assert!(number(&v, "/a/c", "the probe").is_err());
        assert!(parse_json(b"{", "p").is_err());
    }

    #[test]
    fn a_flight_does_not_inherit_flatflow_variables() {
        std::env::set_var("FLATFLOW_BENCH_PROBE", "1");
        let cmd = flatflow(Path::new("env"), std::iter::empty::<&str>());
        let removed: Vec<&OsStr> = (cmd.get_envs().filter(|(_, v)| v.is_none()))
            .map(|(k, _)| k)
            .collect();
        assert!(removed.contains(&OsStr::new("FLATFLOW_BENCH_PROBE")));
        assert!(removed
            .iter()
            .all(|k| k.to_string_lossy().starts_with("FLATFLOW_")));
    }

    #[test]
    fn a_guard_stops_its_children() {
        let child = spawn(&mut command(Path::new("sleep"), ["30"]), "sleep").unwrap();
        let pid = Pid::from_raw(child.id() as i32);
        drop(Guard(vec![child]));
        assert!(kill(pid, None).is_err(), "the child is gone and reaped");
    }

    #[test]
    fn run_args_follow_the_flights_own() {
        let r = RunArgs {
            rt_priority: Some(50),
            run: vec!["--rate".into(), "100".into()],
        };
        let mut cmd = command(Path::new("flatflow"), ["run"]);
        r.apply(&mut cmd);
        let args: Vec<_> = cmd.get_args().collect();
        assert_eq!(args, ["run", "--rt-priority", "50", "--rate", "100"]);
    }
}
