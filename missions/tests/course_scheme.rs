//! The course fidelity options: `[coordination] scheme` and a pose task's `saturation_norm`,
//! their defaults, their config errors, and what they compute.

use nalgebra::{SMatrix, Vector3};
use tandem_missions::tasks::{
    cooperation_projector, object_projector, realizable_projector, saturate_in,
};
use tandem_missions::{Kind, Mission, SaturationNorm, Scheme};

fn text(name: &str) -> String {
    std::fs::read_to_string(tandem_testkit::config(name)).unwrap()
}

fn parse(text: &str) -> Result<Mission, String> {
    Mission::parse(text, "m.toml", &[]).map_err(|e| e.to_string())
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).expect(needle) + 1
}

#[test]
fn the_course_config_runs_the_course_scheme_and_the_others_ours() {
    let course = parse(&text("cooperative_course")).unwrap();
    assert_eq!(course.coordination.scheme, Scheme::Course);
    assert_eq!(course.coordination.constraint_scale, 1.0);
    assert_eq!(course.coordination.stress_gain, 0.0);
    let ours = parse(&text("cooperative")).unwrap();
    assert_eq!(ours.coordination.scheme, Scheme::Tandem);
    for (m, want) in [
        (&course, SaturationNorm::Max),
        (&ours, SaturationNorm::Euclidean),
    ] {
        for t in &m.tasks {
            match t.kind {
                Kind::ToolPose { norm, .. } | Kind::ObjectMotion { norm, .. } => {
                    assert_eq!(norm, want, "{}", t.name)
                }
                _ => {}
            }
        }
    }
}

#[test]
fn an_unknown_scheme_is_a_spanned_error() {
    let t = text("cooperative_course").replacen("scheme = \"course\"", "scheme = \"coarse\"", 1);
    let err = parse(&t).unwrap_err();
    let line = line_of(&t, "scheme = \"coarse\"");
    assert!(
        err.starts_with(&format!("m.toml:{line}:10: coordination.scheme: ")),
        "{err}"
    );
    assert!(
        err.contains("unknown variant `coarse`, expected `tandem` or `course`"),
        "{err}"
    );
}

#[test]
fn the_course_scheme_refuses_a_stress_gain_or_a_constraint_scale() {
    let base = text("cooperative_course");
    for (line, key) in [
        ("stress_gain = 2.0", "coordination.stress_gain"),
        ("constraint_scale = 10.0", "coordination.constraint_scale"),
    ] {
        let t = base.replacen("mu0 = 1e-3\n", &format!("mu0 = 1e-3\n{line}\n"), 1);
        let err = parse(&t).unwrap_err();
        let at = line_of(&t, line);
        let col = line.find('=').unwrap() + 3;
        assert!(
            err.starts_with(&format!("m.toml:{at}:{col}: {key}: ")),
            "{err}"
        );
        assert!(err.contains("the course scheme has no"), "{err}");
    }
    // Their neutral values say what the course runs with: allowed.
    let t = base.replacen(
        "mu0 = 1e-3\n",
        "mu0 = 1e-3\nstress_gain = 0.0\nconstraint_scale = 1.0\n",
        1,
    );
    assert!(parse(&t).is_ok());
    // Ours takes both.
    let t = base.replacen(
        "scheme = \"course\"",
        "scheme = \"tandem\"\nstress_gain = 2.0\nconstraint_scale = 10.0",
        1,
    );
    let m = parse(&t).unwrap();
    assert_eq!(m.coordination.stress_gain, 2.0);
    assert_eq!(m.coordination.constraint_scale, 10.0);
}

#[test]
fn the_course_scheme_is_for_pandas() {
    let t = text("uvms_nodule").replacen(
        "[[robots]]",
        "[coordination]\nscheme = \"course\"\n\n[[robots]]",
        1,
    );
    let err = parse(&t).unwrap_err();
    let line = line_of(&t, "scheme = \"course\"");
    assert!(
        err.starts_with(&format!("m.toml:{line}:10: coordination.scheme: ")),
        "{err}"
    );
    assert!(err.contains("is not a panda"), "{err}");
}

#[test]
fn a_bad_saturation_norm_is_a_spanned_error() {
    let t = text("cooperative_course").replacen(
        "saturation_norm = \"max\"",
        "saturation_norm = \"inf\"",
        1,
    );
    let err = parse(&t).unwrap_err();
    let line = line_of(&t, "saturation_norm = \"inf\"");
    assert!(
        err.starts_with(&format!("m.toml:{line}:19: tasks.saturation_norm: ")),
        "{err}"
    );
    assert!(err.contains("expected `euclidean` or `max`"), "{err}");
}

#[test]
fn max_saturation_bounds_the_largest_entry_and_keeps_the_direction() {
    let v = Vector3::new(0.02, -0.39, 0.03);
    let m = saturate_in(&v, 0.3, SaturationNorm::Max);
    assert!((m.amax() - 0.3).abs() < 1e-16);
    assert!((m / m.norm() - v / v.norm()).norm() < 1e-15);
    // Off the axes the Euclidean bound is the tighter one.
    let e = saturate_in(&v, 0.3, SaturationNorm::Euclidean);
    assert!((e.norm() - 0.3).abs() < 1e-16 && m.norm() > e.norm());
    // Within the bound: untouched, in either norm.
    let small = Vector3::new(0.1, -0.2, 0.15);
    assert_eq!(saturate_in(&small, 0.3, SaturationNorm::Max), small);
    assert_eq!(saturate_in(&small, 0.3, SaturationNorm::Euclidean), small);
}

#[test]
fn the_course_projector_is_j_pinv_j_and_ours_the_realizable_one_of_the_scaled_level() {
    let mission = parse(&text("cooperative")).unwrap();
    // A rank-5 object Jacobian: one twist direction the arm cannot produce, one weak one.
    let mut j = SMatrix::<f64, 6, 7>::zeros();
    for i in 0..5 {
        j[(i, i)] = 1.0;
    }
    j[(4, 4)] = 0.05;
    j[(5, 6)] = 0.0;
    let mut c = mission.coordination;
    c.constraint_scale = 2.0;
    let threshold = 0.01;
    assert_eq!(
        cooperation_projector(&c, &j, threshold),
        realizable_projector(&(j * 2.0), threshold)
    );
    c.scheme = Scheme::Course;
    let h = cooperation_projector(&c, &j, threshold);
    assert_eq!(h, object_projector(&j));
    // J pinv(J): identity on the producible twists (the weak one included), zero off them.
    assert!((h[(4, 4)] - 1.0).abs() < 1e-12 && h[(5, 5)].abs() < 1e-12);
}

mod first_pass_and_lookahead {
    use super::*;
    use nalgebra::SVector;
    use tandem_messages::PlantState;
    use tandem_missions::lookahead::Lookahead;
    use tandem_missions::view::object_pose;
    use tandem_missions::{Outcome, View};
    use tandem_tpik::{Solver, Stack};

    /// A state of `tick` with every robot's joints `dq` off their start.
    fn state(mission: &Mission, tick: u64, dq: f64) -> PlantState {
        let mut s = tandem_testkit::state(tick);
        for (i, r) in mission.robots.iter().enumerate() {
            s.robots[i].q = (r.q0 + SVector::<f64, 7>::repeat(dq)).into();
        }
        s
    }

    #[test]
    fn the_course_first_pass_uses_the_start_tool_jacobian_then_the_previous_ticks() {
        let m = parse(&text("cooperative_course")).unwrap();
        let mut v = View::<7>::new(&m, &[0]);
        v.update(&state(&m, 0, 0.0));
        let start_tool = v.robots[0].tool_jacobian;
        // The grasp tick: update, grasp, update (as the controller does).
        v.update(&state(&m, 675, 0.01));
        let mut o = tandem_messages::ObjectState::default();
        tandem_missions::view::set_object_pose(&mut o, &m.world.object.unwrap().pose);
        v.grasp(&object_pose(&o));
        v.update(&state(&m, 675, 0.01));
        let grasp = v.robots[0].object.unwrap();
        assert_eq!(grasp.first_pass_jacobian, Some(start_tool));
        assert!(v.first_pass);
        // Later ticks: the previous tick's object Jacobian, however often a tick updates.
        for _ in 0..2 {
            v.update(&state(&m, 676, 0.02));
            let o = v.robots[0].object.unwrap();
            assert_eq!(o.first_pass_jacobian, Some(grasp.jacobian));
            assert_ne!(o.jacobian, grasp.jacobian);
        }
        v.begin_second_pass();
        assert!(!v.first_pass);
        // Ours: no such Jacobian.
        let ours = parse(&text("cooperative")).unwrap();
        let mut v = View::<7>::new(&ours, &[0]);
        v.grasp(&m.world.object.unwrap().pose);
        v.update(&state(&ours, 1, 0.0));
        assert_eq!(v.robots[0].object.unwrap().first_pass_jacobian, None);
    }

    #[test]
    fn the_lookahead_reports_reached_in_the_state_the_command_leads_to() {
        let ours = parse(&text("cooperative")).unwrap();
        assert!(Lookahead::<7>::for_mission(&ours, &[0]).is_none());
        let m = parse(&text("cooperative_course")).unwrap();
        let mut look = Lookahead::<7>::for_mission(&m, &[0]).unwrap();
        let tasks: Vec<(usize, tandem_missions::Task)> = m
            .tasks
            .iter()
            .enumerate()
            .filter(|(_, t)| t.robot == 0)
            .map(|(i, t)| (i, t.clone()))
            .collect();
        let mut v = View::<7>::new(&m, &[0]);
        v.update(&state(&m, 10, 0.0));
        let ydot = SVector::<f64, 7>::from_fn(|i, _| 0.1 * (i as f64 + 1.0));
        let mut outcomes = vec![Outcome::default(); tasks.len()];
        look.predict(&v, &ydot, &tasks, &mut outcomes);
        // The same as evaluating every task on the stepped state itself.
        let mut next = state(&m, 11, 0.0);
        next.robots[0].q = (m.robots[0].q0 + ydot * m.dt).into();
        let mut w = View::<7>::new(&m, &[0]);
        w.update(&next);
        let mut stack: Stack<nalgebra::Const<7>> = Solver::with_params(m.solver);
        for ((_, t), o) in tasks.iter().zip(&outcomes) {
            assert_eq!(
                o.reached,
                t.apply(&w, 0.0, &mut stack).reached,
                "{}",
                t.name
            );
        }
        assert!(outcomes.iter().any(|o| o.reached) && outcomes.iter().any(|o| !o.reached));
    }
}
