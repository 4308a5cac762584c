//! A per-channel rate bound with time as an input: the recording's `/tf` (simulated time)
//! and every channel of the live view (wall time) pass through one.

/// Lets a message through at most once per period, and counts the ones it holds back.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Throttle {
    period_ns: u64,
    /// The first time the next message may pass (None: the first one always passes).
    next_ns: Option<u64>,
    /// Messages held back so far.
    dropped: u64,
}

impl Throttle {
    /// At most one message per `period_ns` (0: every message).
    pub fn every(period_ns: u64) -> Self {
        Self {
            period_ns,
            next_ns: None,
            dropped: 0,
        }
    }

    /// At most `hz` messages per second (`None`: every message).
    pub fn at_most(hz: Option<f64>) -> Self {
        Self::every(hz.map_or(0, |hz| (1e9 / hz).round() as u64))
    }

    /// Whether a message at `now_ns` passes. The next may pass one period after the time
    /// this one was due, so that a steady stream keeps the rate without drifting down.
    pub fn admit(&mut self, now_ns: u64) -> bool {
        match self.next_ns {
            Some(next) if now_ns < next => {
                self.dropped += 1;
                false
            }
            Some(next) => {
                // Behind by more than a period (a pause): start over from now.
                let due = if now_ns - next >= self.period_ns {
                    now_ns
                } else {
                    next
                };
                self.next_ns = Some(due + self.period_ns);
                true
            }
            None => {
                self.next_ns = Some(now_ns + self.period_ns);
                true
            }
        }
    }

    /// Messages held back so far.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_kilohertz_stream_through_a_hundred_hertz_bound_passes_one_in_ten() {
        let mut t = Throttle::at_most(Some(100.0));
        let passed = (0..1000u64).filter(|&i| t.admit(i * 1_000_000)).count();
        assert_eq!(passed, 100);
        assert_eq!(t.dropped(), 900);
    }

    #[test]
    fn jittered_arrivals_keep_the_rate_and_a_pause_restarts_it() {
        let mut t = Throttle::every(10);
        // Due at 0, 10, 20, 30: late arrivals pass and keep the schedule.
        let passed: Vec<u64> = [0, 4, 13, 19, 23, 31, 33]
            .into_iter()
            .filter(|&n| t.admit(n))
            .collect();
        assert_eq!(passed, vec![0, 13, 23, 31]);
        // After a pause, the next passes and the one right after does not.
        assert!(t.admit(1_000));
        assert!(!t.admit(1_005));
        assert!(t.admit(1_010));
    }

    #[test]
    fn no_bound_passes_everything() {
        let mut t = Throttle::at_most(None);
        assert!((0..100).all(|i| t.admit(i / 3)));
        assert_eq!(t.dropped(), 0);
    }
}
