//! More than two hosts: one host per arm of the ring missions (configs/ring*.toml), every
//! host in its own mount namespace as in `xhost`, all connecting to the plant's host.

use std::path::{Path, PathBuf};
use std::process::Child;

use tandem_messages::Role;
use tandem_runfiles::{HostSummary, LaunchSummary};

use crate::common::{assert_same_as_sim, held_per_arm, output_within, realtime_slot};
use crate::link::{Cut, Link};
use crate::xhost::{host_of, needs_unshare, HANG};

/// The first port of test `slot`'s deployment (each takes five).
fn first_port(slot: u16) -> u16 {
    56_000 + (std::process::id() % 500) as u16 * 16 + slot * 5
}

/// A deployment of the ring mission of `arms` arms on `hosts` hosts: `base` runs the plant,
/// the coordinator and the logger, and arm0's controller unless every arm has a host of
/// its own (`hosts` = `arms` + 1); each other host `host<i>` one arm or more, in turn.
fn deployment(dir: &Path, slot: u16, arms: usize, hosts: usize) -> PathBuf {
    let port = first_port(slot);
    let own = hosts > arms;
    let mut text = format!("[deploy]\nname = \"hosts{}_{slot}\"\n", std::process::id());
    let mut on: Vec<Vec<String>> = vec![vec![]; hosts];
    on[0] = ["plant", "coordinator", "logger"]
        .map(String::from)
        .to_vec();
    for a in 0..arms {
        let h = if own { a + 1 } else { a % hosts };
        on[h].push(format!("controller.arm{a}"));
    }
    for (i, processes) in on.iter().enumerate() {
        let name = if i == 0 {
            "base".into()
        } else {
            format!("host{i}")
        };
        let quoted: Vec<String> = processes.iter().map(|p| format!("\"{p}\"")).collect();
        text += &format!(
            "\n[[hosts]]\nname = \"{name}\"\nprocesses = [{}]\nlisten = [\"tcp/127.0.0.1:{}\"]\n",
            quoted.join(", "),
            port + i as u16
        );
        if i > 0 {
            text += &format!("connect = [\"tcp/127.0.0.1:{port}\"]\n");
        }
    }
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join("deploy.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// Every host of a run of `ring<arms>` (`base_extra` for the plant's host, `arm_extra`
/// for the last one), to their ends; checks that each succeeded and heard the plant's end.
/// Real time at 500 Hz, unrecorded: three hosts' runs (see the known problem in
/// docs/DEPLOY.md for why not 1 kHz on this machine).
const AT_500_HZ: &[&str] = &[
    "--mode",
    "realtime",
    "--no-record",
    "--set",
    "mission.rate_hz=500",
];

fn run_on_hosts(
    (name, slot): (&str, u16),
    (arms, hosts): (usize, usize),
    both: &[&str],
    extra: (&[&str], &[&str]),
) -> (PathBuf, LaunchSummary) {
    let dir = crate::common::run_dir("hosts", name);
    let deploy = deployment(&dir, slot, arms, hosts);
    let s = ends_on_hosts(&dir, &deploy, (arms, hosts), both, extra);
    (dir, s)
}

/// [`run_on_hosts`] of the deployment file `deploy`.
fn ends_on_hosts(
    dir: &Path,
    deploy: &Path,
    (arms, hosts): (usize, usize),
    both: &[&str],
    (base_extra, last_extra): (&[&str], &[&str]),
) -> LaunchSummary {
    let config = format!("ring{arms}");
    let others: Vec<_> = (1..hosts)
        .map(|i| {
            let mut extra: Vec<&str> = both.to_vec();
            if i == hosts - 1 {
                extra.extend(last_extra);
            }
            (
                i,
                host_of(&config, &format!("host{i}"), deploy, dir, &extra),
            )
        })
        .collect();
    let extra: Vec<&str> = both.iter().chain(base_extra).copied().collect();
    let base = output_within(host_of(&config, "base", deploy, dir, &extra), HANG, "base");
    assert!(base.status.success(), "base failed:\n{}", text(&base));
    for (i, child) in others {
        let out = output_within(child, HANG, "an arm's host");
        assert!(out.status.success(), "host{i} failed:\n{}", text(&out));
        let host = HostSummary::read(&dir.join(format!("host{i}"))).unwrap();
        assert!(host.plant_finished, "the plant's end reached host{i}");
    }
    LaunchSummary::read(&dir.join("base")).unwrap()
}

/// Has host `name` of `deploy` connect to the plant's host through a new [`Link`].
fn through_a_link(deploy: &Path, name: &str, slot: u16) -> Link {
    let port = first_port(slot);
    let link = Link::to(([127, 0, 0, 1], port).into());
    let text = std::fs::read_to_string(deploy).unwrap();
    let head = format!("[[hosts]]\nname = \"{name}\"\n");
    let at = text.find(&head).expect("the host in the deployment");
    let direct = format!("connect = [\"tcp/127.0.0.1:{port}\"]");
    let through = format!("connect = [\"tcp/127.0.0.1:{}\"]", link.port());
    let (before, after) = text.split_at(at);
    let after = after.replacen(&direct, &through, 1);
    assert!(after.contains(&through), "{text}");
    std::fs::write(deploy, before.to_string() + &after).unwrap();
    link
}

#[test]
fn lockstep_across_three_and_five_hosts_equals_tandem_sim() {
    needs_unshare!();
    let _rt = realtime_slot();
    // Three arms on three hosts (base has one); four arms on five (base has none).
    for (slot, arms, hosts) in [(0, 3, 3), (1, 4, 5)] {
        let name = format!("lockstep{hosts}");
        let (dir, s) = run_on_hosts((&name, slot), (arms, hosts), &[], (&[], &[]));
        assert_same_as_sim(&format!("ring{arms}"), &s);
        let base_bridge = s.bridge.expect("the base bridge's report");
        let streams: Vec<&str> = base_bridge
            .streams
            .iter()
            .map(|h| h.stream.as_str())
            .collect();
        for a in usize::from(hosts == arms)..arms {
            assert!(
                streams.contains(&format!("command.arm{a}").as_str()),
                "{streams:?}"
            );
        }
        assert!(dir
            .join(format!("host{}", hosts - 1))
            .join("host.json")
            .exists());
    }
}

#[test]
fn realtime_across_three_hosts_completes_with_the_grasp_stress_under_a_tenth_of_a_mm() {
    needs_unshare!();
    let _rt = realtime_slot();
    // At 500 Hz: at 1 kHz a request's round trip through two bridges on two shared cores
    // can outlast the period, and then every arm is held (docs/DEPLOY.md, known problem).
    let both = AT_500_HZ;
    // Three stacks, three bridges and three supervisors share the two cores with whatever
    // other test runs beside: a run starved of its cores holds its arms and may stress the
    // grasp more. Launched again, at most three times; each must complete.
    for attempt in 0.. {
        let (_, s) = run_on_hosts(("realtime3", 2), (3, 3), both, (&[], &[]));
        assert!(s.summary.completed);
        let stress = s.summary.grasp_stress.expect("an object").max_position_m;
        let rt = s.timing.realtime.as_ref().expect("real-time timing");
        let arms: Vec<(&str, f64, u64)> = (rt.latency_us.iter())
            .map(|r| (r.robot.as_str(), r.latency.p99, r.held_ticks))
            .collect();
        eprintln!("launch {attempt}: grasp stress {stress} m; per arm (p99 state-to-command us, held ticks) {arms:?}");
        let names: Vec<&str> = arms.iter().map(|(r, _, _)| *r).collect();
        assert_eq!(
            names,
            ["arm0", "arm1", "arm2"],
            "each arm's latency, two across"
        );
        if stress <= 1e-4 {
            return;
        }
        assert!(attempt < 2, "grasp stress {stress} m in three launches");
    }
}

#[test]
fn a_killed_bridge_on_an_arm_host_holds_every_arm_and_the_mission_completes() {
    needs_unshare!();
    let _rt = realtime_slot();
    // While the object is lifted (3.2 s to 5.7 s): arm2's commands stop reaching the plant,
    // which must hold the other two arms with it until arm2's bridge is back. At 500 Hz,
    // as the test above.
    let kill = ["--inject", "kill:bridge@4.0"];
    let (dir, s) = run_on_hosts(("kill3", 2), (3, 3), AT_500_HZ, (&[], &kill));
    assert!(s.summary.completed);
    let host = HostSummary::read(&dir.join("host2")).unwrap();
    let bridge = host
        .processes
        .iter()
        .find(|p| p.name == Role::Bridge)
        .unwrap();
    assert_eq!(bridge.restarts, 1, "{:?}", host.processes);
    let f = host.faults.first().expect("the injected fault's report");
    assert!(f.restart_ms.is_some(), "the bridge came back: {f:?}");
    let held = held_per_arm(&s);
    let stress = s.summary.grasp_stress.expect("an object").max_position_m;
    eprintln!("held {held:?}, grasp stress {stress} m, fault {f:?}");
    // Every arm held through the bridge's absence (tens of ticks at least), together.
    let least = held.iter().map(|(_, t)| *t).min().unwrap();
    let most = held.iter().map(|(_, t)| *t).max().unwrap();
    assert!(least >= 20, "{held:?}");
    assert_eq!(
        least, most,
        "the arms were held on the same ticks: {held:?}"
    );
    assert!(
        stress <= 1e-3,
        "grasp stress {stress} m after a bridge kill"
    );
}

/// ring3 in real time on three hosts with `--set set`, started: the two arm hosts, then
/// base (neither waited for).
fn ring3_started(name: &str, slot: u16, set: &str) -> (PathBuf, Vec<Child>, Child) {
    let both = ["--mode", "realtime", "--no-record", "--set", set];
    let dir = crate::common::run_dir("hosts", name);
    let deploy = deployment(&dir, slot, 3, 3);
    let others = (1..3)
        .map(|i| host_of("ring3", &format!("host{i}"), &deploy, &dir, &both))
        .collect();
    let base = host_of("ring3", "base", &deploy, &dir, &both);
    (dir, others, base)
}

#[test]
fn an_unfinished_realtime_run_ends_on_every_host() {
    needs_unshare!();
    let _rt = realtime_slot();
    // Stopped at 2 s, before the grasp: the plant's state at its stop is one tick past
    // the mission's last, and its end must still reach every host.
    let (dir, others, base) = ring3_started("unfinished", 3, "mission.max_time_s=2");
    let base = output_within(base, HANG, "base");
    assert_eq!(base.status.code(), Some(1), "{}", text(&base));
    let s = LaunchSummary::read(&dir.join("base")).unwrap();
    assert!(!s.summary.completed && s.summary.ticks > 0);
    for (i, child) in others.into_iter().enumerate() {
        let out = output_within(child, HANG, "an arm's host");
        let name = format!("host{}", i + 1);
        assert!(out.status.success(), "{name} failed:\n{}", text(&out));
        let host = HostSummary::read(&dir.join(&name)).unwrap();
        assert!(host.plant_finished, "the plant's end reached {name}");
        let bridge = host.bridge.expect("the bridge's report");
        assert_eq!(
            bridge.misfits_dropped, 0,
            "{name} dropped the run's last messages"
        );
    }
}

#[test]
fn a_plant_host_that_vanishes_ends_every_other_host() {
    needs_unshare!();
    let _rt = realtime_slot();
    let (dir, others, mut base) = ring3_started("vanished", 4, "faults.plant_host_timeout_s=2");
    // The plant is the last process to start; its states cross from then on.
    let plant = dir.join("base").join("plant.log");
    for _ in 0..1_200 {
        if plant.exists() || base.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    assert!(plant.exists(), "the plant of base never started");
    std::thread::sleep(std::time::Duration::from_secs(3));
    // Every process of base at once, with no orderly stop: as a host losing its power.
    vanish(base.id());
    base.wait().unwrap();
    for (i, child) in others.into_iter().enumerate() {
        let out = output_within(child, HANG, "an arm's host");
        let name = format!("host{}", i + 1);
        let said = text(&out);
        assert_eq!(out.status.code(), Some(1), "{name}:\n{said}");
        assert!(said.contains("host base is gone"), "{name}:\n{said}");
        let host = HostSummary::read(&dir.join(&name)).unwrap();
        assert!(!host.plant_finished, "{name} heard an end");
    }
}

fn text(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// SIGSTOP to `root` and every process under it, then SIGKILL: none of them acts on the
/// others' deaths (no supervisor's ordered stop, no last message).
fn vanish(root: u32) {
    let mut all = vec![root];
    // Stopped processes start no more children: a second sweep finds the late ones.
    for _ in 0..2 {
        for &pid in &all {
            // SAFETY: kill(2) has no memory effects; the pids are this test's processes.
            unsafe { libc::kill(pid as libc::pid_t, libc::SIGSTOP) };
        }
        let parents = parents();
        let mut i = 0;
        while i < all.len() {
            let parent = all[i];
            for &(child, _) in parents.iter().filter(|(_, p)| *p == parent) {
                if !all.contains(&child) {
                    all.push(child);
                }
            }
            i += 1;
        }
    }
    for &pid in &all {
        // SAFETY: as above.
        unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) };
    }
}

/// (pid, parent pid) of every process.
fn parents() -> Vec<(u32, u32)> {
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    dir.filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter_map(|pid| {
            let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
            // "pid (comm) S ppid ...": the fields after the last parenthesis.
            let ppid = stat
                .rsplit_once(')')?
                .1
                .split_whitespace()
                .nth(1)?
                .parse()
                .ok()?;
            Some((pid, ppid))
        })
        .collect()
}

/// Bytes down the link of one arm's host per real-time tick of ring3 (the states, phases
/// and cooperative velocities from base): 1,282-1,346 measured by the test below, which
/// checks that it stays near (its cut's point in the mission follows from it).
const DOWN_PER_TICK: f64 = 1_350.0;

#[test]
fn realtime_across_three_hosts_with_an_arm_host_cut_off_holds_every_arm_and_completes() {
    needs_unshare!();
    let _rt = realtime_slot();
    let dir = crate::common::run_dir("hosts", "blackhole3");
    let deploy = deployment(&dir, 5, 3, 3);
    let link = through_a_link(&deploy, "host2", 5);
    // While the object is lifted (3.2 s to 5.7 s of mission time, 500 ticks a second), for
    // a second: arm2's commands and its states stop; the plant must hold all three arms
    // until the link is whole again.
    link.cut_after(
        (4.0 * 500.0 * DOWN_PER_TICK) as u64,
        Cut::Blackhole,
        std::time::Duration::from_secs(1),
    );
    // At 500 Hz: at 1 kHz three hosts on two cores at times fall into holding for
    // seconds with no cut at all (docs/DEPLOY.md); this test is about the cut.
    let s = ends_on_hosts(&dir, &deploy, (3, 3), AT_500_HZ, (&[], &[]));
    let report = link.report();
    let per_tick = report.down as f64 / s.summary.ticks as f64;
    let held = held_per_arm(&s);
    let stress = s.summary.grasp_stress.expect("an object").max_position_m;
    eprintln!("{per_tick:.0} B down per tick; held {held:?}; grasp stress {stress} m; {report:?}");
    assert!(
        report.cut_at.is_some(),
        "the link was never cut: {report:?}"
    );
    assert!(
        (0.7..1.4).contains(&(per_tick / DOWN_PER_TICK)),
        "{per_tick:.0} B per tick, DOWN_PER_TICK is {DOWN_PER_TICK}"
    );
    assert!(s.summary.completed);
    assert!(stress <= 1e-3, "grasp stress {stress} m after a cut link");
    // Held together (the plant has no tick of all three arms' commands while arm2's
    // cannot cross), through the cut at least.
    let cut_ticks = report.cut_for.unwrap().as_millis() as u64 / 2;
    let least = held.iter().map(|(_, t)| *t).min().unwrap();
    assert!(
        least >= cut_ticks / 2,
        "held {held:?} through a cut of {cut_ticks} ticks"
    );
    assert!(
        held.iter().all(|(_, t)| *t == least),
        "held on different ticks: {held:?}"
    );
}
