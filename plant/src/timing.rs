//! Real time: the plant's timing statistics of a run, and its clock bookkeeping (state
//! publish stamps by tick, the absolute deadline schedule).

use hdrhistogram::Histogram;
use tandem_messages::protocol::{Stage, STAGES};
use tandem_messages::{Command, PlantTiming, MAX_ROBOTS};

/// The largest time a histogram tells apart (ns): a second. A longer one counts as a
/// second in the percentiles; the max is kept exactly.
const LONGEST_NS: u64 = 1_000_000_000;

/// The samples of one series over a run: a histogram of fixed size (two significant
/// digits: p50 and p99 within 1 %), so that memory does not grow with the run's length,
/// and the exact count and largest value. Adding one never allocates.
#[derive(Clone, Debug)]
struct Samples {
    histogram: Histogram<u32>,
    count: u64,
    max_us: f64,
}

impl Samples {
    fn new() -> Self {
        Self {
            histogram: Histogram::new_with_bounds(1, LONGEST_NS, 2)
                .expect("1 ns to a second at 2 digits are valid bounds"),
            count: 0,
            max_us: 0.0,
        }
    }

    fn push(&mut self, us: f64) {
        let ns = (us * 1e3).round().clamp(1.0, LONGEST_NS as f64) as u64;
        self.histogram.saturating_record(ns);
        self.count += 1;
        self.max_us = self.max_us.max(us);
    }

    /// p50, p99 (each within 1 % of it) and the max, in us; zeros when empty.
    fn percentiles(&self) -> [f64; 3] {
        if self.count == 0 {
            return [0.0; 3];
        }
        let h = &self.histogram;
        let at =
            |q: f64| (h.median_equivalent(h.value_at_quantile(q)) as f64 / 1e3).min(self.max_us);
        [at(0.5), at(0.99), self.max_us]
    }
}

/// The timing of a real-time run: tick lateness, deadline misses, per-robot command
/// latency and late commands, summarized into a [`PlantTiming`] at the end. Its memory is
/// fixed: a histogram per series.
#[derive(Clone, Debug)]
pub struct TimingStats {
    period_ns: u64,
    /// Lateness, then per robot of the mission its latency and stages (none when the
    /// statistics are not kept).
    series: Option<Box<Series>>,
    misses: u64,
    run: u64,
    longest: u64,
    late_commands: [u64; MAX_ROBOTS],
    held: [u64; MAX_ROBOTS],
}

/// The histograms of a run.
#[derive(Clone, Debug)]
struct Series {
    lateness: Samples,
    latency: Vec<Samples>,
    stages: Vec<[Samples; STAGES]>,
}

impl TimingStats {
    /// Statistics of a run of `period_ns` for `robots` robots, every buffer allocated
    /// here; `kept` false: none are kept (a replay's one-step plant).
    pub fn new(period_ns: u64, robots: usize, kept: bool) -> Self {
        let series = kept.then(|| {
            Box::new(Series {
                lateness: Samples::new(),
                latency: (0..robots).map(|_| Samples::new()).collect(),
                stages: (0..robots)
                    .map(|_| std::array::from_fn(|_| Samples::new()))
                    .collect(),
            })
        });
        Self {
            period_ns,
            series,
            misses: 0,
            run: 0,
            longest: 0,
            late_commands: [0; MAX_ROBOTS],
            held: [0; MAX_ROBOTS],
        }
    }

    /// The stages (us) of the command robot `robot` moved on.
    pub fn stages(&mut self, robot: usize, stages_us: &[f64; STAGES]) {
        if let Some(s) = self.series.as_mut().and_then(|s| s.stages.get_mut(robot)) {
            for (samples, &us) in s.iter_mut().zip(stages_us) {
                samples.push(us);
            }
        }
    }

    /// Robot `robot` was held with the object (no common tick of every arm's commands).
    pub fn held(&mut self, robot: usize) {
        if let Some(n) = self.held.get_mut(robot) {
            *n += 1;
        }
    }

    /// One tick that started `late_ns` behind its deadline: more than a period is a miss.
    pub fn tick(&mut self, late_ns: u64) {
        if let Some(s) = &mut self.series {
            s.lateness.push(late_ns as f64 / 1e3);
        }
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
        if let Some(l) = self.series.as_mut().and_then(|s| s.latency.get_mut(robot)) {
            l.push(ns as f64 / 1e3);
        }
    }

    /// Robot `robot`'s command came after the plant had stepped past it.
    pub fn late_command(&mut self, robot: usize) {
        if let Some(n) = self.late_commands.get_mut(robot) {
            *n += 1;
        }
    }

    /// The summary.
    pub fn finish(&self) -> PlantTiming {
        let mut t = PlantTiming {
            deadline_misses: self.misses,
            longest_miss_run: self.longest,
            late_commands: self.late_commands,
            held_ticks: self.held,
            ..PlantTiming::default()
        };
        let Some(s) = &self.series else {
            return t;
        };
        t.ticks = s.lateness.count;
        t.lateness_us = s.lateness.percentiles();
        for (out, l) in t.latency_us.iter_mut().zip(&s.latency) {
            *out = l.percentiles();
        }
        for (out, st) in t.stages_us.iter_mut().zip(&s.stages) {
            for (o, samples) in out.iter_mut().zip(st) {
                *o = samples.percentiles();
            }
        }
        t
    }
}

/// Publish stamps kept of the states (a ring of this many ticks).
pub const RING: usize = 256;

/// When each state of the last [`RING`] ticks was due and published (monotonic ns): a
/// command's latency is its send stamp minus the publish stamp of the state it answers.
#[derive(Clone, Debug)]
pub struct PublishRing {
    ns: [u64; RING],
    due: [u64; RING],
    woke: [u64; RING],
}

impl Default for PublishRing {
    fn default() -> Self {
        Self {
            ns: [0; RING],
            due: [0; RING],
            woke: [0; RING],
        }
    }
}

impl PublishRing {
    /// State `tick`, due at `due_ns` (its step's deadline), stepped from the wake-up at
    /// `woke_ns`, was published at `ns`.
    pub fn record(&mut self, tick: u64, due_ns: u64, woke_ns: u64, ns: u64) {
        let i = (tick % RING as u64) as usize;
        self.ns[i] = ns;
        self.due[i] = due_ns;
        self.woke[i] = woke_ns;
    }

    /// `stamp_ns` minus the publish stamp kept at `tick`'s slot (0 if earlier).
    pub fn since(&self, tick: u64, stamp_ns: u64) -> u64 {
        stamp_ns.saturating_sub(self.ns[(tick % RING as u64) as usize])
    }

    /// The stages (us) of command `c`'s period, applied at `applied_ns`: from the deadline
    /// of its state through the stamps the controller copied into it. A tick without
    /// cooperation has its whole pass as the first pass.
    pub fn stages_us(&self, c: &Command, applied_ns: u64) -> [f64; STAGES] {
        let i = (c.header.tick % RING as u64) as usize;
        let sent = c.header.stamp_ns;
        let us = |from: u64, to: u64| to.saturating_sub(from) as f64 / 1e3;
        let mut out = [0.0; STAGES];
        out[Stage::Wake as usize] = us(self.due[i], self.woke[i]);
        out[Stage::Step as usize] = us(self.woke[i], self.ns[i]);
        if c.request_ns == 0 {
            out[Stage::FirstPass as usize] = us(self.ns[i], sent);
        } else {
            out[Stage::FirstPass as usize] = us(self.ns[i], c.request_ns);
            out[Stage::Request as usize] = us(c.request_ns, c.paired_ns);
            out[Stage::Coordinator as usize] = us(c.paired_ns, c.answer_ns);
            out[Stage::SecondPass as usize] = us(c.answer_ns, sent);
        }
        out[Stage::Command as usize] = us(sent, applied_ns);
        out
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

    /// Whether `a` is within 1 % of `b`.
    fn near(a: f64, b: f64) -> bool {
        (a - b).abs() <= 0.01 * b.abs()
    }

    #[test]
    fn percentiles_are_p50_p99_within_a_percent_and_the_exact_max() {
        let mut s = Samples::new();
        assert_eq!(s.percentiles(), [0.0; 3]);
        for us in (1..=1000).rev() {
            s.push(f64::from(us) / 10.0);
        }
        let [p50, p99, max] = s.percentiles();
        assert!(near(p50, 50.0) && near(p99, 99.0), "{p50} {p99}");
        assert_eq!(max, 100.0);
        let mut one = Samples::new();
        one.push(7.25);
        let [p50, p99, max] = one.percentiles();
        assert!(near(p50, 7.25) && p99 <= max && max == 7.25, "{p50} {p99}");
        // A stall longer than the histogram's range is counted as its longest, and kept
        // exactly as the max.
        one.push(5e6);
        assert_eq!(one.percentiles()[2], 5e6);
    }

    #[test]
    fn misses_are_ticks_more_than_a_period_late_and_their_longest_run_counts() {
        let mut s = TimingStats::new(1000, 2, true);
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
        let mut s = TimingStats::new(1000, 2, true);
        s.latency(0, 2000);
        s.latency(1, 40_000);
        s.latency(1, 60_000);
        s.late_command(1);
        s.latency(MAX_ROBOTS, 1); // out of range: ignored
        s.late_command(MAX_ROBOTS);
        let t = s.finish();
        assert_eq!(t.latency_us[0], [2.0; 3]);
        assert!(near(t.latency_us[1][0], 40.0), "{:?}", t.latency_us[1]);
        assert_eq!(t.latency_us[1][1..], [60.0, 60.0]);
        assert_eq!(t.latency_us[2], [0.0; 3]);
        assert_eq!(t.late_commands[..4], [0, 1, 0, 0]);
    }

    #[test]
    fn recording_any_length_of_run_never_allocates_and_counts_every_tick() {
        let mut s = TimingStats::new(1000, 2, true);
        let n = tandem_testkit::allocations_in(|| {
            for k in 0..150_000 {
                s.tick(k % 5_000);
                s.latency(0, k);
                s.latency(1, k);
                s.stages(1, &[k as f64; STAGES]);
                s.held(0);
            }
        });
        assert_eq!(n, 0);
        let t = s.finish();
        assert_eq!(t.ticks, 150_000);
        assert_eq!(t.latency_us[0][2], 149.999);
        let none = TimingStats::new(1000, 2, false);
        assert_eq!(none.finish().ticks, 0, "not kept");
    }

    #[test]
    fn latency_is_measured_from_the_publish_of_the_state_answered() {
        let mut ring = PublishRing::default();
        ring.record(300, 4_900, 4_950, 5_000);
        ring.record(301, 5_900, 5_950, 6_000);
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
    fn the_stages_of_a_period_follow_the_stamps_and_add_up_to_deadline_to_apply() {
        let mut ring = PublishRing::default();
        ring.record(7, 10_000, 10_012, 10_030);
        let mut c = Command {
            request_ns: 10_080,
            paired_ns: 10_100,
            answer_ns: 10_120,
            ..Command::default()
        };
        c.header.tick = 7;
        c.header.stamp_ns = 10_170;
        let s = ring.stages_us(&c, 11_005);
        let ns: Vec<f64> = s.iter().map(|us| us * 1e3).collect();
        // Woken 12 ns late, stepped and published in 18.
        assert_eq!(ns, [12.0, 18.0, 50.0, 20.0, 20.0, 50.0, 835.0]);
        assert!((s.iter().sum::<f64>() * 1e3 - 1_005.0).abs() < 1e-9);
        // No cooperation: the whole pass is the first.
        let plain = Command { request_ns: 0, ..c };
        let s = ring.stages_us(&plain, 11_005);
        assert_eq!(s[Stage::FirstPass as usize] * 1e3, 140.0);
        assert_eq!(s[Stage::Request as usize], 0.0);
    }

    #[test]
    fn stages_and_held_ticks_are_summarized_per_robot() {
        let mut s = TimingStats::new(1000, 2, true);
        let mut st = [0.0; STAGES];
        for v in [1.0, 3.0, 2.0] {
            st[Stage::Coordinator as usize] = v;
            s.stages(1, &st);
        }
        s.held(0);
        s.held(0);
        s.stages(MAX_ROBOTS, &st); // out of range: ignored
        let t = s.finish();
        let [p50, p99, max] = t.stages_us[1][Stage::Coordinator as usize];
        assert!(
            near(p50, 2.0) && near(p99, 3.0) && max == 3.0,
            "{p50} {p99} {max}"
        );
        assert_eq!(t.stages_us[0][Stage::Coordinator as usize], [0.0; 3]);
        assert_eq!(t.held_ticks[..4], [2, 0, 0, 0]);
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
