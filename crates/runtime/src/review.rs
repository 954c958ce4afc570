//! Reviewing recorded flights in Foxglove: one or more bags on one timeline (each under a
//! topic prefix), served with the play bar's playback control, and a what-if: the flight
//! flown again by the lock-step pipeline with a changed configuration, served beside the
//! recording with the error of each over time and how far the two flights are apart.

use crate::flight::interrupt_flag;
use crate::pipeline::run_inproc;
use crate::setup::method_label;
use crate::{Result, RuntimeError};
use flatflow_analysis::{distance, error_over_time};
use flatflow_bag::{Bag, RawMessage};
use flatflow_core::config::RunConfig;
use flatflow_liveview::playback::{Entry, Player, Request, State, Status, Timeline};
use flatflow_liveview::{foxglove::channels, Controls, FoxgloveView, LiveChannel, Playback};
use flatflow_msgs::viz::{self, Float64, RosMessage, TFMessage};
use flatflow_msgs::{decode, decode_any, derived, encode, topics, TrueState};
use flatflow_service::ServiceOptions;
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// Each flight's distance from the desired position (eq. 32) at every true state while the
/// trajectory runs.
pub const ERROR_TOPIC: &str = "/viz/position_error";
/// The what-if's distance from the recorded flight at every common true-state stamp.
pub const DIVERGENCE_TOPIC: &str = "/viz/divergence";
/// Prefix of the recorded flight in a what-if review.
pub const RECORDED: &str = "/recorded";
/// Prefix of the re-simulated flight in a what-if review.
pub const WHATIF: &str = "/whatif";

/// One recording on the timeline: a bag and the prefix of its topics ("" for none).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Recording {
    /// The bag.
    pub path: PathBuf,
    /// Prepended to every topic (and to the vehicle's frame), e.g. `/fmpc`.
    pub prefix: String,
}

impl Recording {
    /// `path` under `prefix`, checked: empty, or `/name` without a trailing slash.
    pub fn new(path: &Path, prefix: &str) -> Result<Self> {
        let named = |p: &str| p.split('/').skip(1).all(|part| !part.is_empty());
        let ok = prefix.is_empty() || (prefix.starts_with('/') && named(prefix));
        match ok {
            true => Ok(Self {
                path: path.to_owned(),
                prefix: prefix.to_owned(),
            }),
            false => Err(RuntimeError::BadPrefix {
                prefix: prefix.to_owned(),
            }),
        }
    }

    /// The recordings of `paths`: one bag unprefixed unless `prefixes` says otherwise,
    /// several each under its own prefix (the file stem unless given).
    pub fn of(paths: &[PathBuf], prefixes: &[String]) -> Result<Vec<Self>> {
        if let Some(extra) = prefixes.get(paths.len()) {
            return Err(RuntimeError::BadPrefix {
                prefix: format!("{extra} (more prefixes than bags)"),
            });
        }
        let stem = |p: &Path| {
            let s = p.file_stem().map(|s| s.to_string_lossy().into_owned());
            format!("/{}", s.unwrap_or_default())
        };
        let recordings: Vec<Self> = (paths.iter().enumerate())
            .map(|(i, p)| match (prefixes.get(i), paths.len()) {
                (Some(prefix), _) => Self::new(p, prefix),
                (None, 1) => Self::new(p, ""),
                (None, _) => Self::new(p, &stem(p)),
            })
            .collect::<Result<_>>()?;
        let mut seen = std::collections::BTreeSet::new();
        match recordings.iter().find(|r| !seen.insert(&r.prefix)) {
            Some(r) => Err(RuntimeError::SamePrefix {
                prefix: r.prefix.clone(),
            }),
            None => Ok(recordings),
        }
    }
}

/// The channels of a recording under `prefix`: the bag's and the error plot.
pub fn recording_channels(prefix: &str) -> Vec<LiveChannel> {
    let mut all = channels();
    all.push(float_channel(ERROR_TOPIC));
    for c in &mut all {
        c.topic = format!("{prefix}{}", c.topic);
    }
    all
}

fn float_channel(topic: &str) -> LiveChannel {
    LiveChannel {
        topic: topic.to_owned(),
        type_name: Float64::TYPE_NAME,
        schema: Float64::SCHEMA,
    }
}

/// Which of a bag's messages (unprefixed, as recorded) go on the timeline.
pub type Keep<'a> = dyn Fn(&RawMessage) -> bool + 'a;

/// A bag's messages for the timeline: every pipeline topic and derived channel it holds
/// that `keep` takes,
/// under `prefix` (its `/tf` naming the vehicle `<prefix>/base_link`, so several vehicles
/// share one 3D panel), and its position error over time when the bag says what was flown.
pub fn entries(bag: Bag, path: &Path, prefix: &str, keep: &Keep<'_>) -> Vec<Entry> {
    let errors = error_over_time(&bag, path);
    let served =
        |t: &str| topics::info(t).is_some() || derived::CHANNELS.iter().any(|c| c.topic == t);
    let frame = format!("{}/{}", prefix.trim_start_matches('/'), viz::BASE_FRAME);
    let mut out: Vec<Entry> = (bag.messages.into_iter())
        .filter(|m| served(&m.topic) && keep(m))
        .map(|m| Entry {
            topic: format!("{prefix}{}", m.topic),
            log_time_ns: m.log_time_ns,
            bytes: match m.topic == viz::TF_TOPIC && !prefix.is_empty() {
                true => renamed_frames(&m.data, &frame),
                false => m.data,
            },
        })
        .collect();
    match errors {
        Ok(series) => out.extend(floats(&format!("{prefix}{ERROR_TOPIC}"), series)),
        Err(e) => eprintln!("{}: no {ERROR_TOPIC} ({e})", path.display()),
    }
    out
}

/// `/tf` bytes with the vehicle's frame renamed (bytes that do not decode stay as they are).
fn renamed_frames(bytes: &[u8], frame: &str) -> Vec<u8> {
    let Ok(mut tf) = decode_any::<TFMessage>(bytes, TFMessage::TYPE_NAME) else {
        return bytes.to_vec();
    };
    for t in tf
        .transforms
        .iter_mut()
        .filter(|t| t.child_frame_id == viz::BASE_FRAME)
    {
        t.child_frame_id = frame.to_owned();
    }
    encode(&tf)
}

fn floats(topic: &str, series: impl IntoIterator<Item = (u64, f64)>) -> Vec<Entry> {
    (series.into_iter())
        .map(|(stamp, data)| Entry {
            topic: topic.to_owned(),
            log_time_ns: stamp,
            bytes: encode(&Float64 { data }),
        })
        .collect()
}

/// The distance between the two flights' true positions at every stamp both have.
pub fn divergence(recorded: &Bag, whatif: &Bag) -> Vec<(u64, f64)> {
    let positions = |bag: &Bag| -> BTreeMap<u64, [f64; 3]> {
        (bag.on(topics::TRUE_STATE.name))
            .filter_map(|m| decode::<TrueState>(&m.data).ok())
            .map(|s| (s.header.stamp_ns, s.pos_m))
            .collect()
    };
    let before = positions(recorded);
    (positions(whatif).into_iter())
        .filter_map(|(t, p)| Some((t, distance(p, *before.get(&t)?))))
        .collect()
}

/// The recorded configuration with `changes` (`KEY=VALUE`, KEY a dotted path of the run
/// configuration's TOML, VALUE a TOML value or a bare word), checked as a run configuration.
/// The label follows the method when it was the method's.
pub fn changed_config(recorded: &RunConfig, changes: &[String]) -> Result<RunConfig> {
    let mut table: toml::Table = toml::from_str(&recorded.to_toml()).expect("a config is TOML");
    for change in changes {
        let why = |why: String| RuntimeError::WhatIf {
            change: change.clone(),
            why,
        };
        let (key, value) = change
            .split_once('=')
            .ok_or_else(|| why("expected KEY=VALUE".into()))?;
        set(&mut table, key.trim(), parse_value(value.trim())).map_err(why)?;
    }
    let text = toml::to_string(&table).expect("a table is TOML");
    let mut cfg = RunConfig::from_toml(&text, "the what-if changes")?;
    let old_label = method_label(
        recorded.controller.kind,
        recorded.controller.fmpc.constrained,
        recorded.shaper,
    );
    if recorded.label == old_label {
        cfg.label = method_label(
            cfg.controller.kind,
            cfg.controller.fmpc.constrained,
            cfg.shaper,
        );
    }
    Ok(cfg)
}

fn parse_value(text: &str) -> toml::Value {
    let parsed = toml::from_str::<toml::Table>(&format!("v = {text}"));
    match parsed.ok().and_then(|mut t| t.remove("v")) {
        Some(v) => v,
        None => toml::Value::String(text.to_owned()),
    }
}

/// Sets `key` (dotted) in `table`; every table on the way must exist, the leaf may be new.
fn set(table: &mut toml::Table, key: &str, value: toml::Value) -> std::result::Result<(), String> {
    let mut parts: Vec<&str> = key.split('.').collect();
    let leaf = parts
        .pop()
        .filter(|l| !l.is_empty())
        .ok_or("an empty key")?;
    let mut at = table;
    for (i, part) in parts.iter().enumerate() {
        let path = parts[..=i].join(".");
        at = match at.get_mut(*part) {
            Some(toml::Value::Table(t)) => t,
            Some(_) => return Err(format!("{path} is not a table")),
            None => return Err(format!("the recorded configuration has no {path}")),
        };
    }
    at.insert(leaf.to_owned(), value);
    Ok(())
}

/// Flies the what-if: the bag's configuration with `changes`, lock-step, into `out`.
pub fn fly_whatif(recorded: &Bag, path: &Path, changes: &[String], out: &Path) -> Result<Bag> {
    let cfg = flatflow_analysis::run_config(recorded, path)?;
    let cfg = changed_config(&cfg, changes)?;
    run_inproc(&cfg, out, ServiceOptions::default())?;
    crate::open_bag(out)
}

/// How the timeline is served.
#[derive(Debug, Clone)]
pub struct Serving {
    /// Where the Foxglove server listens.
    pub addr: SocketAddr,
    /// Speed at the start.
    pub speed: f32,
    /// Start paused (the play bar starts it).
    pub paused: bool,
    /// Start once a client has subscribed to a channel.
    pub wait_viewer: bool,
    /// Stop at the end instead of serving on until interrupted.
    pub once: bool,
}

/// What was served.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Served {
    /// Messages on the timeline.
    pub messages: usize,
    /// Messages sent (a message is sent again after a seek back).
    pub sent: u64,
}

/// The player, shared between the serving loop and the server's request callback.
struct Shared {
    timeline: Timeline,
    player: Mutex<Player>,
    wake: Condvar,
    origin: Instant,
    /// A client connected: tell the clients the state (and the time).
    connected: AtomicBool,
    /// A seek happened: tell the clients the time now.
    seeked: AtomicBool,
    /// Counts the requests (the serving loop sleeps only if none came since it looked).
    requests: AtomicU64,
    /// Counts the seeks: a batch being sent stops at a seek (what is left is of before it).
    seeks: AtomicU64,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Player> {
        self.player.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl Controls for Shared {
    fn request(&self, r: Request) -> State {
        let (state, error) = {
            let mut player = self.lock();
            let answer = player.control(&r, &self.timeline, self.origin.elapsed());
            self.seeked.fetch_or(answer.0.did_seek, Ordering::SeqCst);
            self.seeks
                .fetch_add(u64::from(answer.0.did_seek), Ordering::SeqCst);
            self.requests.fetch_add(1, Ordering::SeqCst);
            self.wake.notify_all();
            answer
        };
        if let Some(e) = error {
            eprintln!("playback request: {e}; the previous speed stays");
        }
        state
    }
    fn connected(&self) {
        self.connected.store(true, Ordering::SeqCst);
        self.wake.notify_all();
    }
}

/// Serves `timeline` on `channels` with playback control until interrupted (or, with
/// `once`, until it ends), passing every message sent to `sink` as well.
pub fn serve(
    timeline: Timeline,
    channels: &[LiveChannel],
    o: &Serving,
    mut sink: impl FnMut(&Entry) -> Result<()>,
) -> Result<Served> {
    let range = timeline.range().ok_or(RuntimeError::NothingToReplay)?;
    let messages = timeline.entries().len();
    let paused = o.paused || o.wait_viewer;
    let player = Player::new(&timeline, o.speed, paused, Duration::ZERO)
        .map_err(|e| RuntimeError::PlaybackSpeed(e.to_string()))?;
    let shared = Arc::new(Shared {
        timeline,
        player: Mutex::new(player),
        wake: Condvar::new(),
        origin: Instant::now(),
        connected: AtomicBool::new(false),
        seeked: AtomicBool::new(false),
        requests: AtomicU64::new(0),
        seeks: AtomicU64::new(0),
    });
    let playback = Playback {
        range,
        controls: shared.clone(),
    };
    let mut view = FoxgloveView::serve(o.addr, channels, Some(playback))?;
    let url = format!("ws://{}:{}", o.addr.ip(), view.port());
    eprintln!("Foxglove review: {url} (Open connection > Foxglove WebSocket), {messages} messages");
    let stop = interrupt_flag()?;
    if o.wait_viewer {
        eprintln!("waiting for a Foxglove client to subscribe");
        crate::watching::wait_for_viewer(&view, &stop)?;
        if !o.paused {
            let request = Request {
                play: true,
                speed: o.speed,
                seek_ns: None,
            };
            view.broadcast_state(shared.request(request));
        }
    }
    let sent = pump(&shared, &mut view, o.once, &stop, &mut sink)?;
    view.stop();
    Ok(Served { messages, sent })
}

/// The serving loop: sends what is due, tells the clients the time and the state.
fn pump(
    shared: &Shared,
    view: &mut FoxgloveView,
    once: bool,
    stop: &AtomicBool,
    sink: &mut impl FnMut(&Entry) -> Result<()>,
) -> Result<u64> {
    let (mut sent, mut time_sent) = (0u64, None::<Instant>);
    while !stop.load(Ordering::SeqCst) {
        let now = shared.origin.elapsed();
        let (requests, seeks) = (&shared.requests, &shared.seeks);
        let (requests, seeks) = (
            requests.load(Ordering::SeqCst),
            seeks.load(Ordering::SeqCst),
        );
        let ((due, ended), state) = {
            let mut player = shared.lock();
            (player.due(&shared.timeline, now), player.state(now, false))
        };
        // Sent without the lock (a request never waits for a batch); a seek meanwhile ends
        // the batch: the rest is of before the seek.
        for e in &shared.timeline.entries()[due] {
            if shared.seeks.load(Ordering::SeqCst) != seeks {
                break;
            }
            view.log(&e.topic, e.log_time_ns, &e.bytes);
            sink(e)?;
            sent += 1;
        }
        let connected = shared.connected.swap(false, Ordering::SeqCst);
        let seeked = shared.seeked.swap(false, Ordering::SeqCst);
        let period = time_sent.is_none_or(|t| t.elapsed() >= flatflow_liveview::TIME_PERIOD);
        if connected || seeked || ended || (state.status == Status::Playing && period) {
            view.broadcast_time(state.current_ns);
            time_sent = Some(Instant::now());
        }
        if connected || ended {
            view.broadcast_state(state);
        }
        if ended && once {
            break;
        }
        sleep_until_due(shared, requests);
    }
    Ok(sent)
}

/// Waits until the next message is due, a request came (after the `requests`-th) or 50 ms
/// passed.
fn sleep_until_due(shared: &Shared, requests: u64) {
    let player = shared.lock();
    if shared.requests.load(Ordering::SeqCst) != requests {
        return;
    }
    let wait = player.wait(&shared.timeline, shared.origin.elapsed());
    let wait = wait.unwrap_or(Duration::MAX).min(Duration::from_millis(50));
    drop(shared.wake.wait_timeout(player, wait));
}

/// The timeline and channels of `recordings`, of the messages `keep` takes.
pub fn timeline_of(
    recordings: &[Recording],
    keep: &Keep<'_>,
) -> Result<(Timeline, Vec<LiveChannel>)> {
    let (mut all, mut chans) = (Vec::new(), Vec::new());
    for r in recordings {
        all.extend(entries(crate::open_bag(&r.path)?, &r.path, &r.prefix, keep));
        chans.extend(recording_channels(&r.prefix));
    }
    Ok((Timeline::new(all), chans))
}

/// The what-if review's timeline and channels: the recording under [`RECORDED`], the
/// what-if (flown into `out`) under [`WHATIF`], and their divergence.
pub fn whatif_timeline(
    path: &Path,
    changes: &[String],
    out: &Path,
) -> Result<(Timeline, Vec<LiveChannel>)> {
    let recorded = crate::open_bag(path)?;
    let whatif = fly_whatif(&recorded, path, changes, out)?;
    let topic = format!("{WHATIF}{DIVERGENCE_TOPIC}");
    let apart = floats(&topic, divergence(&recorded, &whatif));
    let mut all = entries(recorded, path, RECORDED, &|_| true);
    all.extend(entries(whatif, out, WHATIF, &|_| true));
    all.extend(apart);
    let mut chans = recording_channels(RECORDED);
    chans.extend(recording_channels(WHATIF));
    chans.push(float_channel(&topic));
    Ok((Timeline::new(all), chans))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn recorded() -> RunConfig {
        let choice = crate::setup::RunChoice::default();
        crate::setup::build(&choice).expect("the default configuration builds")
    }

    #[test]
    fn prefixes_are_checked_and_default_to_file_stems() {
        let paths = [PathBuf::from("a/fmpc.mcap"), PathBuf::from("b/pd.mcap")];
        let r = Recording::of(&paths, &[]).unwrap();
        assert_eq!(
            (r[0].prefix.as_str(), r[1].prefix.as_str()),
            ("/fmpc", "/pd")
        );
        assert_eq!(Recording::of(&paths[..1], &[]).unwrap()[0].prefix, "");
        let same = [PathBuf::from("a/x.mcap"), PathBuf::from("b/x.mcap")];
        assert!(matches!(
            Recording::of(&same, &[]),
            Err(RuntimeError::SamePrefix { .. })
        ));
        for bad in ["x", "/", "/x/", "//x", "/a//b"] {
            assert!(Recording::new(&paths[0], bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_prefixed_recording_names_its_topics_and_its_vehicle_frame() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../bags/fixtures/tiny.mcap");
        let bag = Bag::open(&path).unwrap();
        let plain = entries(bag.clone(), &path, "", &|_| true);
        let prefixed = entries(bag, &path, "/a", &|_| true);
        let clocks = entries(Bag::open(&path).unwrap(), &path, "/a", &|m| {
            m.topic == "/plant/clock"
        });
        assert!(!clocks.is_empty() && clocks.iter().all(|e| e.topic == "/a/plant/clock"));
        assert!(
            plain.len() > 20 && plain.len() == prefixed.len(),
            "{}",
            plain.len()
        );
        assert!(plain.iter().any(|e| e.topic == viz::TF_TOPIC));
        for (p, a) in plain.iter().zip(&prefixed) {
            assert_eq!(format!("/a{}", p.topic), a.topic);
            assert_eq!(p.log_time_ns, a.log_time_ns);
            let tf = |e: &Entry| decode_any::<TFMessage>(&e.bytes, TFMessage::TYPE_NAME).unwrap();
            match p.topic == viz::TF_TOPIC {
                true => {
                    assert_eq!(tf(p).transforms[0].child_frame_id, "base_link");
                    assert_eq!(tf(a).transforms[0].child_frame_id, "a/base_link");
                    assert_eq!(tf(a).transforms[0].transform, tf(p).transforms[0].transform);
                }
                false => assert_eq!(p.bytes, a.bytes, "{}", p.topic),
            }
        }
    }

    #[test]
    fn changes_set_dotted_keys_and_bad_ones_say_why() {
        let old = recorded();
        let new = changed_config(&old, &["controller.kind=pd".into()]).unwrap();
        assert_eq!(
            new.controller.kind,
            flatflow_core::config::ControllerKind::Pd
        );
        assert_eq!(new.label, "PD");
        let gains = ["controller.pd.kp_xy = 3.5".to_string()];
        assert_eq!(
            changed_config(&old, &gains).unwrap().controller.pd.kp_xy,
            3.5
        );
        assert_eq!(changed_config(&old, &[]).unwrap(), old);
        for (bad, why) in [
            ("controller.kind", "KEY=VALUE"),
            ("nothing.here=1", "no nothing"),
            ("seed.x=1", "not a table"),
            ("controller.kind=jet", "jet"),
            ("controller.bogus=1", "bogus"),
        ] {
            let e = changed_config(&old, &[bad.into()]).unwrap_err().to_string();
            assert!(e.contains(why), "{bad}: {e}");
        }
    }
}
