//! A task's evaluation: its kind's level applied to the solver, and its outcome.

use nalgebra::SMatrix;
use tandem_robots::frames::cartesian_error;
use tandem_tpik::Solver;

use crate::model::{Kind, PosePart, RobotModel, Task};
use crate::tasks::arm::{joint_limits, manipulability_task, min_altitude, stop_level};
use crate::tasks::cooperation::rigid_grasp;
use crate::tasks::level::{level, Outcome, Twist};
use crate::tasks::pose::{pose_reference, pose_task};
use crate::tasks::vehicle::{
    altitude, distance_to_nodule, heading, horizontal_attitude, vehicle_pose,
};
use crate::view::View;

impl Task {
    /// Evaluates the task and applies it to `stack` with its activation times `factor`
    /// (the action-transition factor). With `factor == 0` nothing is applied, but the
    /// outcome is still reported.
    pub fn apply<const N: usize>(
        &self,
        view: &View<N>,
        factor: f64,
        stack: &mut impl Solver<N>,
    ) -> Outcome {
        let rv = view.robot(self.robot);
        let off = rv.offset;
        match &self.kind {
            Kind::JointLimits {
                buffer,
                gain,
                saturation,
            } => joint_limits(stack, factor, rv, *buffer, *gain, *saturation),
            Kind::ToolPose {
                goal,
                part,
                gain,
                saturation,
                norm,
                tolerance,
            } => pose_task(
                stack,
                factor,
                &rv.tool,
                &rv.tool_jacobian,
                goal,
                *part,
                (*gain, *saturation, *norm),
                tolerance,
            ),
            Kind::ObjectMotion {
                goal,
                gain,
                saturation,
                norm,
                tolerance,
            } => match &rv.object {
                Some(o) => {
                    // The course scheme's first pass: its cached Jacobian (see CourseJacobian).
                    let jacobian = match (&o.first_pass_jacobian, view.first_pass) {
                        (Some(j), true) => j,
                        _ => &o.jacobian,
                    };
                    let mut out = pose_task(
                        stack,
                        factor,
                        &o.pose,
                        jacobian,
                        goal,
                        PosePart::Both,
                        (*gain, *saturation, *norm),
                        tolerance,
                    );
                    let (ang, lin) = cartesian_error(&o.pose, goal);
                    out.reference = Some(pose_reference(&ang, &lin, *gain, *saturation, *norm));
                    out
                }
                None => Outcome::default(),
            },
            Kind::MinAltitude { .. } => min_altitude(stack, factor, view, rv, &self.kind),
            Kind::HorizontalAttitude {
                activation,
                gain,
                saturation,
            } => horizontal_attitude(stack, factor, rv, activation, *gain, *saturation),
            Kind::Heading { .. } => heading(stack, factor, rv, &self.kind),
            Kind::DistanceToNodule { .. } => distance_to_nodule(stack, factor, rv, &self.kind),
            Kind::Altitude {
                target,
                gain,
                saturation,
                tolerance,
            } => altitude(stack, factor, rv, *target, *gain, *saturation, *tolerance),
            Kind::VehiclePose { .. } => vehicle_pose(stack, factor, rv, &self.kind),
            Kind::VehicleNullVelocity => {
                let mut j = SMatrix::<f64, 6, N>::zeros();
                j.fixed_view_mut::<6, 6>(0, off + 7).fill_with_identity();
                let act = level(stack, factor, Twist::repeat(1.0), &j, &Twist::zeros());
                Outcome {
                    activation: act,
                    reached: true,
                    ..Outcome::default()
                }
            }
            Kind::Manipulability { min, band, gain } => {
                manipulability_task(stack, factor, rv, *min, *band, *gain)
            }
            Kind::RigidGrasp { .. } => rigid_grasp(stack, factor, view, rv, &self.kind),
            Kind::Stop => {
                let act = match rv.model {
                    RobotModel::Panda(_) => stop_level::<7, N>(stack, factor, off),
                    RobotModel::Uvms(_) => stop_level::<13, N>(stack, factor, off),
                };
                Outcome {
                    activation: act,
                    reached: true,
                    ..Outcome::default()
                }
            }
        }
    }
}
