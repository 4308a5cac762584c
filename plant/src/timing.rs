//! Real time: the plant's timing statistics of a run, and its clock bookkeeping (state
//! publish stamps by tick, the absolute deadline schedule).

use tandem_messages::{PlantTiming, MAX_ROBOTS};

/// Percentiles p50, p99 and the max of `v` (sorted in place); zeros when empty.
pub fn percentiles(v: &mut [f64]) -> [f64; 3] {
    if v.is_empty() {
        return [0.0; 3];
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    [at(0.5), at(0.99), v[v.len() - 1]]
}

/// Samples with room for a whole run, set aside up front: adding one never allocates (a
/// sample beyond the room is dropped).
#[derive(Clone, Debug, Default)]
struct Samples(Vec<f64>);

impl Samples {
    fn with_room(n: usize) -> Self {
        Self(Vec::with_capacity(n))
    }

    fn push(&mut self, v: f64) {
        if self.0.len() < self.0.capacity() {
            self.0.push(v);
        }
    }
}

/// The timing of a real-time run: tick lateness, deadline misses, per-robot command
/// latency and late commands, summarized into a [`PlantTiming`] at the end.
#[derive(Clone, Debug)]
pub struct TimingStats {
    period_ns: u64,
    lateness: Samples,
    latency: [Samples; MAX_ROBOTS],
    misses: u64,
    run: u64,
    longest: u64,
    late_commands: [u64; MAX_ROBOTS],
}

impl TimingStats {
    /// Statistics of a run of at most `ticks` ticks of `period_ns` for `robots` robots
    /// (every buffer allocated here).
    pub fn new(period_ns: u64, robots: usize, ticks: usize) -> Self {
        Self {
            period_ns,
            lateness: Samples::with_room(ticks),
            latency: std::array::from_fn(|r| {
                Samples::with_room(if r < robots { ticks } else { 0 })
            }),
            misses: 0,
            run: 0,
            longest: 0,
            late_commands: [0; MAX_ROBOTS],
        }
    }

    /// One tick that started `late_ns` behind its deadline: more than a period is a miss.
    pub fn tick(&mut self, late_ns: u64) {
        self.lateness.push(late_ns as f64 / 1e3);
        if late_ns > self.period_ns {
            self.misses += 1;
            self.run += 1;
            self.longest = self.longest.max(self.run);
        } else {
            self.run = 0;
        }
    }

    /// Robot `robot`'s command came `ns` after the state it answers was published.
    pub fn latency(&mut self, robot: usize, ns: u64) {
        if let Some(l) = self.latency.get_mut(robot) {
            l.push(ns as f64 / 1e3);
        }
    }

    /// Robot `robot`'s command came after the plant had stepped past it.
    pub fn late_command(&mut self, robot: usize) {
        if let Some(n) = self.late_commands.get_mut(robot) {
            *n += 1;
        }
    }

    /// The summary (sorts the samples).
    pub fn finish(&mut self) -> PlantTiming {
        let mut t = PlantTiming {
            ticks: self.lateness.0.len() as u64,
            lateness_us: percentiles(&mut self.lateness.0),
            deadline_misses: self.misses,
            longest_miss_run: self.longest,
            late_commands: self.late_commands,
            ..PlantTiming::default()
        };
        for (out, l) in t.latency_us.iter_mut().zip(&mut self.latency) {
            *out = percentiles(&mut l.0);
        }
        t
    }
}

/// Publish stamps kept of the states (a ring of this many ticks).
pub const RING: usize = 256;

/// When each state of the last [`RING`] ticks was published (monotonic ns): a command's
/// latency is its send stamp minus the publish stamp of the state it answers.
#[derive(Clone, Debug)]
pub struct PublishRing {
    ns: [u64; RING],
}

impl Default for PublishRing {
    fn default() -> Self {
        Self { ns: [0; RING] }
    }
}

impl PublishRing {
    /// State `tick` was published at `ns`.
    pub fn record(&mut self, tick: u64, ns: u64) {
        self.ns[(tick % RING as u64) as usize] = ns;
    }

    /// `stamp_ns` minus the publish stamp kept at `tick`'s slot (0 if earlier).
    pub fn since(&self, tick: u64, stamp_ns: u64) -> u64 {
        stamp_ns.saturating_sub(self.ns[(tick % RING as u64) as usize])
    }

    /// The latency of a command of `tick` sent at `stamp_ns`, received while the plant is
    /// at tick `now`: only for a tick whose stamp the ring still holds (not a future one).
    pub fn latency(&self, tick: u64, stamp_ns: u64, now: u64) -> Option<u64> {
        (tick + RING as u64 > now && tick <= now).then(|| self.since(tick, stamp_ns))
    }
}

/// Absolute deadlines every period; after a long stall the slots already gone are
/// skipped instead of burst through.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Deadlines {
    next_ns: u64,
    period_ns: u64,
}

impl Deadlines {
    /// The schedule whose first deadline is one period after `now_ns`.
    pub fn start(now_ns: u64, period_ns: u64) -> Self {
        Self {
            next_ns: now_ns + period_ns,
            period_ns,
        }
    }

    /// The current deadline (monotonic ns).
    pub fn next(&self) -> u64 {
        self.next_ns
    }

    /// How far behind the current deadline `at_ns` is (0 if not behind).
    pub fn lateness(&self, at_ns: u64) -> u64 {
        at_ns.saturating_sub(self.next_ns)
    }

    /// Moves on one period, at `now_ns`: if that deadline is more than a period gone
    /// already, on to the last slot not after `now_ns`. Returns the new deadline.
    pub fn advance(&mut self, now_ns: u64) -> u64 {
        self.next_ns += self.period_ns;
        if now_ns > self.next_ns + self.period_ns {
            self.next_ns += (now_ns - self.next_ns) / self.period_ns * self.period_ns;
        }
        self.next_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_p50_p99_and_the_max() {
        let mut v: Vec<f64> = (1..=100).rev().map(f64::from).collect();
        assert_eq!(percentiles(&mut v), [51.0, 99.0, 100.0]);
        assert_eq!(percentiles(&mut []), [0.0; 3]);
        assert_eq!(percentiles(&mut [7.0]), [7.0; 3]);
    }

    #[test]
    fn misses_are_ticks_more_than_a_period_late_and_their_longest_run_counts() {
        let mut s = TimingStats::new(1000, 2, 16);
        for late in [0, 1500, 2000, 10, 1001, 1000, 3000, 4000, 5000, 0] {
            s.tick(late);
        }
        let t = s.finish();
        assert_eq!(t.ticks, 10);
        assert_eq!(t.deadline_misses, 6);
        assert_eq!(t.longest_miss_run, 3);
        assert_eq!(t.lateness_us[2], 5.0);
    }

    #[test]
    fn latency_and_late_commands_are_per_robot() {
        let mut s = TimingStats::new(1000, 2, 16);
        s.latency(0, 2000);
        s.latency(1, 40_000);
        s.latency(1, 60_000);
        s.late_command(1);
        s.latency(MAX_ROBOTS, 1); // out of range: ignored
        s.late_command(MAX_ROBOTS);
        let t = s.finish();
        assert_eq!(t.latency_us[0], [2.0; 3]);
        assert_eq!(t.latency_us[1], [60.0, 60.0, 60.0]);
        assert_eq!(t.latency_us[2], [0.0; 3]);
        assert_eq!(t.late_commands, [0, 1, 0, 0]);
    }

    #[test]
    fn recording_a_whole_run_never_allocates() {
        let mut s = TimingStats::new(1000, 2, 100);
        let n = tandem_testkit::allocations_in(|| {
            for k in 0..150 {
                s.tick(k);
                s.latency(0, k);
                s.latency(1, k);
            }
        });
        assert_eq!(n, 0);
        assert_eq!(s.finish().ticks, 100, "the room is the run's length");
    }

    #[test]
    fn latency_is_measured_from_the_publish_of_the_state_answered() {
        let mut ring = PublishRing::default();
        ring.record(300, 5_000);
        ring.record(301, 6_000);
        assert_eq!(ring.latency(300, 5_700, 301), Some(700));
        assert_eq!(ring.latency(302, 9_000, 301), None, "not published yet");
        assert_eq!(
            ring.latency(300 - RING as u64, 9_000, 301),
            None,
            "overwritten"
        );
        assert_eq!(ring.since(301, 5_000), 0, "a clock step back is no latency");
    }

    #[test]
    fn deadlines_stay_on_the_absolute_schedule_and_skip_after_a_stall() {
        let mut d = Deadlines::start(10_000, 1_000);
        assert_eq!(d.next(), 11_000);
        assert_eq!(d.lateness(11_300), 300);
        assert_eq!(d.lateness(10_900), 0);
        // Late but within a period: no drift, the next slot is kept.
        assert_eq!(d.advance(11_900), 12_000);
        assert_eq!(
            d.advance(13_500),
            13_000,
            "one period behind still catches up"
        );
        // A stall: the slots gone are skipped, the phase of the schedule kept.
        assert_eq!(d.advance(18_400), 18_000);
        assert_eq!(d.advance(18_500), 19_000);
    }
}
