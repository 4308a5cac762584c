//! `tandem top`: a live terminal view of a running stack. Joins the run read-only (it only
//! subscribes) and shows, per process, its message rate, epoch and restarts, per robot the
//! state-to-command latency, and the mission's action with each task's activation.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use ratatui::layout::{Constraint, Layout};
use ratatui::style::{Modifier, Style};
use ratatui::widgets::{Block, Paragraph, Row, Table};
use tandem_bus::now_ns;
use tandem_messages::protocol::{Stage, STAGES};
use tandem_messages::topics::TopicId;
use tandem_messages::Role;
use tandem_messages::{
    Command, ControllerStatus, EventKind, MissionPhase, PlantState, ProcessEvent, MAX_ROBOTS,
};
use tandem_missions::Mission;
use tandem_runtime::{Io, IoError, Msg, Next, Priority, Process, Spec, Topology, Woken};

use super::seconds;

#[derive(clap::Args)]
pub struct Args {
    /// A running `tandem launch`'s run directory (or its run.json).
    pub run: PathBuf,
    /// Print one snapshot as plain text after watching this long (s), then exit.
    #[arg(long, value_name = "SECONDS")]
    pub once: Option<f64>,
    /// Screen refresh interval (s).
    #[arg(long, default_value_t = 0.25)]
    pub every: f64,
}

pub fn run(args: Args) -> Result<ExitCode> {
    let info = super::running(&args.run)?;
    let mission = Mission::load(&info.config, &info.overrides)?;
    let topology = Topology::of(&mission);
    let run = super::observer_args(&info);
    let every = seconds("--every", args.every)?.max(Duration::from_millis(50));
    let screen = match args.once {
        Some(secs) => Screen::Once {
            until: Instant::now() + seconds("--once", secs)?,
        },
        None => Screen::Terminal(ratatui::init()),
    };
    let top = Top {
        watch: Watch::new(mission),
        every,
        last: Instant::now(),
        screen,
    };
    let result = tandem_runtime::run(top, &run, &topology);
    if args.once.is_none() {
        ratatui::restore();
    }
    result.context("tandem top")?;
    Ok(ExitCode::SUCCESS)
}

/// Where the view goes.
enum Screen {
    /// The terminal, redrawn every `--every` until q, Esc or Ctrl-C.
    Terminal(ratatui::DefaultTerminal),
    /// One plain-text snapshot on stdout at this time.
    Once { until: Instant },
}

/// `tandem top` as an observer process of the run: it reads, never publishes.
struct Top {
    watch: Watch,
    every: Duration,
    last: Instant,
    screen: Screen,
}

/// Why the view stopped.
#[derive(Debug, thiserror::Error)]
enum TopError {
    #[error(transparent)]
    Io(#[from] IoError),
    #[error("drawing the terminal")]
    Terminal(#[from] std::io::Error),
}

/// How often the view looks at its inputs and keys.
const POLL: Duration = Duration::from_millis(20);

impl Process for Top {
    type Error = TopError;

    fn spec(&self) -> Spec {
        use TopicId::*;
        Spec {
            // A name of its own per viewer: several may watch one run.
            role: Role::observer(format!("top{}", std::process::id())),
            inputs: vec![State, Command, Phase, Status, Progress, Events],
            outputs: vec![],
            priority: Priority::Normal,
        }
    }

    fn start(&mut self, _io: &mut dyn Io) -> Result<Next, TopError> {
        Ok(Next::Wait(POLL))
    }

    fn input(&mut self, msg: Msg<'_>, _io: &mut dyn Io) -> Result<(), TopError> {
        self.watch.see(msg);
        Ok(())
    }

    fn wake(&mut self, _woken: Woken, _io: &mut dyn Io) -> Result<Next, TopError> {
        let due = self.last.elapsed() >= self.every;
        if due {
            self.watch.tally(self.last.elapsed());
            self.last = Instant::now();
        }
        match &mut self.screen {
            Screen::Once { until } if Instant::now() >= *until => return Ok(Next::Finish),
            Screen::Once { .. } => {}
            Screen::Terminal(terminal) => {
                if due {
                    terminal.draw(|frame| self.watch.render(frame))?;
                }
                if quit_pressed()? {
                    return Ok(Next::Finish);
                }
            }
        }
        Ok(Next::Wait(POLL))
    }

    fn stop(&mut self, _io: &mut dyn Io) -> Result<(), TopError> {
        if let Screen::Once { .. } = self.screen {
            self.watch.tally(self.last.elapsed());
            println!("{}", self.watch.text());
        }
        Ok(())
    }
}

/// q, Esc or Ctrl-C, if pressed (the terminal is raw: Ctrl-C is a key, not a signal).
fn quit_pressed() -> std::io::Result<bool> {
    use ratatui::crossterm::event::{self, Event, KeyCode, KeyModifiers};
    while event::poll(Duration::ZERO)? {
        if let Event::Key(k) = event::read()? {
            let ctrl_c =
                k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL);
            if ctrl_c || matches!(k.code, KeyCode::Char('q') | KeyCode::Esc) {
                return Ok(true);
            }
        }
    }
    Ok(false)
}

/// What one process has shown since the last tally.
#[derive(Default)]
struct ProcessView {
    seen: u64,
    rate: f64,
    epoch: Option<u64>,
    /// Epoch changes seen on the bus.
    restarts: u64,
    /// Restarts the supervisor announced.
    restarts_told: u64,
    last: Option<Instant>,
}

impl ProcessView {
    fn saw(&mut self, epoch: u64) {
        self.seen += 1;
        // An epoch change is a restart seen from the bus, even without the supervisor's event.
        if self.epoch.is_some_and(|e| e != epoch) && epoch != 0 {
            self.restarts += 1;
        }
        if epoch != 0 {
            self.epoch = Some(epoch);
        }
        self.last = Some(Instant::now());
    }
}

/// State-to-command latency of one robot over the last tally (us), and the mean of each
/// stage of its commands' periods, as the plant stamped them into its states.
#[derive(Default, Clone, Copy)]
struct Latency {
    sum: f64,
    n: u64,
    max: f64,
    shown: (f64, f64),
    stages: [f64; STAGES],
    stages_n: u64,
    shown_stages: Option<[f64; STAGES]>,
}

impl Latency {
    fn stages(&mut self, stage_us: &[f64; STAGES]) {
        if stage_us[Stage::Command as usize] > 0.0 {
            self.stages
                .iter_mut()
                .zip(stage_us)
                .for_each(|(s, v)| *s += v);
            self.stages_n += 1;
        }
    }

    /// The stages' means as `wake/step/1st/req/coord/2nd/cmd`, or `-` in lockstep.
    fn stages_text(&self) -> String {
        self.shown_stages
            .map_or("-".into(), |s| s.map(|v| format!("{v:.0}")).join("/"))
    }
}

struct Watch {
    mission: Mission,
    processes: BTreeMap<String, ProcessView>,
    controllers: Vec<String>,
    phase_owner: String,
    state: Option<PlantState>,
    phase: Option<MissionPhase>,
    status: Vec<Option<ControllerStatus>>,
    /// Publish stamp of state(k) at k % 256.
    state_stamps: [u64; 256],
    latency: [Latency; MAX_ROBOTS],
    notes: Vec<String>,
}

impl Watch {
    fn new(mission: Mission) -> Self {
        let topology = Topology::of(&mission);
        let mut processes = BTreeMap::new();
        for role in topology.start_order(true) {
            processes.insert(role.to_string(), ProcessView::default());
        }
        let controllers: Vec<String> = topology.controllers().map(Role::to_string).collect();
        Self {
            processes,
            phase_owner: topology.phase_owner().to_string(),
            status: vec![None; controllers.len()],
            controllers,
            mission,
            state: None,
            phase: None,
            state_stamps: [0; 256],
            latency: [Latency::default(); MAX_ROBOTS],
            notes: Vec::new(),
        }
    }

    fn saw(&mut self, process: &str, epoch: u64) {
        if let Some(p) = self.processes.get_mut(process) {
            p.saw(epoch);
        }
    }

    /// One message of the run.
    fn see(&mut self, m: Msg<'_>) {
        match m {
            Msg::State(s) => self.state(s),
            Msg::Command(c) => self.command(c),
            Msg::Phase(p) => {
                let owner = self.phase_owner.clone();
                self.saw(&owner, p.header.epoch);
                if self.phase.is_none_or(|o| p.header.tick >= o.header.tick) {
                    self.phase = Some(*p);
                }
            }
            Msg::Status(s) => {
                let c = s.controller as usize;
                if let Some(name) = self.controllers.get(c).cloned() {
                    self.saw(&name, s.header.epoch);
                    self.status[c] = Some(*s);
                }
            }
            Msg::Progress(p) => self.saw("logger", p.header.epoch),
            Msg::Event(e) => self.event(e),
            _ => {}
        }
    }

    fn state(&mut self, s: &PlantState) {
        for (l, st) in self.latency.iter_mut().zip(&s.stage_us) {
            l.stages(st);
        }
        self.state_stamps[(s.header.tick % 256) as usize] = s.header.stamp_ns;
        self.saw("plant", s.header.epoch);
        self.state = Some(*s);
    }

    fn command(&mut self, c: &Command) {
        let r = c.robot as usize;
        let published = self.state_stamps[(c.header.tick % 256) as usize];
        if r < MAX_ROBOTS && published != 0 && c.header.stamp_ns >= published {
            let us = (c.header.stamp_ns - published) as f64 / 1e3;
            let l = &mut self.latency[r];
            l.sum += us;
            l.n += 1;
            l.max = l.max.max(us);
        }
    }

    fn event(&mut self, e: &ProcessEvent) {
        let name = e.process_name().to_string();
        // Heartbeats prove life (the epoch is the sender's).
        self.saw(&name, e.header.epoch);
        if e.is(EventKind::Restarted) {
            // The supervisor's word: `<process>: restart <n> ...`.
            let text = e.text();
            let (child, rest) = text.split_once(": restart ").unwrap_or_default();
            let n: u64 = rest
                .split(' ')
                .next()
                .and_then(|n| n.parse().ok())
                .unwrap_or(0);
            if let Some(p) = self.processes.get_mut(child) {
                p.restarts_told = p.restarts_told.max(n);
            }
        }
        if e.is(EventKind::Fault) || e.is(EventKind::Exited) {
            self.notes.push(format!("{name}: {}", e.text()));
            if self.notes.len() > 5 {
                self.notes.remove(0);
            }
        }
    }

    /// Turns the counts since the last tally into rates.
    fn tally(&mut self, over: Duration) {
        let s = over.as_secs_f64().max(1e-3);
        for p in self.processes.values_mut() {
            p.rate = p.seen as f64 / s;
            p.seen = 0;
        }
        for l in &mut self.latency {
            if l.n > 0 {
                l.shown = (l.sum / l.n as f64, l.max);
            }
            if l.stages_n > 0 {
                l.shown_stages = Some(l.stages.map(|v| v / l.stages_n as f64));
            }
            *l = Latency {
                shown: l.shown,
                shown_stages: l.shown_stages,
                ..Latency::default()
            };
        }
    }

    fn header(&self) -> String {
        let action = self.phase.map_or("-".to_string(), |p| {
            format!(
                "{} ({}/{}){}",
                self.mission.actions[p.action as usize].name,
                p.action + 1,
                self.mission.actions.len(),
                if p.completed != 0 { ", completed" } else { "" }
            )
        });
        let (t, tick, age) = self.state.map_or((0.0, 0, f64::NAN), |s| {
            (
                s.time_s,
                s.header.tick,
                now_ns().saturating_sub(s.header.stamp_ns) as f64 / 1e6,
            )
        });
        let stress = self.state.map_or(0.0, |s| s.object.stress_position_m * 1e3);
        format!(
            "{}  t = {t:.3} s  tick {tick}  state age {age:.1} ms  action {action}  grasp stress {stress:.3} mm",
            self.mission.name
        )
    }

    fn process_rows(&self) -> Vec<[String; 5]> {
        self.processes
            .iter()
            .map(|(name, p)| {
                [
                    name.clone(),
                    format!("{:.0}", p.rate),
                    p.epoch.map_or("-".into(), started),
                    p.restarts.max(p.restarts_told).to_string(),
                    p.last.map_or("never".into(), |l| {
                        format!("{:.0} ms ago", l.elapsed().as_secs_f64() * 1e3)
                    }),
                ]
            })
            .collect()
    }

    /// Per robot: name, latency, stages, held, and its tasks with their activation.
    fn robot_rows(&self) -> Vec<[String; 5]> {
        let mut activations: BTreeMap<usize, f64> = BTreeMap::new();
        for s in self.status.iter().flatten() {
            for t in &s.tasks[..s.task_count as usize] {
                activations.insert(t.task as usize, t.activation);
            }
        }
        self.mission
            .robots
            .iter()
            .enumerate()
            .map(|(r, robot)| {
                let (mean, max) = self.latency[r].shown;
                let held = if self.state.is_some_and(|s| s.robots[r].held != 0) {
                    "held"
                } else {
                    ""
                };
                let tasks = self
                    .mission
                    .tasks
                    .iter()
                    .enumerate()
                    .filter(|(_, t)| t.robot == r)
                    .filter_map(|(i, t)| activations.get(&i).map(|a| (t, *a)))
                    .map(|(t, a)| format!("{} {}", t.name, bar(a)))
                    .collect::<Vec<_>>()
                    .join("  ");
                [
                    robot.name.clone(),
                    format!("{mean:.0} / {max:.0}"),
                    self.latency[r].stages_text(),
                    held.to_string(),
                    tasks,
                ]
            })
            .collect()
    }

    /// The snapshot as plain text (`--once`).
    fn text(&self) -> String {
        let mut out = format!("{}\n\n", self.header());
        out += &format!(
            "{:<20} {:>8} {:>28} {:>8}  last heard\n",
            "process", "msgs/s", "epoch (start, UTC)", "restarts"
        );
        for [n, rate, epoch, restarts, last] in self.process_rows() {
            out += &format!("{n:<20} {rate:>8} {epoch:>28} {restarts:>8}  {last}\n");
        }
        out += &format!(
            "\n{:<10} {:>22} {:>30} {:<5} tasks (activation)\n",
            "robot", "latency mean/max (us)", STAGES_HEADER, "held"
        );
        for [n, lat, stages, held, tasks] in self.robot_rows() {
            out += &format!("{n:<10} {lat:>22} {stages:>30} {held:<5} {tasks}\n");
        }
        for note in &self.notes {
            out += &format!("{note}\n");
        }
        out
    }

    fn render(&self, frame: &mut ratatui::Frame) {
        let robots = self.robot_rows();
        let areas = Layout::vertical([
            Constraint::Length(1),
            Constraint::Length(self.processes.len() as u16 + 3),
            Constraint::Length(robots.len() as u16 + 3),
            Constraint::Min(3),
        ])
        .split(frame.area());
        frame.render_widget(
            Paragraph::new(self.header()).style(Style::new().add_modifier(Modifier::BOLD)),
            areas[0],
        );
        let bold = Style::new().add_modifier(Modifier::BOLD);
        frame.render_widget(
            Table::new(
                self.process_rows().into_iter().map(Row::new),
                [
                    Constraint::Length(20),
                    Constraint::Length(8),
                    Constraint::Length(28),
                    Constraint::Length(9),
                    Constraint::Min(12),
                ],
            )
            .header(
                Row::new([
                    "process",
                    "msgs/s",
                    "epoch (start, UTC)",
                    "restarts",
                    "last heard",
                ])
                .style(bold),
            )
            .block(Block::bordered().title(" processes ")),
            areas[1],
        );
        frame.render_widget(
            Table::new(
                robots.into_iter().map(Row::new),
                [
                    Constraint::Length(10),
                    Constraint::Length(22),
                    Constraint::Length(30),
                    Constraint::Length(5),
                    Constraint::Min(20),
                ],
            )
            .header(
                Row::new([
                    "robot",
                    "latency mean/max (us)",
                    STAGES_HEADER,
                    "held",
                    "tasks (activation)",
                ])
                .style(bold),
            )
            .block(Block::bordered().title(" robots ")),
            areas[2],
        );
        frame.render_widget(
            Paragraph::new(self.notes.join("\n"))
                .block(Block::bordered().title(" faults (q quits) ")),
            areas[3],
        );
    }
}

/// The stages column: each stage's mean over the last tally (docs/PROTOCOL.md, "One period").
const STAGES_HEADER: &str = "wake/step/1st/req/coord/2nd/cmd (us)";

/// An epoch (the process's start, ns since 1970) as a UTC time of day and its age.
fn started(epoch: u64) -> String {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    let ms = epoch / 1_000_000 % 86_400_000;
    format!(
        "{:02}:{:02}:{:02}.{:03} (up {:.1} s)",
        ms / 3_600_000,
        ms / 60_000 % 60,
        ms / 1000 % 60,
        ms % 1000,
        now.saturating_sub(epoch) as f64 / 1e9
    )
}

/// An activation in [0, 1] as a number and a five-cell bar.
fn bar(a: f64) -> String {
    let cells = (a.clamp(0.0, 1.0) * 5.0).round() as usize;
    format!("{a:.2} {}{}", "#".repeat(cells), ".".repeat(5 - cells))
}
