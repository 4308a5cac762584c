//! The course variant against the course code itself: `configs/cooperative_course.toml`
//! run in process, both arms' joints compared tick by tick with the golden trajectory the
//! course's Octave code produced (tests/data/golden/, with its provenance in the README).

use tandem::sim::Simulation;
use tandem_missions::Mission;

use crate::common::config;

/// One golden row: the course's mission phase (1 go to grasp, 2 transport, 3 stop) at tick
/// `k` and both arms' joints in the state that tick observes.
struct Row {
    phase: u32,
    q: [f64; 14],
}

fn golden() -> Vec<Row> {
    let path = format!(
        "{}/tests/data/golden/cooperative_course.csv",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    text.lines()
        .skip(1)
        .enumerate()
        .map(|(k, line)| {
            let v: Vec<&str> = line.split(',').collect();
            assert_eq!(v.len(), 16, "row {k}");
            assert_eq!(
                v[0].parse::<usize>().unwrap(),
                k,
                "rows are ticks 0, 1, ..."
            );
            let mut q = [0.0; 14];
            for (qi, s) in q.iter_mut().zip(&v[2..]) {
                *qi = s.parse().unwrap();
            }
            Row {
                phase: v[1].parse().unwrap(),
                q,
            }
        })
        .collect()
}

/// Our run: per tick, the action (0-based) and both arms' joints.
fn ours() -> Vec<(u32, [f64; 14])> {
    let mission = Mission::load(config("cooperative_course"), &[]).unwrap();
    let mut out = Vec::new();
    let run = Simulation::new(mission).unwrap().run(|t| {
        let mut q = [0.0; 14];
        q[..7].copy_from_slice(&t.state.robots[0].q);
        q[7..].copy_from_slice(&t.state.robots[1].q);
        out.push((t.phase.action, q));
    });
    run.expect("the run");
    out
}

fn first_tick<T>(rows: &[T], pred: impl Fn(&T) -> bool) -> usize {
    rows.iter().position(pred).expect("the phase starts")
}

fn max_diff(ours: &[(u32, [f64; 14])], golden: &[Row], ticks: std::ops::Range<usize>) -> f64 {
    ticks
        .map(|k| {
            ours[k]
                .1
                .iter()
                .zip(&golden[k].q)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

#[test]
fn the_course_variant_follows_the_course_code_tick_by_tick() {
    let golden = golden();
    let ours = ours();
    let course_grasp = first_tick(&golden, |r| r.phase == 2);
    let course_end = first_tick(&golden, |r| r.phase == 3);
    let our_grasp = first_tick(&ours, |o| o.0 == 1);
    let our_end = first_tick(&ours, |o| o.0 == 2);
    assert_eq!((course_grasp, course_end), (675, 1444), "the golden data");

    // Both switches on the course's ticks: 3.375 s and 7.22 s (see the course scheme's
    // phase timing, tandem_missions::lookahead).
    assert_eq!((our_grasp, our_end), (course_grasp, course_end));

    // Go to grasp and the whole transport, up to the state in which the course decides
    // that the object is there: the same arithmetic, to round-off (measured 2.2e-15 rad in
    // go to grasp, 6.4e-15 rad in transport).
    let go_to = max_diff(&ours, &golden, 0..course_grasp + 1);
    let transport = max_diff(&ours, &golden, course_grasp + 1..course_end + 1);
    assert!(go_to < 1e-12, "go to grasp: {go_to:e} rad");
    assert!(transport < 1e-12, "transport: {transport:e} rad");
    eprintln!(
        "golden: go to grasp {go_to:.3e} rad, transport {transport:.3e} rad; grasp tick {our_grasp} \
         (course {course_grasp}), transport end {our_end} (course {course_end})"
    );
}
