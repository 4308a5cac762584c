//! Every task's Jacobian against finite differences of the quantity it controls.
//!
//! A recording solver captures the level each task builds; the state is then moved along a
//! random control vector for a short time and the quantity's change compared with `J ydot`.

use nalgebra::{DMatrix, DVector, Isometry3, SMatrix, SVector, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use tandem_messages::PlantState;
use tandem_missions::tasks::heading_jacobian;
use tandem_missions::{Mission, View};
use tandem_robots::frames::{log_rotation, reduced_versor_lemma};
use tandem_robots::uvms::{integrate_vehicle, VehiclePose};
use tandem_tpik::{Solver, SolverParams};

/// Records every level instead of solving.
#[derive(Default)]
struct Recorder<const N: usize> {
    levels: Vec<(DVector<f64>, DMatrix<f64>, DVector<f64>)>,
}

impl<const N: usize> Solver<N> for Recorder<N> {
    fn with_params(_: SolverParams) -> Self {
        Self { levels: Vec::new() }
    }
    fn reset(&mut self) {
        self.levels.clear();
    }
    fn level<const R: usize>(
        &mut self,
        a: &SVector<f64, R>,
        j: &SMatrix<f64, R, N>,
        x: &SVector<f64, R>,
    ) -> bool {
        self.levels.push((
            DVector::from_column_slice(a.as_slice()),
            DMatrix::from_column_slice(R, N, j.as_slice()),
            DVector::from_column_slice(x.as_slice()),
        ));
        true
    }
    fn finish(&mut self) -> SVector<f64, N> {
        SVector::zeros()
    }
}

const UVMS: &str = r#"
[mission]
name = "t"
control = "central"
dt = 0.01
max_time_s = 1.0
[world]
seabed_z = -40.0
nodule = [12.2, 37.4, -39.9]
[[robots]]
name = "r"
model = "uvms"
vehicle0 = [10.0, 38.0, -38.0, 0.05, -0.1, 0.4]
[goals]
g = { xyz = [10.5, 37.5, -38.0], rpy = [0.0, 0.0, 0.5] }
[[tasks]]
name = "toward_nodule"
kind = "heading"
toward = "nodule"
[[tasks]]
name = "along_yaw"
kind = "heading"
yaw = 1.2
[[tasks]]
name = "distance"
kind = "distance_to_nodule"
target = 0.5
[[tasks]]
name = "attitude"
kind = "horizontal_attitude"
[[tasks]]
name = "altitude"
kind = "altitude"
target = 0.5
[[tasks]]
name = "position"
kind = "vehicle_position"
goal = "g"
[[tasks]]
name = "orientation"
kind = "vehicle_orientation"
goal = "g"
[[actions]]
name = "a"
tasks = ["toward_nodule", "along_yaw", "distance", "attitude", "altitude", "position", "orientation"]
"#;

fn uvms_state(q: &SVector<f64, 7>, v: &VehiclePose, seabed: f64) -> PlantState {
    let mut s = PlantState {
        robot_count: 1,
        ..PlantState::default()
    };
    s.robots[0].q = (*q).into();
    s.robots[0].vehicle = v.eta();
    s.robots[0].has_vehicle = 1;
    s.robots[0].altitude = v.position.z - seabed;
    s
}

/// The J of task `t` at the state.
fn jacobian_of(m: &Mission, view: &View<13>, t: usize) -> DMatrix<f64> {
    let mut rec = Recorder::<13>::default();
    m.tasks[t].apply(view, 1.0, &mut rec);
    rec.levels.pop().expect("task applied a level").1
}

#[test]
fn uvms_task_jacobians_match_finite_differences() {
    let m = Mission::parse(UVMS, "uvms.toml", &[]).unwrap();
    let seabed = m.world.seabed_z;
    let nodule = m.world.nodule.unwrap();
    let mut rng = StdRng::seed_from_u64(7);
    let h = 1e-7;
    for _ in 0..20 {
        let q = SVector::<f64, 7>::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let v = VehiclePose::from_eta([
            rng.random_range(9.0..11.0),
            rng.random_range(37.0..39.0),
            rng.random_range(-39.0..-37.0),
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
            rng.random_range(-3.0..3.0),
        ]);
        let ydot = SVector::<f64, 13>::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let mut view = View::<13>::new(&m, &[0]);
        view.update(&uvms_state(&q, &v, seabed));
        let q2 = q + ydot.fixed_rows::<7>(0) * h;
        let v_body = Vector3::new(ydot[7], ydot[8], ydot[9]);
        let w_body = Vector3::new(ydot[10], ydot[11], ydot[12]);
        let v2 = integrate_vehicle(&v, &v_body, &w_body, h);
        let mut view2 = View::<13>::new(&m, &[0]);
        view2.update(&uvms_state(&q2, &v2, seabed));
        let (a, b) = (
            view.robots[0].vehicle.unwrap(),
            view2.robots[0].vehicle.unwrap(),
        );
        let y = DVector::from_column_slice(ydot.as_slice());
        let close = |name: &str, fd: DVector<f64>, j: DVector<f64>| {
            let e = (&fd - &j).amax();
            assert!(e < 1e-5 * (1.0 + j.amax()), "{name}: fd {fd} vs J ydot {j}");
        };

        // Heading toward the nodule and along a yaw.
        for (t, target) in [
            (0, tandem_missions::tasks::HeadingTarget::Point(nodule)),
            (1, tandem_missions::tasks::HeadingTarget::Yaw(1.2)),
        ] {
            let (rho_a, _) = heading_jacobian::<13>(&a, 0, &target);
            let (rho_b, _) = heading_jacobian::<13>(&b, 0, &target);
            let jv = jacobian_of(&m, &view, t) * &y;
            close(
                &m.tasks[t].name,
                DVector::from_column_slice(((rho_b - rho_a) / h).as_slice()),
                jv,
            );
        }
        // Horizontal distance from the arm base to the nodule.
        let d1 = |x: &tandem_missions::view::VehicleView| {
            let d = nodule - x.arm_base;
            Vector3::new(d.x, d.y, 0.0)
        };
        close(
            "distance",
            DVector::from_column_slice(((d1(&b) - d1(&a)) / h).as_slice()),
            jacobian_of(&m, &view, 2) * &y,
        );
        // Angle between vehicle z and world z.
        let theta = |x: &tandem_missions::view::VehicleView| {
            reduced_versor_lemma(&Vector3::z(), &x.rotation.column(2).into_owned()).norm()
        };
        close(
            "attitude",
            DVector::from_element(1, (theta(&b) - theta(&a)) / h),
            jacobian_of(&m, &view, 3) * &y,
        );
        close(
            "altitude",
            DVector::from_element(1, (b.altitude - a.altitude) / h),
            jacobian_of(&m, &view, 4) * &y,
        );
        close(
            "position",
            DVector::from_column_slice(((b.pose.position - a.pose.position) / h).as_slice()),
            jacobian_of(&m, &view, 5) * &y,
        );
        let rot = nalgebra::Rotation3::from_matrix_unchecked(b.rotation * a.rotation.transpose());
        close(
            "orientation",
            DVector::from_column_slice((log_rotation(&rot) / h).as_slice()),
            jacobian_of(&m, &view, 6) * &y,
        );
    }
}

const PANDAS: &str = r#"
[mission]
name = "t"
control = "central"
dt = 0.01
max_time_s = 1.0
[world.object]
centre = [0.5, 0.0, 0.3]
length = 0.06
[[robots]]
name = "left"
model = "panda"
[[robots]]
name = "right"
model = "panda"
base = { xyz = [1.06, -0.01, 0.0], rpy = [0.0, 0.0, 3.141592653589793] }
[goals]
g = { xyz = [0.6, 0.4, 0.48] }
[[tasks]]
name = "object"
kind = "object_motion"
robot = "left"
goal = "g"
[[tasks]]
name = "rigid"
kind = "rigid_grasp"
robots = ["left", "right"]
[[tasks]]
name = "altitude"
kind = "min_altitude"
robot = "right"
min = 0.15
[[actions]]
name = "a"
tasks = ["object", "rigid", "altitude"]
grasp = true
"#;

#[test]
fn object_and_rigid_grasp_jacobians_match_finite_differences() {
    let m = Mission::parse(PANDAS, "pandas.toml", &[]).unwrap();
    let mut rng = StdRng::seed_from_u64(8);
    let h = 1e-7;
    for _ in 0..20 {
        let mut s = PlantState {
            robot_count: 2,
            ..PlantState::default()
        };
        for r in 0..2 {
            let q0 = SVector::<f64, 7>::from(tandem_robots::PANDA_START_Q);
            s.robots[r].q =
                (q0 + SVector::<f64, 7>::from_fn(|_, _| rng.random_range(-0.3..0.3))).into();
        }
        let object: Isometry3<f64> = m.world.object.unwrap().pose;
        let mut view = View::<14>::new(&m, &[0, 1]);
        view.update(&s);
        view.grasp(&object);
        // Move the joints away from the grasp configuration so that the implied poses differ.
        for r in 0..2 {
            for j in 0..7 {
                s.robots[r].q[j] += rng.random_range(-0.05..0.05);
            }
        }
        view.update(&s);
        let ydot = SVector::<f64, 14>::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let mut s2 = s;
        for r in 0..2 {
            for j in 0..7 {
                s2.robots[r].q[j] += ydot[7 * r + j] * h;
            }
        }
        let mut view2 = view.clone();
        view2.update(&s2);
        let y = DVector::from_column_slice(ydot.as_slice());
        let twist = |a: &Isometry3<f64>, b: &Isometry3<f64>| {
            let w = log_rotation(&(b.rotation * a.rotation.inverse()).to_rotation_matrix()) / h;
            let v = (b.translation.vector - a.translation.vector) / h;
            DVector::from_column_slice(&[w.x, w.y, w.z, v.x, v.y, v.z])
        };
        let mut rec = Recorder::<14>::default();
        for t in &m.tasks {
            t.apply(&view, 1.0, &mut rec);
        }
        let (oa, ob) = (
            view.robots[0].object.unwrap(),
            view.robots[1].object.unwrap(),
        );
        let (oa2, ob2) = (
            view2.robots[0].object.unwrap(),
            view2.robots[1].object.unwrap(),
        );
        let fd_a = twist(&oa.pose, &oa2.pose);
        let fd_b = twist(&ob.pose, &ob2.pose);
        let e = (&fd_a - &rec.levels[0].1 * &y).amax();
        assert!(e < 1e-5, "object Jacobian off by {e}");
        // The rigid-grasp rows: J_o,left ydot - J_o,right ydot.
        let e = (&fd_a - &fd_b - &rec.levels[1].1 * &y).amax();
        assert!(e < 1e-5, "rigid-grasp Jacobian off by {e}");
        // Tool altitude of the right arm: the z row of its tool Jacobian.
        let z = |v: &View<14>| v.robots[1].tool.translation.vector.z;
        let e = ((z(&view2) - z(&view)) / h - (&rec.levels[2].1 * &y)[0]).abs();
        assert!(e < 1e-5, "altitude Jacobian off by {e}");
    }
}
