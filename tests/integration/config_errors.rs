//! Bad mission files: `tandem sim` starts nothing, exits 2, and names file, line, column,
//! key and what was expected.

use std::process::Command;

fn base() -> String {
    std::fs::read_to_string(format!(
        "{}/configs/cooperative_course.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
}

/// Writes `text` to a temporary file, runs `tandem sim` on it, returns (exit code, stderr, path).
fn sim(name: &str, text: &str) -> (Option<i32>, String, String) {
    let dir = std::env::temp_dir().join(format!("tandem-config-errors-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .arg("sim")
        .arg(&path)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        path.display().to_string(),
    )
}

/// 1-based line of the first line of `text` containing `needle`.
fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).expect(needle) + 1
}

fn replace_once(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "fixture lost `{from}`");
    text.replacen(from, to, 1)
}

fn check(name: &str, text: &str, line_needle: &str, column: usize, key: &str, says: &str) {
    let (code, err, path) = sim(name, text);
    assert_eq!(code, Some(2), "{name}: {err}");
    let line = line_of(text, line_needle);
    let want = format!("{path}:{line}:{column}: {key}: ");
    assert!(err.contains(&want), "{name}: expected `{want}` in:\n{err}");
    assert!(err.contains(says), "{name}: expected `{says}` in:\n{err}");
}

#[test]
fn unknown_key() {
    let text = replace_once(&base(), "gain = 1.5\n", "gian = 1.5\n");
    check(
        "unknown_key",
        &text,
        "gian = 1.5",
        1,
        "tasks.gian",
        "unknown field `gian`, expected one of",
    );
}

#[test]
fn wrong_type() {
    let text = replace_once(&base(), "dt = 0.005", "dt = \"fast\"");
    check(
        "wrong_type",
        &text,
        "dt = \"fast\"",
        6,
        "mission.dt",
        "invalid type: string \"fast\", expected f64",
    );
}

#[test]
fn action_names_a_task_not_in_the_unified_list() {
    let text = replace_once(
        &base(),
        "\"tool_left\", \"tool_right\"]\nuntil",
        "\"tool_lft\", \"tool_right\"]\nuntil",
    );
    let (code, err, _) = sim("unknown_task", &text);
    assert_eq!(code, Some(2));
    assert!(
        err.contains("actions.go_to_grasp.tasks: no task named `tool_lft` in the unified list"),
        "{err}"
    );
    let line = line_of(&text, "\"tool_lft\"");
    assert!(err.contains(&format!(":{line}:")), "{err}");
}

#[test]
fn robot_without_a_model() {
    let text = replace_once(
        &base(),
        "name = \"right\"\nmodel = \"panda\"\n",
        "name = \"right\"\n",
    );
    let (code, err, path) = sim("no_model", &text);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains(&path) && err.contains("missing field `model`"),
        "{err}"
    );
}

#[test]
fn non_positive_dt() {
    let text = replace_once(&base(), "dt = 0.005", "dt = 0.0");
    check(
        "zero_dt",
        &text,
        "dt = 0.0",
        6,
        "mission.dt",
        "expected 0.000001 to 1 s, found 0",
    );
    let text = replace_once(&base(), "dt = 0.005", "dt = -0.01");
    check(
        "negative_dt",
        &text,
        "dt = -0.01",
        6,
        "mission.dt",
        "found -0.01",
    );
}

#[test]
fn goal_with_nan() {
    let text = replace_once(
        &base(),
        "object_goal = { xyz = [0.60, 0.40, 0.48] }",
        "object_goal = { xyz = [0.60, nan, 0.48] }",
    );
    check(
        "nan_goal",
        &text,
        "object_goal = ",
        23,
        "goals.object_goal.xyz",
        "element 1 is NaN",
    );
}

#[test]
fn field_of_another_kind() {
    let text = replace_once(
        &base(),
        "buffer = 0.17\n",
        "buffer = 0.17\ngoal = \"left_grasp\"\n",
    );
    check(
        "wrong_field",
        &text,
        "goal = \"left_grasp\"",
        8,
        "tasks.joint_limits_left.goal",
        "does not apply to a `joint_limits` task",
    );
}

#[test]
fn override_of_a_missing_element() {
    let dir = format!(
        "{}/configs/cooperative_course.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(["sim", &dir, "--set", "tasks.nope.gain=1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr)
        .contains("--set: tasks.nope.gain: no element named `nope`"));
}

#[test]
fn a_fault_limit_of_zero_ticks() {
    let text = format!("{}\n[faults]\nstale_ticks = 0\n", base());
    check(
        "fault_limit",
        &text,
        "stale_ticks = 0",
        15,
        "faults.stale_ticks",
        "expected an integer from 1 to 1000000, found 0",
    );
}

#[test]
fn a_negative_restart_window() {
    let text = format!("{}\n[faults]\nrestart_window_s = -1.0\n", base());
    check(
        "restart_window",
        &text,
        "restart_window_s = -1.0",
        20,
        "faults.restart_window_s",
        "expected a number > 0 and at most 86400 s, found -1",
    );
}

#[test]
fn a_start_pose_outside_the_joint_limits_starts_nothing() {
    // The issue's own example: joint 4 of a Panda may not be 0 (its range ends at -0.0698).
    let config = format!("{}/configs/cooperative.toml", env!("CARGO_MANIFEST_DIR"));
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(["sim", &config, "--set", "robots.left.q0=[0,0,0,0,0,0,9]"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    let text = std::fs::read_to_string(&config).unwrap();
    let line = line_of(&text, "q0 = ");
    let want = format!(
        "{config}:{line}:13: robots.left.q0: joint 4 is 0 rad, outside its limits [-3.0718, -0.0698]"
    );
    assert!(err.contains(&want), "expected `{want}` in:\n{err}");
    // Nothing ran: no progress, no summary line.
    assert!(
        !err.contains("NOT completed") && out.stdout.is_empty(),
        "{err}"
    );
}

#[test]
fn a_start_joint_past_its_upper_limit_names_that_joint() {
    let text = replace_once(&base(), "1.53975, 0.753872]", "1.53975, 3.0]");
    check(
        "q0_upper",
        &text,
        "1.53975, 3.0]",
        text.lines()
            .find(|l| l.contains("1.53975, 3.0]"))
            .unwrap()
            .find("3.0]")
            .unwrap()
            + 1,
        "robots.left.q0",
        "joint 7 is 3 rad, outside its limits [-2.8973, 2.8973]",
    );
}

#[test]
fn a_vehicle_pitched_to_the_singularity() {
    let config = format!("{}/configs/uvms_nodule.toml", env!("CARGO_MANIFEST_DIR"));
    let text = replace_once(
        &std::fs::read_to_string(config).unwrap(),
        "vehicle0 = [8.5, 38.5, -36.0, 0.0, -0.06, 0.5]",
        "vehicle0 = [8.5, 38.5, -36.0, 0.0, -1.6, 0.5]",
    );
    check(
        "vehicle_pitch",
        &text,
        "vehicle0 = ",
        12,
        "robots.robust.vehicle0",
        "pitch (element 4) is -1.6 rad: expected |pitch| < pi/2",
    );
}

#[test]
fn a_bell_band_of_zero() {
    let config = format!("{}/configs/uvms_nodule.toml", env!("CARGO_MANIFEST_DIR"));
    let text = replace_once(
        &std::fs::read_to_string(config).unwrap(),
        "band = 0.02\n",
        "band = 0.0\n",
    );
    let line = text.lines().position(|l| l == "band = 0.0").unwrap();
    let task = text
        .lines()
        .take(line)
        .filter(|l| l.starts_with("name = "))
        .last()
        .unwrap();
    let name = task.trim_start_matches("name = ").trim_matches('"');
    check(
        "band_zero",
        &text,
        "band = 0.0",
        8,
        &format!("tasks.{name}.band"),
        "expected a finite number > 0, found 0",
    );
}

/// Runs `tandem ARGS...` and returns (exit code, stderr).
fn tandem(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A value only the process layer used to meet (the plant's preallocation, the
/// supervisor's timers, an injection that never fires) is a config error of the launch:
/// exit 2, the file and line or the flag, the key and what is allowed, and no run made.
#[test]
fn launch_values_the_processes_cannot_honour_are_config_errors() {
    let config = format!("{}/configs/cooperative.toml", env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!(
        "tandem-config-errors-launch-{}",
        std::process::id()
    ));
    let run = dir.to_str().unwrap();
    let rate = line_of(&std::fs::read_to_string(&config).unwrap(), "rate_hz = ");
    let cases: [(&[&str], String); 8] = [
        (&["--mode", "realtime", "--set", "mission.rate_hz=1e9"], format!("cooperative.toml:{rate}:11: mission.rate_hz: expected 10 to 2000 Hz, found 1000000000")),
        (&["--mode", "realtime", "--set", "mission.rate_hz=1e30"], "mission.rate_hz: expected 10 to 2000 Hz".into()),
        (&["--mode", "realtime", "--set", "mission.rate_hz=100000"], "mission.rate_hz: expected 10 to 2000 Hz, found 100000".into()),
        (&["--mode", "realtime", "--set", "mission.rate_hz=0.001"], "mission.rate_hz: expected 10 to 2000 Hz, found 0.001".into()),
        (&["--set", "faults.hang_timeout_s=0.001"], "faults.hang_timeout_s: expected at least 0.2 s (twice the heartbeat interval".into()),
        (&["--mode", "realtime", "--set", "mission.max_time_s=100000"], "mission.max_time_s: a real-time run of 100000000 ticks".into()),
        (&["--inject", "kill:plant@-3"], "--inject: kill:plant@-3: the time is -3 s: expected 0 to 60 s".into()),
        (&["--inject", "kill:plant@1e9"], "--inject: kill:plant@1e9: the time is 1000000000 s".into()),
    ];
    for (extra, says) in cases {
        let mut args = vec!["launch", &config, "--run-dir", run];
        args.extend_from_slice(extra);
        let (code, err) = tandem(&args);
        assert_eq!(code, Some(2), "{extra:?}: {err}");
        assert!(
            err.contains(&says),
            "{extra:?}: expected `{says}` in:\n{err}"
        );
        assert!(!dir.exists(), "{extra:?}: made {}", dir.display());
    }
}

#[test]
fn the_mujoco_engine_in_a_build_without_it_is_a_config_error_at_its_line() {
    let text = std::fs::read_to_string(format!(
        "{}/configs/cooperative_mujoco.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    if cfg!(feature = "mujoco") {
        // Built with it: a UVMS is what MuJoCo does not model.
        let uvms = std::fs::read_to_string(format!(
            "{}/configs/uvms_nodule.toml",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap();
        let text = replace_once(
            &uvms,
            "[world]\n",
            "[plant]\nengine = \"mujoco\"\n\n[world]\n",
        );
        check(
            "mujoco_uvms",
            &text,
            "engine = \"mujoco\"",
            10,
            "plant.engine",
            "expected Pandas only",
        );
    } else {
        check(
            "mujoco_not_built",
            &text,
            "engine = \"mujoco\"",
            10,
            "plant.engine",
            "expected \"kinematic\": this build has no MuJoCo engine (run tools/mujoco/fetch.sh, then build with --features mujoco)",
        );
    }
}

#[test]
fn an_unknown_engine_or_a_bad_object_mass_is_a_config_error() {
    let text = replace_once(
        &base(),
        "[world]\n",
        "[plant]\nengine = \"bullet\"\n\n[world]\n",
    );
    check(
        "engine",
        &text,
        "engine = \"bullet\"",
        10,
        "plant.engine",
        "unknown variant `bullet`",
    );
    let text = replace_once(
        &base(),
        "[world]\n",
        "[plant]\nobject_mass_kg = -1.0\n\n[world]\n",
    );
    check(
        "mass",
        &text,
        "object_mass_kg",
        18,
        "plant.object_mass_kg",
        "expected a mass > 0 and at most 100 kg, found -1",
    );
}

#[test]
fn a_held_object_moved_without_cooperation_is_refused_unless_the_naive_baseline_asks() {
    let text = replace_once(
        &base(),
        "grasp = true\ncooperative = true",
        "grasp = true\ncooperative = false",
    );
    check(
        "uncooperative_grasp",
        &text,
        "name = \"transport\"",
        8,
        "actions.transport",
        "must be `cooperative = true` (never non-cooperative motion while grasping, unless `mission.naive_baseline = true`)",
    );
    // The naive baseline (docs/PHYSICS.md) asks for it, and runs.
    let naive = replace_once(
        &text,
        "control = \"per_robot\"",
        "control = \"per_robot\"\nnaive_baseline = true",
    );
    let (code, err, _) = sim("naive_baseline", &naive);
    assert_eq!(code, Some(0), "{err}");
}

#[test]
fn more_robots_than_a_payload_holds() {
    let ring = std::fs::read_to_string(crate::common::config("ring16")).unwrap();
    let extra = "[[robots]] # the 17th\nname = \"arm16\"\nmodel = \"panda\"\n\n[goals]";
    let text = replace_once(&ring, "[goals]", extra);
    // The error points at the first robot past the payloads' room.
    check(
        "more_robots",
        &text,
        "# the 17th",
        1,
        "robots",
        "at most 16 robots",
    );
}
