//! What a process of the run used over its lives: the largest peak RSS of any life, and
//! the CPU time of all of them, from samples of the running life.

/// One life's use so far.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LifeUsage {
    /// Peak resident set size (VmHWM, KiB).
    pub peak_rss_kib: u64,
    /// User plus system CPU time (s).
    pub cpu_s: f64,
}

/// A process's use over its lives.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Usage {
    pid: u32,
    life: LifeUsage,
    /// The CPU time of the lives before the current one (s).
    earlier_cpu_s: f64,
    peak_rss_kib: u64,
}

impl Usage {
    /// A sample of the life of `pid` (a new pid is a new life: the old one's CPU time is
    /// kept).
    pub fn sample(&mut self, pid: u32, life: LifeUsage) {
        if pid != self.pid {
            self.earlier_cpu_s += self.life.cpu_s;
            self.pid = pid;
            self.life = LifeUsage::default();
        }
        self.life.cpu_s = self.life.cpu_s.max(life.cpu_s);
        self.peak_rss_kib = self.peak_rss_kib.max(life.peak_rss_kib);
    }

    /// The largest peak RSS of any life (KiB).
    pub fn peak_rss_kib(&self) -> u64 {
        self.peak_rss_kib
    }

    /// The CPU time of every life, as last sampled (s).
    pub fn cpu_s(&self) -> f64 {
        self.earlier_cpu_s + self.life.cpu_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn life(peak_rss_kib: u64, cpu_s: f64) -> LifeUsage {
        LifeUsage {
            peak_rss_kib,
            cpu_s,
        }
    }

    #[test]
    fn cpu_adds_up_over_lives_and_rss_is_the_largest_lifes() {
        let mut u = Usage::default();
        u.sample(10, life(2_000, 0.5));
        u.sample(10, life(3_000, 1.5));
        assert_eq!((u.cpu_s(), u.peak_rss_kib()), (1.5, 3_000));
        u.sample(11, life(1_000, 0.25));
        assert_eq!((u.cpu_s(), u.peak_rss_kib()), (1.75, 3_000));
    }
}
