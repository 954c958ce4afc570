//! The machine a benchmark ran on, described by what matters for its figures (cores, virtual
//! or not, kernel, frequency governor), and the CPU time a hypervisor stole from it.

use serde::Serialize;
use std::fmt;

/// What the machine is.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Machine {
    /// CPUs this process may run on.
    pub cores: usize,
    /// The CPU's model name (`/proc/cpuinfo`).
    pub cpu: String,
    /// Whether the CPU says it runs under a hypervisor (`hypervisor` flag).
    pub virtual_machine: bool,
    /// The machine's DMI product name (or vendor), where the firmware gives one.
    pub product: Option<String>,
    /// The kernel's release.
    pub kernel: String,
    /// The cpufreq governor of CPU 0, if the kernel exposes one.
    pub governor: Option<String>,
    /// The cpuidle driver (`haltpoll` in a VM polls before halting an idle vCPU; with none
    /// it halts at once and a wake-up waits for the host: real-time tails follow).
    pub idle_driver: Option<String>,
}

impl Machine {
    /// This machine, from /proc and /sys (what cannot be read is said so).
    pub fn this() -> Self {
        let cpuinfo = read("/proc/cpuinfo").unwrap_or_default();
        let field = |name: &str| {
            cpuinfo.lines().find_map(|l| {
                let (k, v) = l.split_once(':')?;
                (k.trim() == name).then(|| v.trim().to_owned())
            })
        };
        let is_virtual = field("flags").is_some_and(|f| f.split(' ').any(|x| x == "hypervisor"));
        let product = read("/sys/class/dmi/id/product_name")
            .or_else(|| read("/sys/class/dmi/id/sys_vendor"))
            .filter(|p| !p.is_empty());
        Machine {
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            cpu: field("model name").unwrap_or_else(|| "unknown CPU".into()),
            virtual_machine: is_virtual,
            product,
            kernel: read("/proc/sys/kernel/osrelease").unwrap_or_else(|| "unknown".into()),
            governor: read("/sys/devices/system/cpu/cpu0/cpufreq/scaling_governor"),
            idle_driver: read("/sys/devices/system/cpu/cpuidle/current_driver")
                .filter(|d| !d.is_empty() && d != "none"),
        }
    }
}

impl fmt::Display for Machine {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} cores ({}), ", self.cores, self.cpu)?;
        f.write_str(if self.virtual_machine {
            "virtual machine"
        } else {
            "bare metal"
        })?;
        if let Some(p) = &self.product {
            write!(f, " ({p})")?;
        }
        write!(f, ", kernel {}, ", self.kernel)?;
        match &self.governor {
            Some(g) => write!(f, "governor {g}, ")?,
            None => f.write_str("no cpufreq governor, ")?,
        }
        match &self.idle_driver {
            Some(d) => write!(f, "cpuidle {d}"),
            None => f.write_str("no cpuidle driver"),
        }
    }
}

/// CPU seconds the hypervisor has stolen from this machine since boot (`/proc/stat`'s steal,
/// summed over CPUs; 0 where the kernel does not count it). On a shared host the real-time
/// tails follow it, so the real-time benchmarks report it per flight.
pub fn stolen_cpu_s() -> f64 {
    let Some(stat) = read("/proc/stat") else {
        return 0.0;
    };
    let steal_ticks = stat
        .lines()
        .find(|l| l.starts_with("cpu "))
        .and_then(|l| l.split_whitespace().nth(8))
        .and_then(|v| v.parse::<f64>().ok())
        .unwrap_or(0.0);
    // USER_HZ: 100 on every Linux ABI the project builds for.
    steal_ticks / 100.0
}

fn read(path: &str) -> Option<String> {
    std::fs::read_to_string(path)
        .ok()
        .map(|s| s.trim().to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_machine_is_said_by_what_it_is() {
        let m = Machine {
            cores: 2,
            cpu: "AMD EPYC".into(),
            virtual_machine: true,
            product: None,
            kernel: "6.18.44".into(),
            governor: None,
            idle_driver: Some("haltpoll".into()),
        };
        assert_eq!(
            m.to_string(),
            "2 cores (AMD EPYC), virtual machine, kernel 6.18.44, no cpufreq governor, cpuidle haltpoll"
        );
        let metal = Machine {
            virtual_machine: false,
            product: Some("X570".into()),
            governor: Some("performance".into()),
            idle_driver: None,
            ..m
        };
        assert_eq!(
            metal.to_string(),
            "2 cores (AMD EPYC), bare metal (X570), kernel 6.18.44, governor performance, no cpuidle driver"
        );
    }
}
