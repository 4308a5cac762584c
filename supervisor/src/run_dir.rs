//! Where a launch puts its files unless told (`--run-dir`): `runs/YYYYMMDD-HHMMSS-<pid>`,
//! the date and time in UTC, the supervisor's pid telling apart launches of one second.

use std::path::PathBuf;

use jiff::Timestamp;

/// The run directory of a launch started now by this process.
pub fn default_run_dir() -> PathBuf {
    named(Timestamp::now(), std::process::id())
}

/// The run directory of a launch started at `at` by process `pid`.
fn named(at: Timestamp, pid: u32) -> PathBuf {
    PathBuf::from(format!("runs/{}-{pid}", at.strftime("%Y%m%d-%H%M%S")))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(second: i64) -> Timestamp {
        Timestamp::from_second(second).unwrap()
    }

    #[test]
    fn the_name_is_the_utc_date_time_and_pid() {
        assert_eq!(named(at(0), 1), PathBuf::from("runs/19700101-000000-1"));
        // 2023-11-14 22:13:20 UTC.
        assert_eq!(
            named(at(1_700_000_000), 4242),
            PathBuf::from("runs/20231114-221320-4242")
        );
        // A leap day, and the last second of a year: zero-padded, no rounding.
        assert_eq!(
            named(at(951_782_400), 7),
            PathBuf::from("runs/20000229-000000-7")
        );
        assert_eq!(
            named(at(1_735_689_599), 7),
            PathBuf::from("runs/20241231-235959-7")
        );
    }

    #[test]
    fn the_default_is_under_runs_and_ends_with_this_pid() {
        let dir = default_run_dir();
        let name = dir.strip_prefix("runs").unwrap().to_str().unwrap();
        let (stamp, pid) = name.rsplit_once('-').unwrap();
        assert_eq!(pid, std::process::id().to_string());
        assert_eq!(stamp.len(), "YYYYMMDD-HHMMSS".len());
        assert!(stamp.chars().enumerate().all(|(i, c)| if i == 8 {
            c == '-'
        } else {
            c.is_ascii_digit()
        }));
    }
}
