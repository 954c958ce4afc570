//! The start-up handshake across processes: each service greets with a `Hello` that lists
//! whom it has heard from; the plant waits until every expected service has heard every
//! other one, then says go. Why hearing a hello means publications get through:
//! ARCHITECTURE.md, "Start-up across processes".

use anyhow::{bail, Result};
use flatflow_bus::{Bus, Publisher, Subscriber};
use flatflow_msgs::{topics, Hello, ServiceKind};
use flatflow_service::Go;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Period of the start-up hellos.
const HELLO_PERIOD: Duration = Duration::from_millis(5);
/// A greeter that has not seen the plant's go this long (a service started after the run
/// began) slows down to [`LATE_HELLO_PERIOD`].
const HELLO_FAST_FOR: Duration = Duration::from_secs(1);
/// Period of a late greeter's hellos.
const LATE_HELLO_PERIOD: Duration = Duration::from_millis(100);

/// Greets as the plant until every expected service (and the plant) has heard every other
/// one; returns whom the plant has heard. Fails after `limit` naming who is missing.
pub(crate) fn wait_for_peers<S: Subscriber<Hello>, P: Publisher<Hello>>(
    hellos: &mut S,
    greet: &mut P,
    expect: &[ServiceKind],
    limit: Duration,
) -> Result<u8> {
    let all = expect
        .iter()
        .fold(ServiceKind::Plant.bit(), |m, &k| m | k.bit());
    let mut heard = 0u8;
    let mut theirs: BTreeMap<ServiceKind, u8> = BTreeMap::new();
    let deadline = Instant::now() + limit;
    // Whether hearing its own hellos or not, a service needs to hear all the others.
    let covers = |mask: u8, k: ServiceKind| (mask | k.bit()) & all == all;
    let done = |heard: u8, theirs: &BTreeMap<ServiceKind, u8>| {
        covers(heard, ServiceKind::Plant)
            && expect
                .iter()
                .all(|&k| theirs.get(&k).is_some_and(|&m| covers(m, k)))
    };
    let mut next_greeting = Instant::now();
    while !done(heard, &theirs) {
        let now = Instant::now();
        if now >= deadline {
            bail!("plant: {} within {limit:?}; is every service running on this transport and namespace?", unheard(expect, heard, &theirs, all));
        }
        if now >= next_greeting {
            greet.publish(Hello {
                heard,
                ..Hello::from("plant")
            })?;
            next_greeting = now + HELLO_PERIOD;
        }
        let wait = next_greeting.saturating_duration_since(Instant::now());
        if let Some(h) = hellos.recv_timeout(wait)? {
            if let Ok(k) = h.service().parse::<ServiceKind>() {
                heard |= k.bit();
                theirs.insert(k, h.heard);
            }
        }
    }
    Ok(heard)
}

/// What the handshake still lacks: services never heard, and who has not heard whom.
fn unheard(
    expect: &[ServiceKind],
    heard: u8,
    theirs: &BTreeMap<ServiceKind, u8>,
    all: u8,
) -> String {
    let names = |mask: u8| -> Vec<&str> {
        ServiceKind::ALL
            .into_iter()
            .filter(|k| mask & k.bit() != 0)
            .map(ServiceKind::name)
            .collect()
    };
    let silent: Vec<&str> = expect
        .iter()
        .filter(|k| !theirs.contains_key(k))
        .map(|k| k.name())
        .collect();
    let mut lacks: Vec<String> = expect
        .iter()
        .filter_map(|k| {
            let missing = all & !k.bit() & !theirs.get(k)?;
            (missing != 0).then(|| format!("{} has not heard {:?}", k.name(), names(missing)))
        })
        .collect();
    let plant_missing = all & !ServiceKind::Plant.bit() & !heard;
    if plant_missing != 0 && silent.is_empty() {
        lacks.push(format!("plant has not heard {:?}", names(plant_missing)));
    }
    if silent.is_empty() {
        format!(
            "the services do not all hear each other ({})",
            lacks.join("; ")
        )
    } else {
        format!("no hello from {silent:?}")
    }
}

/// Publishes this service's hello, with whom it has heard from, every [`HELLO_PERIOD`] and
/// whenever it hears someone new, until the plant says go (given to `go`) or the service is
/// stopped.
pub(crate) struct Greeter {
    stop: Arc<AtomicBool>,
    handle: std::thread::JoinHandle<()>,
}

impl Greeter {
    pub(crate) fn start<B: Bus>(bus: &B, name: &'static str, go: Go) -> Result<Self> {
        let mut publ = bus.publisher(topics::HELLO)?;
        let mut answers = bus.subscriber(topics::HELLO)?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let handle = std::thread::spawn(move || {
            let mut heard = 0u8;
            let started = Instant::now();
            while !flag.load(Ordering::SeqCst) {
                let hello = Hello {
                    heard,
                    ..Hello::from(name)
                };
                if let Err(e) = publ.publish(hello) {
                    tracing::warn!("{name}: hello failed: {:#}", anyhow::Error::from(e));
                    return;
                }
                // Until the next period, or at once when someone new was heard.
                let period = if started.elapsed() < HELLO_FAST_FOR {
                    HELLO_PERIOD
                } else {
                    LATE_HELLO_PERIOD
                };
                let deadline = Instant::now() + period;
                while let Some(left) = deadline.checked_duration_since(Instant::now()) {
                    match answers.recv_timeout(left) {
                        Ok(Some(h)) if h.service() == "plant" && h.go == 1 => {
                            go.give();
                            return;
                        }
                        Ok(Some(h)) => {
                            let before = heard;
                            heard |= flatflow_msgs::service_bit(h.service());
                            if heard != before {
                                break;
                            }
                        }
                        Ok(None) => break,
                        // Said, not swallowed: a hello lost here fails the handshake later
                        // with only "X has not heard Y" to go by.
                        Err(e) => {
                            tracing::warn!(
                                "{name}: hello not received: {:#}",
                                anyhow::Error::from(e)
                            );
                            break;
                        }
                    }
                }
            }
        });
        Ok(Self { stop, handle })
    }

    pub(crate) fn stop(self) {
        self.stop.store(true, Ordering::SeqCst);
        let _ = self.handle.join();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flatflow_bus::inproc::InProcBus;

    fn plant_waits(bus: &InProcBus, expect: &[ServiceKind], limit_ms: u64) -> Result<u8> {
        let mut hellos = bus.subscriber(topics::HELLO)?;
        let mut greet = bus.publisher(topics::HELLO)?;
        wait_for_peers(
            &mut hellos,
            &mut greet,
            expect,
            Duration::from_millis(limit_ms),
        )
    }

    #[test]
    fn every_service_has_a_bit_of_its_own() {
        let bits: Vec<u8> = ServiceKind::ALL.iter().map(|k| k.bit()).collect();
        assert!(bits.iter().all(|&b| b != 0), "{bits:?}");
        assert_eq!(
            bits.iter().fold(0, |m, b| m | b).count_ones(),
            6,
            "{bits:?}"
        );
    }

    #[test]
    fn the_handshake_ends_once_everyone_has_heard_everyone() {
        let bus = InProcBus::new();
        let expect = [ServiceKind::Estimator, ServiceKind::Controller];
        let greeters: Vec<Greeter> = expect
            .iter()
            .map(|k| Greeter::start(&bus, k.name(), Go::default()).unwrap())
            .collect();
        let heard = plant_waits(&bus, &expect, 5_000).unwrap();
        for k in expect {
            assert_ne!(heard & k.bit(), 0, "{k:?}");
        }
        greeters.into_iter().for_each(Greeter::stop);
    }

    #[test]
    fn a_missing_service_or_one_that_hears_nobody_is_named() {
        let bus = InProcBus::new();
        let expect = [ServiceKind::Estimator, ServiceKind::Controller];
        let estimator = Greeter::start(&bus, "estimator", Go::default()).unwrap();
        let err = plant_waits(&bus, &expect, 300).unwrap_err().to_string();
        assert!(err.contains(r#"no hello from ["controller"]"#), "{err}");

        // A controller that greets but never hears anyone: present, yet not ready.
        let mut deaf = bus.publisher(topics::HELLO).unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let handle = std::thread::spawn(move || {
            while !flag.load(Ordering::SeqCst) {
                deaf.publish(Hello::from("controller")).unwrap();
                std::thread::sleep(HELLO_PERIOD);
            }
        });
        let err = plant_waits(&bus, &expect, 300).unwrap_err().to_string();
        assert!(err.contains("controller has not heard"), "{err}");
        stop.store(true, Ordering::SeqCst);
        handle.join().unwrap();
        estimator.stop();
    }
}
