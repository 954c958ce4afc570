//! One service started as its own process (`flatflow service <name>`): its run configuration
//! read, its priority applied, its process options built, then [`run_service`].

use crate::flight::{apply_priority, interrupt_flag, zenoh_on_one_thread};
use crate::process::{run_service, ProcessOptions, ServiceKind, Transport};
use crate::{Result, RuntimeError};
use flatflow_bus_zenoh::{ZenohOptions, ZenohTls};
use flatflow_core::config::RunConfig;
use flatflow_service::{Realtime, ServiceOptions};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// How a service process runs, besides its run configuration.
#[derive(Debug, Clone)]
pub struct Serving {
    /// The transport (iceoryx2 or zenoh).
    pub transport: Transport,
    /// zenoh's options (the namespace, which also names iceoryx2's services, among them).
    pub zenoh: ZenohOptions,
    /// Timeouts and real-time mode.
    pub service: ServiceOptions,
    /// The logger's bag.
    pub bag: Option<PathBuf>,
    /// Give the bag its directory's owner and group.
    pub match_dir_owner: bool,
    /// The services the plant waits for [default: all others].
    pub expect: Option<Vec<ServiceKind>>,
    /// The plant's pause after the handshake.
    pub startup_grace: Duration,
}

/// A flight's timing as the command line gives it, to be checked into the services' options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// Seconds a lock-step wait may last (0.1 to 3600).
    pub timeout_s: f64,
    /// Real-time mode.
    pub realtime: bool,
    /// Real time: simulated seconds per wall second (0.01 to 1000).
    pub speed: f64,
    /// Real time: hover once the newest command is this many ticks old.
    pub max_command_age_ticks: u32,
    /// Real time: the control path's SCHED_FIFO priority.
    pub priority: Option<u8>,
}

impl Timing {
    /// The services' options; a timeout or speed out of range is an error, not clamped.
    pub fn options(&self) -> Result<ServiceOptions> {
        let timeout = within("--timeout (s)", self.timeout_s, 0.1, 3600.0)?;
        let speed = within("--speed", self.speed, 0.01, 1000.0)?;
        Ok(ServiceOptions {
            timeout: Duration::from_secs_f64(timeout),
            realtime: self.realtime.then_some(Realtime {
                speed,
                max_command_age_ticks: self.max_command_age_ticks,
                priority: self.priority,
            }),
            run: None, // the registry's builder fills in the run's facts
        })
    }
}

/// `value` if it is a number in [lo, hi].
fn within(what: &'static str, value: f64, lo: f64, hi: f64) -> Result<f64> {
    match value.is_finite() && (lo..=hi).contains(&value) {
        true => Ok(value),
        false => Err(RuntimeError::OutOfRange {
            what,
            lo,
            hi,
            value,
        }),
    }
}

/// The TLS files of `identity` in a directory made by `flatflow certs`.
pub fn tls_of(dir: &Path, identity: &str) -> Result<ZenohTls> {
    Ok(flatflow_secure::find_identity(dir, identity)?)
}

/// The run configuration in `path` (TOML, as stored in every bag's metadata).
pub fn read_run_config(path: &Path) -> Result<RunConfig> {
    let text = std::fs::read_to_string(path).map_err(|source| RuntimeError::ReadFile {
        path: path.to_owned(),
        source,
    })?;
    Ok(RunConfig::from_toml(&text, &path.display().to_string())?)
}

/// Runs service `kind` of the run configured in `config` until the end of the run.
pub fn serve(kind: ServiceKind, config: &Path, s: Serving) -> Result<()> {
    let cfg = read_run_config(config)?;
    let stop = interrupt_flag()?;
    let expect = s.expect.unwrap_or_else(|| {
        ServiceKind::ALL
            .into_iter()
            .filter(|k| *k != ServiceKind::Plant)
            .collect()
    });
    apply_priority(&s.service, Some(kind))?;
    if s.transport == Transport::Zenoh {
        zenoh_on_one_thread(s.zenoh.tls.is_some(), s.service.realtime.is_none());
    }
    let o = ProcessOptions {
        transport: s.transport,
        zenoh: ZenohOptions {
            alive_as: Some(kind.name().to_string()),
            drop_when_congested: s.service.realtime.is_some(),
            recovery: s.service.realtime.is_some(),
            ..s.zenoh
        },
        service: s.service,
        bag: s.bag.clone(),
        expect,
        startup_grace: s.startup_grace,
    };
    if let (true, Some(bag)) = (s.match_dir_owner, &s.bag) {
        own_like_dir(bag)?;
    }
    run_service(kind, &cfg, &o, &stop).map_err(|e| RuntimeError::ServiceProcess {
        service: kind.name(),
        source: Box::new(e),
    })
}

/// Creates `file` empty with its directory's owner and group; the logger's later
/// `File::create` truncates it and keeps them, so even a cut bag has that owner.
pub fn own_like_dir(file: &Path) -> Result<()> {
    use std::os::unix::fs::MetadataExt;
    let dir = match file.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let meta = std::fs::metadata(dir).map_err(|source| RuntimeError::ReadFile {
        path: dir.to_owned(),
        source,
    })?;
    std::fs::File::create(file).map_err(|source| RuntimeError::CreateFile {
        path: file.to_owned(),
        source,
    })?;
    let (uid, gid) = (meta.uid(), meta.gid());
    std::os::unix::fs::chown(file, Some(uid), Some(gid)).map_err(|source| RuntimeError::Chown {
        file: file.to_owned(),
        dir: dir.to_owned(),
        uid,
        gid,
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timing_out_of_range_is_an_error_and_real_time_only_when_asked() {
        let t = Timing {
            timeout_s: 5.0,
            realtime: false,
            speed: 1.0,
            max_command_age_ticks: 3,
            priority: Some(10),
        };
        let o = t.options().unwrap();
        assert_eq!((o.timeout, o.realtime), (Duration::from_secs(5), None));
        let rt = Timing {
            realtime: true,
            ..t
        }
        .options()
        .unwrap()
        .realtime
        .unwrap();
        assert_eq!(
            (rt.speed, rt.max_command_age_ticks, rt.priority),
            (1.0, 3, Some(10))
        );
        for bad in [
            Timing {
                timeout_s: 0.0,
                ..t
            },
            Timing {
                speed: f64::NAN,
                ..t
            },
        ] {
            let e = bad.options().unwrap_err().to_string();
            assert!(e.contains(" must be between "), "{e}");
        }
        let e = Timing { speed: 1e9, ..t }
            .options()
            .unwrap_err()
            .to_string();
        assert_eq!(e, "--speed must be between 0.01 and 1000, not 1000000000");
    }
}
