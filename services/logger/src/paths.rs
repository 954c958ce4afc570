//! Paths for Foxglove, grown from samples and republished whole at a fixed cadence.

use flatflow_msgs::viz::{self, Path};

/// How much of the path a periodic publication carries: the last 30 simulated seconds.
/// Republishing the whole path every time made the recording quadratic in the flight's
/// length (a 314 s flight wrote 1.5 million poses, more than all other messages together);
/// the trail keeps the cost per publication bounded, and the last publication still
/// carries the whole path.
pub(crate) const TRAIL_NS: u64 = 30_000_000_000;

/// A path decimated to one sample per `sample_period_ns` and published at most once per
/// `publish_period_ns` (its last [`TRAIL_NS`]), both on the simulated clock, then whole at
/// the end.
#[derive(Debug)]
pub(crate) struct PathBuilder {
    sample_period_ns: u64,
    publish_period_ns: u64,
    points: Vec<(u64, [f64; 3])>,
    next_sample_ns: u64,
    next_publish_ns: u64,
    unpublished: bool,
}

impl PathBuilder {
    /// An empty path; both periods must be positive.
    pub(crate) fn new(sample_period_ns: u64, publish_period_ns: u64) -> Self {
        Self {
            sample_period_ns,
            publish_period_ns,
            points: Vec::new(),
            next_sample_ns: 0,
            next_publish_ns: 0,
            unpublished: false,
        }
    }

    /// Takes the sample if one is due at `stamp_ns` (earlier stamps are ignored), and returns
    /// the path if a publication is due.
    pub(crate) fn push(&mut self, stamp_ns: u64, pos_m: [f64; 3]) -> Option<Path> {
        if stamp_ns < self.next_sample_ns {
            return None;
        }
        self.points.push((stamp_ns, pos_m));
        self.next_sample_ns = next_multiple(stamp_ns, self.sample_period_ns);
        self.unpublished = true;
        if stamp_ns < self.next_publish_ns {
            return None;
        }
        self.next_publish_ns = next_multiple(stamp_ns, self.publish_period_ns);
        let from = stamp_ns.saturating_sub(TRAIL_NS);
        self.publish(stamp_ns, self.points.partition_point(|&(t, _)| t < from))
    }

    /// The whole path stamped at its last sample, if it has samples not yet published.
    pub(crate) fn finish(&mut self) -> Option<Path> {
        let &(last_ns, _) = self.points.last()?;
        self.publish(last_ns, 0)
    }

    /// The points from index `first` on, stamped `stamp_ns`, if any sample is new.
    fn publish(&mut self, stamp_ns: u64, first: usize) -> Option<Path> {
        if !std::mem::take(&mut self.unpublished) {
            return None;
        }
        Some(viz::path(viz::WORLD_FRAME, stamp_ns, &self.points[first..]))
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
        let stamps: Vec<u64> = path.points.iter().map(|&(t, _)| t / MS).collect();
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
    fn an_empty_path_publishes_nothing() {
        assert!(PathBuilder::new(1, 1).finish().is_none());
    }
}
