//! The visualization channels derived from pipeline messages, defined once for the bag (the
//! logger) and the live view: `/tf` from every true state, and the three paths (flown,
//! desired, shaped) grown from samples and republished at a fixed cadence.

use crate::checked::Decoded;
use crate::viz::{self, Path, RosMessage, TFMessage};
use crate::{encode, ReferenceWindow, TrueState};

/// A derived channel: topic, ROS 2 type name and `ros2msg` schema.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VizChannel {
    /// Topic.
    pub topic: &'static str,
    /// ROS 2 type name.
    pub type_name: &'static str,
    /// `ros2msg` schema text.
    pub schema: &'static str,
}

const fn channel<M: RosMessage>(topic: &'static str) -> VizChannel {
    VizChannel {
        topic,
        type_name: M::TYPE_NAME,
        schema: M::SCHEMA,
    }
}

/// Every derived channel.
pub const CHANNELS: [VizChannel; 4] = [
    channel::<TFMessage>(viz::TF_TOPIC),
    channel::<Path>(viz::FLOWN_PATH_TOPIC),
    channel::<Path>(viz::DESIRED_PATH_TOPIC),
    channel::<Path>(viz::SHAPED_PATH_TOPIC),
];

/// One derived message: its channel, its log time (the stamp of the message it comes from)
/// and its CDR bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct Derived {
    /// The channel.
    pub channel: VizChannel,
    /// Log time, simulated ns.
    pub stamp_ns: u64,
    /// CDR encoding.
    pub bytes: Vec<u8>,
}

impl Derived {
    fn new<M: RosMessage>(topic: &'static str, stamp_ns: u64, msg: &M) -> Self {
        Self {
            channel: channel::<M>(topic),
            stamp_ns,
            bytes: encode(msg),
        }
    }
}

/// Default spacing of path samples on the simulated clock: 100 ms (10 Hz).
pub const DEFAULT_SAMPLE_PERIOD_NS: u64 = 100_000_000;
/// Default period of path republications on the simulated clock: 1 s.
pub const DEFAULT_PUBLISH_PERIOD_NS: u64 = 1_000_000_000;

/// Derives the visualization channels from (already checked) pipeline messages:
///
/// - `/tf` (world -> base_link) from every `/plant/true_state`;
/// - `/viz/flown_path` from the true states, `/viz/desired_path` from point 0 of each
///   `/reference/raw` window, `/viz/shaped_path` from point 0 of each `/reference/shaped`
///   window whose `shaped` flag is 1: decimated and republished at the deriver's cadence, and
///   whole by [`Deriver::finish`] if they grew since.
#[derive(Debug)]
pub struct Deriver {
    flown: PathBuilder,
    desired: PathBuilder,
    shaped: PathBuilder,
}

impl Default for Deriver {
    fn default() -> Self {
        Self::new(DEFAULT_SAMPLE_PERIOD_NS, DEFAULT_PUBLISH_PERIOD_NS)
    }
}

impl Deriver {
    /// Paths sampled every `sample_period_ns` and republished every `publish_period_ns`
    /// (simulated ns; a zero period counts as 1 ns).
    pub fn new(sample_period_ns: u64, publish_period_ns: u64) -> Self {
        let path = || PathBuilder::new(sample_period_ns.max(1), publish_period_ns.max(1));
        Self {
            flown: path(),
            desired: path(),
            shaped: path(),
        }
    }

    /// What `decoded` adds to the derived channels (nothing, for most topics).
    pub fn derive(&mut self, decoded: &Decoded) -> Vec<Derived> {
        match decoded {
            Decoded::TrueState(state) => self.true_state(state),
            Decoded::RawReference(w) => self.raw_window(w).into_iter().collect(),
            Decoded::ShapedReference(w) => self.shaped_window(w).into_iter().collect(),
            _ => Vec::new(),
        }
    }

    /// `/tf` and, when due, the flown path.
    pub fn true_state(&mut self, state: &TrueState) -> Vec<Derived> {
        let stamp = state.header.stamp_ns;
        let mut out = vec![Derived::new(
            viz::TF_TOPIC,
            stamp,
            &viz::tf_from_true_state(state),
        )];
        let path = self.flown.push(stamp, state.pos_m);
        out.extend(path.map(|p| Derived::new(viz::FLOWN_PATH_TOPIC, stamp, &p)));
        out
    }

    /// The desired path, when due.
    pub fn raw_window(&mut self, window: &ReferenceWindow) -> Option<Derived> {
        let stamp = window.header.stamp_ns;
        let p = window.valid().first()?;
        let path = self.desired.push(stamp, p.pos_m)?;
        Some(Derived::new(viz::DESIRED_PATH_TOPIC, stamp, &path))
    }

    /// The shaped path, when due (windows the shaper passed on unshaped are not on it).
    pub fn shaped_window(&mut self, window: &ReferenceWindow) -> Option<Derived> {
        let stamp = window.header.stamp_ns;
        let p = window.valid().first().filter(|_| window.shaped == 1)?;
        let path = self.shaped.push(stamp, p.pos_m)?;
        Some(Derived::new(viz::SHAPED_PATH_TOPIC, stamp, &path))
    }

    /// The paths that grew since their last publication, whole, each stamped at its last
    /// sample.
    pub fn finish(&mut self) -> Vec<Derived> {
        [
            (viz::FLOWN_PATH_TOPIC, self.flown.finish()),
            (viz::DESIRED_PATH_TOPIC, self.desired.finish()),
            (viz::SHAPED_PATH_TOPIC, self.shaped.finish()),
        ]
        .into_iter()
        .filter_map(|(topic, path)| path.map(|p| Derived::new(topic, p.header.stamp.as_ns(), &p)))
        .collect()
    }
}

/// How much of the path a periodic publication carries: the last 30 simulated seconds.
/// Republishing the whole path every time made the recording quadratic in the flight's
/// length (a 314 s flight wrote 1.5 million poses, more than all other messages together);
/// the trail keeps the cost per publication bounded, and the last publication still
/// carries the whole path (thinned to [`OVERVIEW_POINTS`] for long flights).
pub const TRAIL_NS: u64 = 30_000_000_000;

/// Most samples the final whole-path publication keeps. Past it every other sample is
/// dropped and the spacing doubles, so memory stays bounded however long the flight (keeping
/// every sample grew the logger by 2.2 MiB an hour); 4096 samples are 409.6 s at 10 Hz.
pub const OVERVIEW_POINTS: usize = 4096;

/// A path decimated to one sample per `sample_period_ns` and published at most once per
/// `publish_period_ns` (its last [`TRAIL_NS`]), both on the simulated clock, then whole at
/// the end.
#[derive(Debug)]
struct PathBuilder {
    sample_period_ns: u64,
    publish_period_ns: u64,
    /// The samples of the last [`TRAIL_NS`].
    trail: std::collections::VecDeque<(u64, [f64; 3])>,
    /// Every `stride`-th sample since the start, at most [`OVERVIEW_POINTS`].
    overview: Vec<(u64, [f64; 3])>,
    stride: usize,
    samples: usize,
    next_sample_ns: u64,
    next_publish_ns: u64,
    unpublished: bool,
}

impl PathBuilder {
    /// An empty path; both periods must be positive.
    fn new(sample_period_ns: u64, publish_period_ns: u64) -> Self {
        Self {
            sample_period_ns,
            publish_period_ns,
            trail: Default::default(),
            overview: Vec::new(),
            stride: 1,
            samples: 0,
            next_sample_ns: 0,
            next_publish_ns: 0,
            unpublished: false,
        }
    }

    /// Takes the sample if one is due at `stamp_ns` (earlier stamps are ignored), and returns
    /// the path if a publication is due.
    fn push(&mut self, stamp_ns: u64, pos_m: [f64; 3]) -> Option<Path> {
        if stamp_ns < self.next_sample_ns {
            return None;
        }
        self.keep(stamp_ns, pos_m);
        self.next_sample_ns = next_multiple(stamp_ns, self.sample_period_ns);
        self.unpublished = true;
        if stamp_ns < self.next_publish_ns {
            return None;
        }
        self.next_publish_ns = next_multiple(stamp_ns, self.publish_period_ns);
        self.unpublished = false;
        Some(viz::path(
            viz::WORLD_FRAME,
            stamp_ns,
            self.trail.make_contiguous(),
        ))
    }

    /// Adds a sample to the trail (dropping what is older than [`TRAIL_NS`]) and, every
    /// `stride`-th, to the overview (thinning it when full).
    fn keep(&mut self, stamp_ns: u64, pos_m: [f64; 3]) {
        let from = stamp_ns.saturating_sub(TRAIL_NS);
        while self.trail.front().is_some_and(|&(t, _)| t < from) {
            self.trail.pop_front();
        }
        self.trail.push_back((stamp_ns, pos_m));
        if self.samples.is_multiple_of(self.stride) {
            if self.overview.len() == OVERVIEW_POINTS {
                self.overview = self.overview.iter().step_by(2).copied().collect();
                self.stride *= 2;
            }
            if self.samples.is_multiple_of(self.stride) {
                self.overview.push((stamp_ns, pos_m));
            }
        }
        self.samples += 1;
    }

    /// The whole path (its overview and the last sample) stamped at its last sample, if it
    /// has samples not yet published.
    fn finish(&mut self) -> Option<Path> {
        let &last = self.trail.back()?;
        if !std::mem::take(&mut self.unpublished) {
            return None;
        }
        let mut points = self.overview.clone();
        if points.last().map(|p| p.0) != Some(last.0) {
            points.push(last);
        }
        Some(viz::path(viz::WORLD_FRAME, last.0, &points))
    }
}

/// The first multiple of `period` after `t`.
fn next_multiple(t: u64, period: u64) -> u64 {
    (t / period).saturating_add(1).saturating_mul(period)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn samples_at_10_hz_and_publishes_every_second() {
        let mut path = PathBuilder::new(100 * MS, 1000 * MS);
        let mut published = Vec::new();
        for k in 0..=250 {
            let t = k * 10 * MS; // 100 Hz for 2.5 s
            if let Some(p) = path.push(t, [k as f64, 0.0, 0.0]) {
                published.push((t, p.poses.len()));
            }
        }
        assert_eq!(published, [(0, 1), (1000 * MS, 11), (2000 * MS, 21)]);
        let last = path.finish().expect("unpublished samples");
        assert_eq!(last.poses.len(), 26);
        assert_eq!(last.header.stamp.as_ns(), 2500 * MS);
        assert_eq!(last.poses[25].pose.position.x, 250.0);
        assert!(path.finish().is_none(), "nothing new to publish");
    }

    #[test]
    fn irregular_stamps_keep_one_sample_per_period() {
        let mut path = PathBuilder::new(100 * MS, 1000 * MS);
        for t in [0, 30, 99, 100, 250, 240, 260, 399, 400] {
            path.push(t * MS, [0.0; 3]);
        }
        let stamps: Vec<u64> = path.overview.iter().map(|&(t, _)| t / MS).collect();
        assert_eq!(stamps, [0, 100, 250, 399, 400]);
    }

    #[test]
    fn periodic_publications_carry_the_trail_and_the_last_one_everything() {
        let mut path = PathBuilder::new(100 * MS, 1000 * MS);
        let mut sizes = Vec::new();
        for k in 0..=450 {
            if let Some(p) = path.push(k * 100 * MS, [0.0; 3]) {
                sizes.push(p.poses.len());
            }
        }
        // 10 samples per second: the trail holds 30 s of them plus the current one.
        assert_eq!(sizes[10], 101);
        assert_eq!(*sizes.last().unwrap(), 301);
        assert!(sizes.iter().all(|&n| n <= 301));
        assert!(
            path.push(45_100 * MS, [0.0; 3]).is_none(),
            "a sample due, no publication"
        );
        assert_eq!(path.finish().unwrap().poses.len(), 452);
    }

    #[test]
    fn a_long_flight_keeps_a_bounded_overview_that_ends_at_the_last_sample() {
        let mut path = PathBuilder::new(100 * MS, 1000 * MS);
        let n = 3 * OVERVIEW_POINTS as u64 + 5;
        for k in 0..n {
            path.push(k * 100 * MS, [k as f64, 0.0, 0.0]);
        }
        assert!(path.trail.len() <= 301 && path.overview.len() <= OVERVIEW_POINTS);
        let whole = path.finish().unwrap();
        let x: Vec<f64> = whole.poses.iter().map(|p| p.pose.position.x).collect();
        // Thinned twice: every 4th sample from the start, then the last one.
        assert_eq!(x[..3], [0.0, 4.0, 8.0]);
        assert_eq!(*x.last().unwrap(), (n - 1) as f64);
        assert!(x.windows(2).all(|w| w[1] > w[0]), "in time order");
        assert!(x.len() > OVERVIEW_POINTS / 2 && x.len() <= OVERVIEW_POINTS + 1);
    }

    #[test]
    fn an_empty_path_publishes_nothing() {
        assert!(PathBuilder::new(1, 1).finish().is_none());
    }
}
