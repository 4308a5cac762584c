//! `tandem kin`: forward kinematics and geometric Jacobian of one arm frame.

use std::process::ExitCode;

use anyhow::Result;
use nalgebra::{Isometry3, SVector};
use serde_json::json;
use tandem_robots::panda::{Panda, PandaFrame};
use tandem_robots::robust::RobustArm;
use tandem_robots::Jacobian;

use super::InputError;

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Robot {
    /// Franka Emika Panda (modified DH).
    Panda,
    /// Robust 7-DOF underwater arm (product of exponentials).
    Robust,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Frame {
    Link7,
    Flange,
    Tool,
}

#[derive(clap::Args)]
pub struct Args {
    /// Arm model.
    pub robot: Robot,
    /// Seven joint positions in rad, comma-separated.
    #[arg(long, value_delimiter = ',', num_args = 1.., allow_negative_numbers = true)]
    pub q: Vec<f64>,
    /// Frame of the Panda (the Robust arm's tool is its end-effector).
    #[arg(long, value_enum, default_value = "tool")]
    pub frame: Frame,
    /// Print JSON with keys position, rotation, jacobian_linear, jacobian_angular.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> Result<ExitCode> {
    if args.q.len() != 7 {
        return Err(InputError(format!(
            "--q: expected 7 joint positions, got {}",
            args.q.len()
        ))
        .into());
    }
    if let Some(i) = args.q.iter().position(|v| !v.is_finite()) {
        return Err(InputError(format!("--q: joint {} is not a finite number", i + 1)).into());
    }
    let q = SVector::<f64, 7>::from_column_slice(&args.q);
    let (pose, jac) = match args.robot {
        Robot::Panda => {
            let frame = match args.frame {
                Frame::Link7 => PandaFrame::Link7,
                Frame::Flange => PandaFrame::Flange,
                Frame::Tool => PandaFrame::Tool,
            };
            Panda::default().jacobian_in_base(&q, frame)
        }
        Robot::Robust => {
            if !matches!(args.frame, Frame::Tool) {
                return Err(InputError(
                    "--frame: the Robust arm has only its tool (end-effector) frame".into(),
                )
                .into());
            }
            RobustArm::default().jacobian(&q)
        }
    };
    if args.json {
        super::print_stdout(&serde_json::to_string_pretty(&to_json(&pose, &jac))?)?;
    } else {
        super::print_stdout(to_table(&pose, &jac).trim_end())?;
    }
    Ok(ExitCode::SUCCESS)
}

fn rows<const R: usize>(jac: &Jacobian<7>, offset: usize) -> Vec<Vec<f64>> {
    (offset..offset + R)
        .map(|r| jac.row(r).iter().copied().collect())
        .collect()
}

fn to_json(pose: &Isometry3<f64>, jac: &Jacobian<7>) -> serde_json::Value {
    let r = pose.rotation.to_rotation_matrix();
    let rotation: Vec<Vec<f64>> = (0..3)
        .map(|i| (0..3).map(|j| r[(i, j)]).collect())
        .collect();
    json!({
        "position": pose.translation.vector.as_slice(),
        "rotation": rotation,
        "jacobian_linear": rows::<3>(jac, 3),
        "jacobian_angular": rows::<3>(jac, 0),
    })
}

fn to_table(pose: &Isometry3<f64>, jac: &Jacobian<7>) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let p = pose.translation.vector;
    let r = pose.rotation.to_rotation_matrix();
    let _ = writeln!(
        s,
        "position (m)     {:>10.6} {:>10.6} {:>10.6}",
        p.x, p.y, p.z
    );
    for i in 0..3 {
        let label = if i == 0 { "rotation" } else { "" };
        let _ = writeln!(
            s,
            "{label:<16} {:>10.6} {:>10.6} {:>10.6}",
            r[(i, 0)],
            r[(i, 1)],
            r[(i, 2)]
        );
    }
    let _ = writeln!(
        s,
        "jacobian         {}",
        (1..=7)
            .map(|j| format!("{:>10}", format!("q{j}")))
            .collect::<String>()
    );
    for (i, name) in ["w_x", "w_y", "w_z", "v_x", "v_y", "v_z"]
        .iter()
        .enumerate()
    {
        let _ = writeln!(
            s,
            "  {name:<14} {}",
            jac.row(i)
                .iter()
                .map(|v| format!("{v:>10.6}"))
                .collect::<String>()
        );
    }
    s
}
