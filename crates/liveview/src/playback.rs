//! Playback control of recorded flights: a [`Timeline`] of messages in log-time order and a
//! [`Player`] that answers play, pause, seek and speed requests (the Foxglove play bar's) and
//! says which messages are due. Pure: the wall clock comes in as an argument, so the state
//! machine is tested without sleeping; the server loop around it is in flatflow-runtime.

use std::ops::Range;
use std::time::Duration;

/// One message of a timeline: topic (prefix included), log time (simulated ns), CDR bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Entry {
    /// Topic as served.
    pub topic: String,
    /// Log time, simulated ns.
    pub log_time_ns: u64,
    /// CDR payload.
    pub bytes: Vec<u8>,
}

/// Messages in log-time order (ties keep the order they were added in: a bag's file order).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Timeline {
    entries: Vec<Entry>,
}

impl Timeline {
    /// A timeline of `entries`, sorted by log time (stable).
    pub fn new(mut entries: Vec<Entry>) -> Self {
        entries.sort_by_key(|e| e.log_time_ns);
        Self { entries }
    }

    /// The messages, in order.
    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    /// The messages, in order, given back.
    pub fn into_entries(self) -> Vec<Entry> {
        self.entries
    }

    /// First and last log time; `None` when empty.
    pub fn range(&self) -> Option<(u64, u64)> {
        Some((
            self.entries.first()?.log_time_ns,
            self.entries.last()?.log_time_ns,
        ))
    }

    /// Index of the first message at or after `t_ns`.
    pub fn index_at(&self, t_ns: u64) -> usize {
        self.entries.partition_point(|e| e.log_time_ns < t_ns)
    }
}

/// What the player is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Sending messages as their time comes.
    Playing,
    /// Holding still.
    Paused,
    /// Past the last message.
    Ended,
}

/// A request of the play bar: play or pause, at a speed, after an optional seek.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Request {
    /// Play (true) or pause.
    pub play: bool,
    /// Speed relative to the simulated clock.
    pub speed: f32,
    /// Seek here first (simulated ns).
    pub seek_ns: Option<u64>,
}

/// The player's state as the play bar shows it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// Playing, paused or ended.
    pub status: Status,
    /// The simulated time reached, ns.
    pub current_ns: u64,
    /// Speed.
    pub speed: f32,
    /// This state answers a seek: panels drop what they hold.
    pub did_seek: bool,
}

/// The slowest and the fastest speed a player takes (the play bar offers 0.01x to 100x-ish;
/// beyond these a wait or a batch would be absurd).
pub const SPEEDS: std::ops::RangeInclusive<f32> = 0.001..=1000.0;

/// Why a request was not applied as asked.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum RequestError {
    /// A speed outside [`SPEEDS`] (or not a number).
    #[error("playback speed {0} is not within 0.001..=1000")]
    Speed(f32),
}

/// `speed` if it is within [`SPEEDS`].
pub fn checked_speed(speed: f32) -> Result<f32, RequestError> {
    match SPEEDS.contains(&speed) {
        true => Ok(speed),
        false => Err(RequestError::Speed(speed)),
    }
}

/// Plays a [`Timeline`] against a wall clock given as the time since any fixed origin.
#[derive(Debug, Clone, PartialEq)]
pub struct Player {
    range: (u64, u64),
    status: Status,
    speed: f32,
    /// Simulated time at `anchor`.
    at_ns: u64,
    /// Wall time at which `at_ns` held.
    anchor: Duration,
    /// Index of the next message to send.
    next: usize,
}

impl Player {
    /// A player at the start of `timeline` (empty: a zero range), playing at `speed` unless
    /// `paused`; a speed outside [`SPEEDS`] is an error.
    pub fn new(
        timeline: &Timeline,
        speed: f32,
        paused: bool,
        now: Duration,
    ) -> Result<Self, RequestError> {
        let range = timeline.range().unwrap_or((0, 0));
        Ok(Self {
            range,
            status: if paused {
                Status::Paused
            } else {
                Status::Playing
            },
            speed: checked_speed(speed)?,
            at_ns: range.0,
            anchor: now,
            next: 0,
        })
    }

    /// The simulated time reached at `now`, within the range.
    pub fn time(&self, now: Duration) -> u64 {
        if self.status != Status::Playing {
            return self.at_ns;
        }
        let elapsed = now.saturating_sub(self.anchor).as_secs_f64() * f64::from(self.speed);
        let t = self.at_ns.saturating_add((elapsed * 1e9) as u64);
        t.min(self.range.1)
    }

    /// The state at `now`.
    pub fn state(&self, now: Duration, did_seek: bool) -> State {
        State {
            status: self.status,
            current_ns: self.time(now),
            speed: self.speed,
            did_seek,
        }
    }

    /// Applies a request: the seek first (clamped into the range), then the speed, then play
    /// or pause. Playing from the end starts over (a seek to the start). A bad speed keeps
    /// the previous one (the rest still applies) and is returned beside the state.
    pub fn control(
        &mut self,
        r: &Request,
        timeline: &Timeline,
        now: Duration,
    ) -> (State, Option<RequestError>) {
        self.hold(now);
        let mut seek = r.seek_ns;
        if r.play && seek.is_none() && self.status == Status::Ended {
            seek = Some(self.range.0);
        }
        if let Some(t) = seek {
            self.at_ns = t.clamp(self.range.0, self.range.1);
            self.next = timeline.index_at(self.at_ns);
            self.status = Status::Paused;
        }
        let error = checked_speed(r.speed).map(|s| self.speed = s).err();
        match (r.play, self.status) {
            (true, _) => self.status = Status::Playing,
            (false, Status::Ended) => {}
            (false, _) => self.status = Status::Paused,
        }
        if self.status == Status::Playing && self.next >= timeline.entries().len() {
            self.status = Status::Ended;
        }
        (self.state(now, seek.is_some()), error)
    }

    /// Freezes the time reached at `now` as the new anchor (before any change of state).
    fn hold(&mut self, now: Duration) {
        self.at_ns = self.time(now);
        self.anchor = now;
    }

    /// The messages due by `now` (indices into the timeline), and whether playing just
    /// reached the end.
    pub fn due(&mut self, timeline: &Timeline, now: Duration) -> (Range<usize>, bool) {
        let from = self.next;
        if self.status != Status::Playing {
            return (from..from, false);
        }
        let t = self.time(now);
        let entries = timeline.entries();
        let n = entries[from..].partition_point(|e| e.log_time_ns <= t);
        self.next = from + n;
        let ended = self.next >= entries.len();
        if ended {
            self.hold(now);
            self.status = Status::Ended;
        }
        (from..self.next, ended)
    }

    /// How long from `now` until the next message is due; `None` unless playing.
    pub fn wait(&self, timeline: &Timeline, now: Duration) -> Option<Duration> {
        if self.status != Status::Playing {
            return None;
        }
        let next = timeline.entries().get(self.next)?.log_time_ns;
        let ahead_s = next.saturating_sub(self.time(now)) as f64 * 1e-9;
        // At the slowest speed a day ahead fits a Duration many times over.
        Some(Duration::from_secs_f64(ahead_s / f64::from(self.speed)))
    }

    /// Playing, paused or ended.
    pub fn status(&self) -> Status {
        self.status
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    /// One message every 100 ms of simulated time from 0 to 10 s.
    fn timeline() -> Timeline {
        let entries = (0..=100u64).rev().map(|i| Entry {
            topic: format!("/t{}", i % 3),
            log_time_ns: i * S / 10,
            bytes: vec![i as u8],
        });
        Timeline::new(entries.collect())
    }

    fn ms(ms: u64) -> Duration {
        Duration::from_millis(ms)
    }

    fn req(play: bool, speed: f32, seek_ns: Option<u64>) -> Request {
        Request {
            play,
            speed,
            seek_ns,
        }
    }

    #[test]
    fn a_timeline_is_in_log_time_order_with_its_range() {
        let tl = timeline();
        let times: Vec<u64> = tl.entries().iter().map(|e| e.log_time_ns).collect();
        assert!(times.windows(2).all(|w| w[0] <= w[1]));
        assert_eq!(tl.range(), Some((0, 10 * S)));
        assert_eq!(tl.index_at(S), 10);
        assert_eq!(tl.index_at(S + 1), 11);
        assert_eq!(Timeline::default().range(), None);
    }

    #[test]
    fn playing_sends_what_is_due_at_the_speed_then_ends() {
        let tl = timeline();
        let mut p = Player::new(&tl, 2.0, false, ms(0)).unwrap();
        assert_eq!(p.due(&tl, ms(0)), (0..1, false));
        // 500 ms of wall time at speed 2 is 1 s simulated: messages 1..=10.
        assert_eq!(p.due(&tl, ms(500)), (1..11, false));
        assert_eq!(p.wait(&tl, ms(500)), Some(ms(50)));
        assert_eq!(p.due(&tl, ms(5_000)), (11..101, true));
        assert_eq!(p.status(), Status::Ended);
        assert_eq!(p.time(ms(9_000)), 10 * S);
        assert_eq!(p.wait(&tl, ms(9_000)), None);
    }

    #[test]
    fn pause_holds_the_time_and_play_resumes_from_it() {
        let tl = timeline();
        let mut p = Player::new(&tl, 1.0, false, ms(0)).unwrap();
        let (s, e) = p.control(&req(false, 1.0, None), &tl, ms(1_000));
        assert_eq!(
            (s.status, s.current_ns, s.did_seek, e),
            (Status::Paused, S, false, None)
        );
        assert_eq!(p.due(&tl, ms(3_000)), (0..0, false));
        assert_eq!(p.time(ms(3_000)), S);
        p.control(&req(true, 1.0, None), &tl, ms(3_000));
        assert_eq!(p.due(&tl, ms(3_500)), (0..16, false));
    }

    #[test]
    fn a_seek_continues_from_the_requested_stamp_in_both_directions() {
        let tl = timeline();
        let mut p = Player::new(&tl, 1.0, false, ms(0)).unwrap();
        p.due(&tl, ms(5_000));
        let (s, _) = p.control(&req(true, 1.0, Some(2 * S + 50_000_000)), &tl, ms(5_000));
        assert!(s.did_seek && s.status == Status::Playing);
        assert_eq!(s.current_ns, 2 * S + 50_000_000);
        // The next message is the first at or after the seek: 2.1 s.
        assert_eq!(p.due(&tl, ms(5_050)), (21..22, false));
        let (s, _) = p.control(&req(false, 1.0, Some(8 * S)), &tl, ms(6_000));
        assert_eq!((s.status, s.current_ns), (Status::Paused, 8 * S));
        assert_eq!(p.due(&tl, ms(7_000)), (80..80, false));
    }

    #[test]
    fn seeks_outside_the_range_are_clamped_and_play_at_the_end_starts_over() {
        let tl = timeline();
        let mut p = Player::new(&tl, 1.0, true, ms(0)).unwrap();
        let (s, _) = p.control(&req(true, 1.0, Some(99 * S)), &tl, ms(0));
        assert_eq!((s.status, s.current_ns), (Status::Playing, 10 * S));
        assert_eq!(p.due(&tl, ms(0)), (100..101, true));
        assert_eq!(p.status(), Status::Ended);
        let (s, _) = p.control(&req(true, 1.0, None), &tl, ms(10));
        assert_eq!(
            (s.status, s.current_ns, s.did_seek),
            (Status::Playing, 0, true)
        );
        assert_eq!(p.due(&tl, ms(10)), (0..1, false));
    }

    #[test]
    fn a_bad_speed_keeps_the_previous_one_and_says_so() {
        let tl = timeline();
        let mut p = Player::new(&tl, 4.0, false, ms(0)).unwrap();
        for bad in [0.0, -1.0, f32::NAN, f32::INFINITY, 1e-20, 1e9] {
            let (s, e) = p.control(&req(true, bad, None), &tl, ms(0));
            assert_eq!(s.speed, 4.0, "{bad}");
            assert!(matches!(e, Some(RequestError::Speed(_))), "{bad}");
        }
        // A speed change re-anchors: the time reached so far stays.
        p.control(&req(true, 0.5, None), &tl, ms(1_000));
        assert_eq!(p.time(ms(3_000)), 5 * S);
        assert!(Player::new(&tl, 1e-20, false, ms(0)).is_err());
        // The slowest speed: the wait to the next message is long, but a Duration.
        p.control(&req(true, 0.001, None), &tl, ms(3_000));
        p.due(&tl, ms(3_000));
        assert!(p.wait(&tl, ms(3_000)).is_some_and(|w| w > ms(1_000)));
    }
}
