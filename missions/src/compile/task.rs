//! `[[tasks]]`: each task's fields checked against its kind, its names resolved, its
//! numbers checked.

use std::collections::BTreeMap;
use std::ops::Range;

use nalgebra::{Isometry3, Vector3};
use tandem_tpik::TaskSet;
use toml::Spanned;

use crate::compile::numbers::{finite, finite_or, finite_positive, non_negative_or};
use crate::compile::raw::{RawConfig, RawTask};
use crate::error::{ConfigError, Source};
use crate::model::{
    Control, HeadingTarget, Kind, PosePart, Robot, RobotModel, SaturationNorm, Task, TaskKind,
    Tolerance, World,
};

/// `[[tasks]]`, in priority order: at most `TaskSet::CAPACITY`, names unique.
pub(super) fn compile_tasks(
    raw: &RawConfig,
    src: Source,
    robots: &[Robot],
    goals: &BTreeMap<String, Isometry3<f64>>,
    world: &World,
) -> Result<Vec<Task>, ConfigError> {
    if raw.tasks.len() > TaskSet::CAPACITY {
        return Err(src.error(
            0..0,
            "tasks",
            format!("at most {} tasks", TaskSet::CAPACITY),
        ));
    }
    let mut tasks: Vec<Task> = Vec::new();
    for t in &raw.tasks {
        let task = compile_task(src, t, robots, goals, world, raw.mission.control)?;
        if tasks.iter().any(|x| x.name == task.name) {
            return Err(src.error(
                t.get_ref().name.span(),
                "tasks",
                format!("task name `{}` is used twice", task.name),
            ));
        }
        tasks.push(task);
    }
    Ok(tasks)
}

/// A task config being compiled: its fields, the names they resolve against, and the key
/// and span its errors point at.
struct TaskConfig<'a> {
    src: Source<'a>,
    t: &'a RawTask,
    kind: TaskKind,
    /// `tasks.<name>`.
    key: String,
    span: Range<usize>,
    goals: &'a BTreeMap<String, Isometry3<f64>>,
    world: &'a World,
}

impl TaskConfig<'_> {
    /// An optional finite number, `default` where unset.
    fn finite(
        &self,
        v: &Option<Spanned<f64>>,
        field: &str,
        default: f64,
    ) -> Result<f64, ConfigError> {
        finite_or(self.src, v, &format!("{}.{field}", self.key), default)
    }

    /// Widths and tolerances: a bell over an empty or negative band has no meaning.
    fn positive(
        &self,
        v: &Option<Spanned<f64>>,
        field: &str,
        default: f64,
    ) -> Result<f64, ConfigError> {
        match v {
            Some(x) => finite_positive(self.src, x, &format!("{}.{field}", self.key)),
            None => Ok(default),
        }
    }

    /// A finite number the task kind cannot do without.
    fn need(&self, v: &Option<Spanned<f64>>, field: &str) -> Result<f64, ConfigError> {
        match v {
            Some(_) => self.finite(v, field, 0.0),
            None => Err(self.src.error(
                self.span.clone(),
                &self.key,
                format!("a `{}` task needs `{field}`", self.kind.name()),
            )),
        }
    }

    /// The named goal pose of `goal`.
    fn goal(&self) -> Result<Isometry3<f64>, ConfigError> {
        let Some(g) = &self.t.goal else {
            return Err(self.src.error(
                self.span.clone(),
                &self.key,
                format!("a `{}` task needs `goal`", self.kind.name()),
            ));
        };
        self.goals.get(g.get_ref()).copied().ok_or_else(|| {
            self.src.error(
                g.span(),
                format!("{}.goal", self.key),
                format!(
                    "no goal named `{}` (goals are: {})",
                    g.get_ref(),
                    self.goals.keys().cloned().collect::<Vec<_>>().join(", ")
                ),
            )
        })
    }

    /// An optional `[low, high]` band with `low < high`.
    fn range(
        &self,
        v: &Option<Spanned<[f64; 2]>>,
        field: &str,
    ) -> Result<Option<[f64; 2]>, ConfigError> {
        let Some(r) = v else {
            return Ok(None);
        };
        let key = format!("{}.{field}", self.key);
        let x = finite(self.src, r, &key)?;
        if x[0] >= x[1] {
            return Err(self
                .src
                .error(r.span(), key, "expected [low, high] with low < high"));
        }
        Ok(Some(x))
    }

    /// The world's nodule, which the task needs.
    fn nodule(&self) -> Result<Vector3<f64>, ConfigError> {
        self.world.nodule.ok_or_else(|| {
            self.src.error(
                self.span.clone(),
                &self.key,
                "this task needs `world.nodule`",
            )
        })
    }

    /// The `[world.object]` a task of this kind (`what`) needs.
    fn object(&self, what: &str) -> Result<(), ConfigError> {
        match self.world.object {
            Some(_) => Ok(()),
            None => Err(self.src.error(
                self.span.clone(),
                &self.key,
                format!("{what} task needs `[world.object]`"),
            )),
        }
    }

    /// A heading's target: `toward` a point (the nodule or a goal's position) or a `yaw`.
    fn heading_target(&self) -> Result<HeadingTarget, ConfigError> {
        let t = self.t;
        Ok(match (&t.toward, &t.yaw) {
            (Some(_), Some(y)) => {
                return Err(self.src.error(
                    y.span(),
                    format!("{}.yaw", self.key),
                    "give either `toward` or `yaw`, not both",
                ))
            }
            (Some(to), None) if to.get_ref() == "nodule" => HeadingTarget::Point(self.nodule()?),
            (Some(to), None) => match self.goals.get(to.get_ref()) {
                Some(g) => HeadingTarget::Point(g.translation.vector),
                None => {
                    return Err(self.src.error(
                        to.span(),
                        format!("{}.toward", self.key),
                        format!(
                            "expected \"nodule\" or a goal name, found `{}`",
                            to.get_ref()
                        ),
                    ))
                }
            },
            (None, Some(_)) => HeadingTarget::Yaw(self.finite(&t.yaw, "yaw", 0.0)?),
            (None, None) => {
                return Err(self.src.error(
                    self.span.clone(),
                    &self.key,
                    "a heading task needs `toward` or `yaw`",
                ))
            }
        })
    }

    /// Every set field applies to the task's kind.
    fn check_fields(&self) -> Result<(), ConfigError> {
        let allowed = self.kind.fields();
        for (field, fspan) in self.t.set_fields() {
            if !allowed.contains(&field) {
                return Err(self.src.error(
                    fspan,
                    format!("{}.{field}", self.key),
                    format!(
                        "`{field}` does not apply to a `{}` task (it takes: {})",
                        self.kind.name(),
                        allowed.join(", ")
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The robots the task is about: the two of a rigid grasp (central control only), or
    /// its one `robot` (which may be left out when the mission has one). The first has the
    /// vehicle the kind may need.
    fn robots(&self, robots: &[Robot], control: Control) -> Result<Vec<usize>, ConfigError> {
        let (src, t, key, span) = (self.src, self.t, &self.key, &self.span);
        let robot_by_name = |n: &Spanned<String>, k: &str| -> Result<usize, ConfigError> {
            robots
                .iter()
                .position(|r| &r.name == n.get_ref())
                .ok_or_else(|| {
                    src.error(
                        n.span(),
                        k,
                        format!(
                            "no robot named `{}` (robots are: {})",
                            n.get_ref(),
                            robots
                                .iter()
                                .map(|r| r.name.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    )
                })
        };
        let mut task_robots = Vec::new();
        if self.kind == TaskKind::RigidGrasp {
            let Some(list) = &t.robots else {
                return Err(src.error(
                    span.clone(),
                    key,
                    "a rigid_grasp task needs `robots = [\"a\", \"b\"]`",
                ));
            };
            if list.get_ref().len() != 2 {
                return Err(src.error(
                    list.span(),
                    format!("{key}.robots"),
                    "expected exactly two robots",
                ));
            }
            for n in list.get_ref() {
                let s = Spanned::new(list.span(), n.clone());
                task_robots.push(robot_by_name(&s, &format!("{key}.robots"))?);
            }
            if control != Control::Central {
                return Err(src.error(
                    span.clone(),
                    key,
                    "a rigid_grasp task spans two robots: it needs `mission.control = \"central\"`",
                ));
            }
        } else {
            let robot = match &t.robot {
                Some(r) => robot_by_name(r, &format!("{key}.robot"))?,
                None if robots.len() == 1 => 0,
                None => {
                    return Err(src.error(
                        span.clone(),
                        key,
                        "missing `robot` (the mission has several)",
                    ))
                }
            };
            task_robots.push(robot);
        }
        let has_vehicle = matches!(robots[task_robots[0]].model, RobotModel::Uvms(_));
        if self.kind.needs_vehicle() && !has_vehicle {
            return Err(src.error(
                span.clone(),
                key,
                format!(
                    "a `{}` task needs a robot with a vehicle (model = \"uvms\")",
                    self.kind.name()
                ),
            ));
        }
        Ok(task_robots)
    }
}

/// The parameters every kind that moves toward something shares.
#[derive(Clone, Copy)]
struct Common {
    gain: f64,
    saturation: f64,
    norm: SaturationNorm,
    tolerance: Tolerance,
}

impl TaskConfig<'_> {
    /// `gain` (>= 0, 1 unless set), `saturation` (> 0, none unless set), tolerances.
    fn common(&self) -> Result<Common, ConfigError> {
        let t = self.t;
        let gain = non_negative_or(self.src, &t.gain, &format!("{}.gain", self.key), 1.0)?;
        let saturation = match &t.saturation {
            Some(s) => finite_positive(self.src, s, &format!("{}.saturation", self.key))?,
            None => f64::INFINITY,
        };
        let tolerance = Tolerance {
            position: self.positive(&t.position_tolerance, "position_tolerance", 0.01)?,
            angle: self.positive(&t.angle_tolerance, "angle_tolerance", 0.1)?,
        };
        Ok(Common {
            gain,
            saturation,
            norm: t
                .saturation_norm
                .as_ref()
                .map_or_else(Default::default, |n| *n.get_ref()),
            tolerance,
        })
    }

    /// The kinds about a pose goal: the tool's, the vehicle's, the carried object's.
    fn pose_kind(&self, c: Common) -> Result<Kind, ConfigError> {
        use TaskKind::*;
        let Common {
            gain,
            saturation,
            norm,
            tolerance,
        } = c;
        Ok(match self.kind {
            ToolPose | ToolPosition | ToolOrientation => Kind::ToolPose {
                goal: self.goal()?,
                part: match self.kind {
                    ToolPose => PosePart::Both,
                    ToolPosition => PosePart::Position,
                    _ => PosePart::Orientation,
                },
                gain,
                saturation,
                norm,
                tolerance,
            },
            VehiclePosition | VehicleOrientation => Kind::VehiclePose {
                goal: self.goal()?,
                part: if self.kind == VehiclePosition {
                    PosePart::Position
                } else {
                    PosePart::Orientation
                },
                gain,
                saturation,
                tolerance,
            },
            ObjectMotion => {
                self.object("an object_motion")?;
                Kind::ObjectMotion {
                    goal: self.goal()?,
                    gain,
                    saturation,
                    norm,
                    tolerance,
                }
            }
            _ => unreachable!("not a pose kind: {:?}", self.kind),
        })
    }

    /// The kinds about the vehicle and the seabed: altitudes, attitude, heading, nodule.
    fn vehicle_kind(&self, c: Common) -> Result<Kind, ConfigError> {
        use TaskKind::*;
        let t = self.t;
        let Common {
            gain, saturation, ..
        } = c;
        Ok(match self.kind {
            MinAltitude | VehicleMinAltitude => {
                let min = self.need(&t.min, "min")?;
                let band = self.positive(&t.band, "band", 0.05)?;
                Kind::MinAltitude {
                    vehicle: self.kind == VehicleMinAltitude,
                    min,
                    band,
                    target: self.finite(&t.target, "target", min + band)?,
                    gain,
                    saturation,
                }
            }
            HorizontalAttitude => Kind::HorizontalAttitude {
                activation: self
                    .range(&t.activation, "activation")?
                    .unwrap_or([0.1, 0.2]),
                gain,
                saturation,
            },
            Heading => Kind::Heading {
                target: self.heading_target()?,
                activation: self.range(&t.activation, "activation")?,
                gain,
                saturation,
                angle_tolerance: c.tolerance.angle,
            },
            DistanceToNodule => Kind::DistanceToNodule {
                point: self.nodule()?,
                target: self.need(&t.target, "target")?,
                band: self.positive(&t.band, "band", 0.1)?,
                gain,
                saturation,
            },
            Altitude => Kind::Altitude {
                target: self.need(&t.target, "target")?,
                gain,
                saturation,
                tolerance: c.tolerance.position,
            },
            _ => unreachable!("not a vehicle kind: {:?}", self.kind),
        })
    }

    /// The task's kind with its parameters; `robots` as [`TaskConfig::robots`] found them.
    fn kind_spec(&self, robots: &[usize]) -> Result<Kind, ConfigError> {
        use TaskKind::*;
        let t = self.t;
        let c = self.common()?;
        Ok(match self.kind {
            JointLimits => Kind::JointLimits {
                buffer: self.positive(&t.buffer, "buffer", 0.17)?,
                gain: c.gain,
                saturation: c.saturation,
            },
            ToolPose | ToolPosition | ToolOrientation | VehiclePosition | VehicleOrientation
            | ObjectMotion => self.pose_kind(c)?,
            MinAltitude | VehicleMinAltitude | HorizontalAttitude | Heading | DistanceToNodule
            | Altitude => self.vehicle_kind(c)?,
            VehicleNullVelocity => Kind::VehicleNullVelocity,
            Manipulability => Kind::Manipulability {
                min: self.need(&t.min, "min")?,
                band: self.positive(&t.band, "band", 0.02)?,
                gain: c.gain,
            },
            RigidGrasp => {
                self.object("a rigid_grasp")?;
                Kind::RigidGrasp {
                    other: robots[1],
                    stress_gain: non_negative_or(
                        self.src,
                        &t.stress_gain,
                        &format!("{}.stress_gain", self.key),
                        0.0,
                    )?,
                    scale: match &t.scale {
                        Some(v) => finite_positive(self.src, v, &format!("{}.scale", self.key))?,
                        None => 1.0,
                    },
                    tolerance: c.tolerance,
                }
            }
            Stop => Kind::Stop,
        })
    }
}

/// One task of the unified list: its fields apply to its kind, its robots exist (and have
/// what the kind needs), its goal and numbers check.
fn compile_task(
    src: Source,
    t: &Spanned<RawTask>,
    robots: &[Robot],
    goals: &BTreeMap<String, Isometry3<f64>>,
    world: &World,
    control: Control,
) -> Result<Task, ConfigError> {
    let span: Range<usize> = t.span();
    let t = t.get_ref();
    let config = TaskConfig {
        src,
        t,
        kind: *t.kind.get_ref(),
        key: format!("tasks.{}", t.name.get_ref()),
        span,
        goals,
        world,
    };
    config.check_fields()?;
    let task_robots = config.robots(robots, control)?;
    Ok(Task {
        name: t.name.get_ref().clone(),
        kind_name: config.kind,
        robot: task_robots[0],
        kind: config.kind_spec(&task_robots)?,
    })
}
