//! The service processes of a flight, read from /proc: each one's memory and open files,
//! the first reading some seconds in and the last while it lived (at the end the services
//! exit one by one, the logger last, so no single reading has them all).

use serde::Serialize;
use std::collections::BTreeMap;

/// One reading of a service process.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Reading {
    /// Seconds into the flight.
    pub t_s: f64,
    /// Resident memory (VmRSS), KiB.
    pub rss_kib: u64,
    /// Open file descriptors.
    pub open_files: usize,
}

/// A service's first reading kept and its last.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Readings {
    /// The first at or after [`Services::first_after_s`]; `None` if it exited before.
    pub first: Option<Reading>,
    /// The last.
    pub last: Reading,
}

/// The readings of a flight's services, by service name.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Services {
    /// The first reading kept is the first this many seconds or more into the flight (once
    /// the services have started and settled).
    pub first_after_s: f64,
    /// Per service.
    pub readings: BTreeMap<String, Readings>,
}

impl Services {
    /// None read yet.
    pub fn new(first_after_s: f64) -> Self {
        Services {
            first_after_s,
            readings: BTreeMap::new(),
        }
    }

    /// Takes a reading of service `name`.
    pub fn add(&mut self, name: &str, r: Reading) {
        let first = (r.t_s >= self.first_after_s).then_some(r);
        self.readings
            .entry(name.to_owned())
            .and_modify(|s| {
                s.first = s.first.or(first);
                s.last = r;
            })
            .or_insert(Readings { first, last: r });
    }

    /// (name, first, last) of every service with a first reading, by name.
    pub fn pairs(&self) -> Vec<(&str, Reading, Reading)> {
        self.readings
            .iter()
            .filter_map(|(name, s)| Some((name.as_str(), s.first?, s.last)))
            .collect()
    }
}

/// A reading of each `flatflow service NAME` process whose parent is `parent`; a process
/// gone while being read is left out.
pub fn services_of(parent: u32, t_s: f64) -> Vec<(String, Reading)> {
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    dir.flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| {
            read(&format!("/proc/{pid}/stat")).and_then(|s| parent_of(&s)) == Some(parent)
        })
        .filter_map(|pid| reading(pid, t_s))
        .collect()
}

fn reading(pid: u32, t_s: f64) -> Option<(String, Reading)> {
    let name = service_name(&read(&format!("/proc/{pid}/cmdline"))?)?;
    let rss_kib = rss_kib(&read(&format!("/proc/{pid}/status"))?)?;
    let open_files = std::fs::read_dir(format!("/proc/{pid}/fd")).ok()?.count();
    let r = Reading {
        t_s,
        rss_kib,
        open_files,
    };
    Some((name, r))
}

fn read(path: &str) -> Option<String> {
    std::fs::read_to_string(path).ok()
}

/// The parent's pid in a /proc/PID/stat line (after the command's name in parentheses,
/// which may hold spaces and parentheses itself: the state, then the parent).
pub fn parent_of(stat: &str) -> Option<u32> {
    let after = &stat[stat.rfind(')')? + 1..];
    after.split_whitespace().nth(1)?.parse().ok()
}

/// NAME of a `flatflow service NAME ...` command line (/proc/PID/cmdline: NUL-separated).
pub fn service_name(cmdline: &str) -> Option<String> {
    let mut args = cmdline.split('\0').skip(1);
    if args.next()? != "service" {
        return None;
    }
    args.next().filter(|n| !n.is_empty()).map(str::to_owned)
}

/// VmRSS of a /proc/PID/status, KiB.
pub fn rss_kib(status: &str) -> Option<u64> {
    let line = status.lines().find_map(|l| l.strip_prefix("VmRSS:"))?;
    line.split_whitespace().next()?.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(t_s: f64, rss_kib: u64) -> Reading {
        Reading {
            t_s,
            rss_kib,
            open_files: 9,
        }
    }

    #[test]
    fn the_first_reading_kept_is_the_first_after_the_start_and_the_last_is_the_latest() {
        let mut s = Services::new(20.0);
        s.add("plant", at(0.0, 100));
        s.add("plant", at(10.0, 200));
        s.add("logger", at(10.0, 50));
        assert_eq!(s.pairs(), [], "nothing read 20 s in yet");
        s.add("plant", at(20.0, 300));
        s.add("plant", at(30.0, 310));
        s.add("logger", at(20.0, 60));
        s.add("logger", at(40.0, 70));
        assert_eq!(
            s.pairs(),
            [
                ("logger", at(20.0, 60), at(40.0, 70)),
                ("plant", at(20.0, 300), at(30.0, 310))
            ]
        );
        assert_eq!(s.readings["plant"].last, at(30.0, 310));
    }

    #[test]
    fn proc_files_are_read_as_the_kernel_writes_them() {
        let stat = "4242 (flatflow (x) y) S 4100 4242 4100 0 -1 4194304";
        assert_eq!(parent_of(stat), Some(4100));
        assert_eq!(parent_of("garbage"), None);
        let cmdline = "/t/debug/flatflow\0service\0plant\0--config\0/tmp/run.toml\0";
        assert_eq!(service_name(cmdline).as_deref(), Some("plant"));
        assert_eq!(service_name("/t/flatflow\0run\0--realtime\0"), None);
        assert_eq!(service_name("/t/flatflow\0service\0"), None);
        let status = "Name:\tflatflow\nVmPeak:\t  99 kB\nVmRSS:\t   21664 kB\nThreads:\t4\n";
        assert_eq!(rss_kib(status), Some(21664));
        assert_eq!(rss_kib("Name:\tzombie\n"), None);
    }

    #[test]
    fn this_process_reads_as_its_kernel_says() {
        let stat = read("/proc/self/stat").expect("/proc/self/stat");
        assert_eq!(parent_of(&stat), Some(std::os::unix::process::parent_id()));
        let status = read("/proc/self/status").expect("/proc/self/status");
        assert!(rss_kib(&status).is_some_and(|kib| kib > 0), "{status}");
        assert!(
            reading(std::process::id(), 0.0).is_none(),
            "a test is no `flatflow service`"
        );
    }
}
