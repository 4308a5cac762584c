//! Reading a recording back: the MCAP files of a run (every logger segment), the messages
//! of each topic in tick order, and the mission config the recorder stored.
//!
//! The payload types of `tandem-messages` are written as JSON; they are not `Deserialize`
//! (they are shared-memory layouts), so the mirrors below read the fields back into them.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Context, Result};
use serde::Deserialize;
use tandem_logger::{topics, MISSION_METADATA};
use tandem_messages::{
    ControllerStatus, CoopRequest, CoopVelocity, Header, MissionPhase, ObjectState, PlantState,
    PlantTiming, RobotState, TaskStatus, MAX_ACTIONS, MAX_ROBOTS, MAX_TASKS,
};
use tandem_missions::Mission;

/// The mission config a recorder stored (see `tandem_logger::Recorder::config`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MissionSource {
    /// The file it was read from.
    pub file: String,
    /// Its text, overrides applied.
    pub text: String,
}

impl MissionSource {
    /// The mission, with further `key=value` overrides.
    pub fn mission(&self, overrides: &[String]) -> Result<Mission> {
        Mission::parse(&self.text, &self.file, overrides)
            .map_err(|e| anyhow!("the mission config stored in the recording: {e}"))
    }
}

/// One message with its log time (simulated time, s).
#[derive(Clone, Debug)]
pub struct Stamped<T> {
    pub t: f64,
    pub msg: T,
}

/// Everything of one run that the figures use, each topic in tick order.
#[derive(Clone, Debug, Default)]
pub struct Recording {
    /// The files read, in order.
    pub files: Vec<PathBuf>,
    pub mission: Option<MissionSource>,
    pub states: Vec<Stamped<PlantState>>,
    pub phases: Vec<Stamped<MissionPhase>>,
    /// Per controller name.
    pub statuses: BTreeMap<String, Vec<Stamped<ControllerStatus>>>,
    /// Per robot name.
    pub requests: BTreeMap<String, Vec<Stamped<CoopRequest>>>,
    pub coop: Vec<Stamped<CoopVelocity>>,
    pub timing: Option<PlantTiming>,
    /// Files that ended early (a killed logger's segment): read up to the damage.
    pub truncated: Vec<PathBuf>,
}

/// The MCAP files of `path`: a run directory's `run.mcap` and its segments `run.<n>.mcap`
/// (a restarted logger's), in order; or the one file given.
pub fn files_of(path: &Path) -> Result<Vec<PathBuf>> {
    if !path.exists() {
        bail!(
            "{}: no such file or directory (expected a run directory or an .mcap file)",
            path.display()
        );
    }
    if path.is_file() {
        return Ok(vec![path.to_path_buf()]);
    }
    let first = path.join("run.mcap");
    if !first.is_file() {
        bail!(
            "{}: not a run directory (expected run.mcap in it, as `tandem launch` writes)",
            path.display()
        );
    }
    let mut segments: Vec<(u64, PathBuf)> = std::fs::read_dir(path)
        .with_context(|| format!("listing {}", path.display()))?
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let n = name
                .strip_prefix("run.")?
                .strip_suffix(".mcap")?
                .parse()
                .ok()?;
            Some((n, e.path()))
        })
        .collect();
    segments.sort();
    Ok(std::iter::once(first)
        .chain(segments.into_iter().map(|(_, p)| p))
        .collect())
}

impl Recording {
    /// Reads a run directory or one MCAP file.
    pub fn read(path: &Path) -> Result<Self> {
        let mut rec = Recording::default();
        for file in files_of(path)? {
            rec.read_file(&file)?;
        }
        rec.finish();
        if rec.states.is_empty() {
            bail!(
                "{}: no {} messages: not a tandem recording (expected the channels `tandem sim --record` and `tandem launch` write)",
                path.display(),
                topics::STATE
            );
        }
        Ok(rec)
    }

    fn read_file(&mut self, file: &Path) -> Result<()> {
        let bytes = std::fs::read(file).with_context(|| format!("reading {}", file.display()))?;
        if !bytes.starts_with(mcap::MAGIC) {
            bail!("{}: not an MCAP file (bad magic)", file.display());
        }
        let records = mcap::read::ChunkFlattener::new_with_options(
            &bytes,
            mcap::read::Options::IgnoreEndMagic.into(),
        )
        .with_context(|| format!("reading {}", file.display()))?;
        let mut channels: BTreeMap<u16, String> = BTreeMap::new();
        for record in records {
            let record = match record {
                Ok(r) => r,
                // A killed logger leaves a file without its end: keep what came before.
                Err(_) => {
                    self.truncated.push(file.to_path_buf());
                    break;
                }
            };
            match record {
                mcap::records::Record::Channel(c) => {
                    channels.insert(c.id, c.topic);
                }
                mcap::records::Record::Metadata(m) if m.name == MISSION_METADATA => {
                    if let (Some(f), Some(t)) = (m.metadata.get("file"), m.metadata.get("text")) {
                        self.mission.get_or_insert(MissionSource {
                            file: f.clone(),
                            text: t.clone(),
                        });
                    }
                }
                mcap::records::Record::Message { header, data } => {
                    let Some(topic) = channels.get(&header.channel_id) else {
                        continue;
                    };
                    let t = header.log_time as f64 * 1e-9;
                    self.message(topic, t, &data).with_context(|| {
                        format!("{}: a {topic} message at t = {t} s", file.display())
                    })?;
                }
                _ => {}
            }
        }
        self.files.push(file.to_path_buf());
        Ok(())
    }

    fn message(&mut self, topic: &str, t: f64, data: &[u8]) -> Result<()> {
        match topic {
            topics::STATE => self.states.push(Stamped {
                t,
                msg: serde_json::from_slice::<StateJson>(data)?.into(),
            }),
            topics::PHASE => self.phases.push(Stamped {
                t,
                msg: serde_json::from_slice::<PhaseJson>(data)?.into(),
            }),
            topics::COOP_VELOCITY => self.coop.push(Stamped {
                t,
                msg: serde_json::from_slice::<CoopJson>(data)?.into(),
            }),
            topics::TIMING => {
                self.timing = Some(serde_json::from_slice::<TimingJson>(data)?.into())
            }
            _ => {
                if let Some(robot) = topic.strip_prefix("/coop/request/") {
                    self.requests
                        .entry(robot.to_string())
                        .or_default()
                        .push(Stamped {
                            t,
                            msg: serde_json::from_slice::<RequestJson>(data)?.into(),
                        });
                } else if let Some(name) = topic
                    .strip_prefix("/controller/")
                    .and_then(|s| s.strip_suffix("/status"))
                {
                    self.statuses
                        .entry(name.to_string())
                        .or_default()
                        .push(Stamped {
                            t,
                            msg: serde_json::from_slice::<StatusJson>(data)?.into(),
                        });
                }
            }
        }
        Ok(())
    }

    /// Tick order, one message per tick: segments overlap by the last sample of each topic
    /// that a restarted logger receives as history.
    fn finish(&mut self) {
        fn dedup<T>(v: &mut Vec<Stamped<T>>, tick: impl Fn(&T) -> u64) {
            v.sort_by_key(|s| tick(&s.msg));
            v.dedup_by_key(|s| tick(&s.msg));
        }
        dedup(&mut self.states, |m| m.header.tick);
        dedup(&mut self.phases, |m| m.header.tick);
        dedup(&mut self.coop, |m| m.header.tick);
        for v in self.statuses.values_mut() {
            dedup(v, |m| m.header.tick);
        }
        for v in self.requests.values_mut() {
            dedup(v, |m| m.header.tick);
        }
    }

    /// The mission: `config` if given, else the config stored in the recording, else the
    /// one a run directory's `run.json` names; `overrides` applied to it.
    pub fn mission(
        &self,
        path: &Path,
        config: Option<&Path>,
        overrides: &[String],
    ) -> Result<Mission> {
        if let Some(c) = config {
            return Mission::load(c, overrides).map_err(|e| anyhow!("{e}"));
        }
        if let Some(m) = &self.mission {
            return m.mission(overrides);
        }
        let run_json = path.join("run.json");
        if let Ok(text) = std::fs::read_to_string(&run_json) {
            let v: serde_json::Value = serde_json::from_str(&text)
                .with_context(|| format!("{}: not JSON", run_json.display()))?;
            if let Some(c) = v.get("config").and_then(|c| c.as_str()) {
                return Mission::load(c, overrides).map_err(|e| anyhow!("{e}"));
            }
        }
        bail!(
            "{}: the recording does not carry its mission config (recorded by an older tandem); pass --config CONFIG",
            path.display()
        )
    }
}

#[derive(Deserialize)]
struct HeaderJson {
    tick: u64,
    #[serde(default)]
    seq: u64,
    #[serde(default)]
    epoch: u64,
    #[serde(default)]
    stamp_ns: u64,
}

impl From<HeaderJson> for Header {
    fn from(h: HeaderJson) -> Self {
        Header {
            tick: h.tick,
            seq: h.seq,
            epoch: h.epoch,
            stamp_ns: h.stamp_ns,
        }
    }
}

#[derive(Deserialize)]
struct RobotJson {
    q: [f64; 7],
    qdot: [f64; 7],
    vehicle: [f64; 6],
    vehicle_velocity: [f64; 6],
    altitude: f64,
    held: u8,
    has_vehicle: u8,
}

#[derive(Deserialize)]
struct ObjectJson {
    attached: u8,
    position: [f64; 3],
    orientation: [f64; 4],
    stress_position_m: f64,
    stress_angle_rad: f64,
}

#[derive(Deserialize)]
struct StateJson {
    header: HeaderJson,
    time_s: f64,
    robot_count: u32,
    robots: Vec<RobotJson>,
    object: ObjectJson,
    max_joint_limit_violation_rad: f64,
    max_stress_position_m: f64,
    max_stress_angle_rad: f64,
    phase: PhaseJson,
    // Recordings made before these fields existed read as lockstep ones.
    #[serde(default)]
    lateness_us: f64,
    #[serde(default)]
    command_latency_us: [f64; MAX_ROBOTS],
}

impl From<StateJson> for PlantState {
    fn from(s: StateJson) -> Self {
        let mut out = PlantState {
            header: s.header.into(),
            time_s: s.time_s,
            robot_count: s.robot_count,
            max_joint_limit_violation_rad: s.max_joint_limit_violation_rad,
            max_stress_position_m: s.max_stress_position_m,
            max_stress_angle_rad: s.max_stress_angle_rad,
            phase: s.phase.into(),
            lateness_us: s.lateness_us,
            command_latency_us: s.command_latency_us,
            object: ObjectState {
                attached: s.object.attached,
                position: s.object.position,
                orientation: s.object.orientation,
                stress_position_m: s.object.stress_position_m,
                stress_angle_rad: s.object.stress_angle_rad,
                ..ObjectState::default()
            },
            ..PlantState::default()
        };
        for (dst, r) in out.robots.iter_mut().zip(s.robots).take(MAX_ROBOTS) {
            *dst = RobotState {
                q: r.q,
                qdot: r.qdot,
                vehicle: r.vehicle,
                vehicle_velocity: r.vehicle_velocity,
                altitude: r.altitude,
                held: r.held,
                has_vehicle: r.has_vehicle,
                ..RobotState::default()
            };
        }
        out
    }
}

#[derive(Deserialize)]
struct PhaseJson {
    header: HeaderJson,
    action: u32,
    previous: u32,
    switch_tick: u64,
    completed: u8,
    grasped: u8,
    action_start_ticks: Vec<u64>,
}

impl From<PhaseJson> for MissionPhase {
    fn from(p: PhaseJson) -> Self {
        let mut action_start_ticks = [u64::MAX; MAX_ACTIONS];
        for (dst, t) in action_start_ticks.iter_mut().zip(p.action_start_ticks) {
            *dst = t;
        }
        MissionPhase {
            header: p.header.into(),
            action: p.action,
            previous: p.previous,
            switch_tick: p.switch_tick,
            completed: p.completed,
            grasped: p.grasped,
            action_start_ticks,
            ..MissionPhase::default()
        }
    }
}

#[derive(Deserialize)]
struct TaskJson {
    task: u32,
    reached: u8,
    activation: f64,
    error: f64,
    angle_error: f64,
    last_active_error: f64,
    last_active_angle_error: f64,
    was_active: u8,
}

#[derive(Deserialize)]
struct StatusJson {
    header: HeaderJson,
    controller: u32,
    action: u32,
    task_count: u32,
    tasks: Vec<TaskJson>,
}

impl From<StatusJson> for ControllerStatus {
    fn from(s: StatusJson) -> Self {
        let mut out = ControllerStatus {
            header: s.header.into(),
            controller: s.controller,
            action: s.action,
            task_count: s.task_count,
            ..ControllerStatus::default()
        };
        for (dst, t) in out.tasks.iter_mut().zip(s.tasks).take(MAX_TASKS) {
            *dst = TaskStatus {
                task: t.task,
                reached: t.reached,
                activation: t.activation,
                error: t.error,
                angle_error: t.angle_error,
                last_active_error: t.last_active_error,
                last_active_angle_error: t.last_active_angle_error,
                was_active: t.was_active,
                ..TaskStatus::default()
            };
        }
        out
    }
}

#[derive(Deserialize)]
struct RequestJson {
    header: HeaderJson,
    robot: u32,
    xdot_nc: [f64; 6],
    xref: [f64; 6],
    h: [[f64; 6]; 6],
    object_position: [f64; 3],
    object_orientation: [f64; 4],
}

impl From<RequestJson> for CoopRequest {
    fn from(r: RequestJson) -> Self {
        CoopRequest {
            header: r.header.into(),
            robot: r.robot,
            xdot_nc: r.xdot_nc,
            xref: r.xref,
            h: r.h,
            object_position: r.object_position,
            object_orientation: r.object_orientation,
            ..CoopRequest::default()
        }
    }
}

#[derive(Deserialize)]
struct CoopJson {
    header: HeaderJson,
    xtilde: Vec<[f64; 6]>,
    weights: Vec<f64>,
    xhat: [f64; 6],
    valid: u8,
}

impl From<CoopJson> for CoopVelocity {
    fn from(c: CoopJson) -> Self {
        let mut out = CoopVelocity {
            header: c.header.into(),
            xhat: c.xhat,
            valid: c.valid,
            ..CoopVelocity::default()
        };
        for (dst, x) in out.xtilde.iter_mut().zip(c.xtilde) {
            *dst = x;
        }
        for (dst, w) in out.weights.iter_mut().zip(c.weights) {
            *dst = w;
        }
        out
    }
}

#[derive(Deserialize)]
struct TimingJson {
    header: HeaderJson,
    ticks: u64,
    lateness_us: [f64; 3],
    deadline_misses: u64,
    longest_miss_run: u64,
    latency_us: Vec<[f64; 3]>,
    late_commands: Vec<u64>,
}

impl From<TimingJson> for PlantTiming {
    fn from(t: TimingJson) -> Self {
        let mut out = PlantTiming {
            header: t.header.into(),
            ticks: t.ticks,
            lateness_us: t.lateness_us,
            deadline_misses: t.deadline_misses,
            longest_miss_run: t.longest_miss_run,
            ..PlantTiming::default()
        };
        for (dst, l) in out.latency_us.iter_mut().zip(t.latency_us) {
            *dst = l;
        }
        for (dst, l) in out.late_commands.iter_mut().zip(t.late_commands) {
            *dst = l;
        }
        out
    }
}
