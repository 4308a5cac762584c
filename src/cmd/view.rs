//! `tandem view`: the live 3D view of a running stack. Joins the run read-only, as an
//! observer (it never publishes and never paces a lockstep run), and serves what it reads
//! on the Foxglove WebSocket protocol with the recording's channels (`tandem_view`).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use tandem_logger::observe::EndWatch;
use tandem_messages::topics::TopicId;
use tandem_messages::{EventKind, Role};
use tandem_missions::Mission;
use tandem_recording::topics::Names;
use tandem_runtime::{Io, IoError, Msg, Next, Priority, Process, Spec, Topology, Woken};
use tandem_view::{parse_bind, LiveView, Rates, ViewError, DEFAULT_BIND};

use super::InputError;

#[derive(clap::Args)]
pub struct Args {
    /// A running `tandem launch`'s run directory (or its run.json); or a recording
    /// (`.mcap`, with its segments if it is a run's `run.mcap`), played back in real time.
    #[arg(value_name = "RUN_DIR|FILE.mcap")]
    pub run: PathBuf,
    /// Address to serve on (port 0: any free port, printed).
    #[arg(long, value_name = "ADDR:PORT", default_value = DEFAULT_BIND, value_parser = tandem_view::bind_arg)]
    pub bind: String,
    /// Bound of the data channels (state, commands, cooperation, statuses), per second;
    /// `/tf` is sent at most 30 Hz, events all, the phase on change.
    #[arg(long, value_name = "HZ", default_value_t = 100.0)]
    pub rate: f64,
}

pub fn run(args: Args) -> Result<ExitCode> {
    let (host, port) = parse_bind(&args.bind).map_err(|e| InputError(format!("--bind {e}")))?;
    if !(args.rate.is_finite() && (1.0..=1000.0).contains(&args.rate)) {
        return Err(InputError(format!("--rate {}: expected 1 to 1000 (Hz)", args.rate)).into());
    }
    let rates = Rates { rate: args.rate };
    if args.run.extension().is_some_and(|e| e == "mcap") {
        return super::view_play::play(&args.run, &host, port, rates);
    }
    let info = super::running(&args.run)?;
    let mission = Mission::load(&info.config, &info.overrides)?;
    let live =
        LiveView::start(&mission, &host, port, rates).map_err(|e| InputError(e.to_string()))?;
    // Tests and scripts read the address from this line.
    super::print_stdout(&format!(
        "tandem view: run {} on ws://{host}:{} (open it in Foxglove: Open connection, Foxglove WebSocket)",
        info.prefix,
        live.port()
    ))?;
    let view = View {
        inputs: Names::of(&mission).channels().map(|(t, _)| t).collect(),
        live: Some(live),
        root: info.root.clone(),
        end: EndWatch::new(None),
        looked_ns: 0,
    };
    let topology = Topology::of(&mission);
    tandem_runtime::run(view, &super::observer_args(&info), &topology).context("tandem view")?;
    Ok(ExitCode::SUCCESS)
}

/// `tandem view` as an observer process of the run.
struct View {
    inputs: Vec<TopicId>,
    live: Option<LiveView>,
    root: PathBuf,
    end: EndWatch,
    looked_ns: u64,
}

/// Why the view stopped.
#[derive(Debug, thiserror::Error)]
enum Stop {
    #[error(transparent)]
    Io(#[from] IoError),
    #[error(transparent)]
    View(#[from] ViewError),
}

/// How often the view looks at the run's root.
const LOOK: Duration = Duration::from_millis(100);

/// How often it takes what came: an observer has no wake-up (the run's publishers wake only
/// the run's processes), and the rate bounds count by arrival, so a poll every 5 ms keeps
/// 100 Hz channels at 100 Hz and a message's wait under 5 ms.
const POLL: Duration = Duration::from_millis(5);

impl Process for View {
    type Error = Stop;

    fn spec(&self) -> Spec {
        let mut inputs = self.inputs.clone();
        inputs.dedup();
        Spec {
            // A name of its own per viewer: several may watch one run.
            role: Role::observer(format!("view{}", std::process::id())),
            inputs,
            outputs: vec![],
            priority: Priority::Normal,
        }
    }

    fn start(&mut self, io: &mut dyn Io) -> Result<Next, Stop> {
        self.end.start(io.now_ns());
        Ok(Next::Wait(POLL))
    }

    fn input(&mut self, msg: Msg<'_>, io: &mut dyn Io) -> Result<(), Stop> {
        if let Msg::Event(e) = msg {
            if e.is(EventKind::Shutdown) && e.role() == Ok(Role::Plant) {
                self.end.shutdown(io.now_ns());
            }
        }
        if let Some(live) = &mut self.live {
            live.publish(msg, io.now_ns())?;
        }
        Ok(())
    }

    fn wake(&mut self, woken: Woken, _io: &mut dyn Io) -> Result<Next, Stop> {
        if woken.at_ns >= self.looked_ns + LOOK.as_nanos() as u64 {
            self.looked_ns = woken.at_ns;
            if !self.root.exists() {
                self.end.root_gone();
            }
        }
        match self.end.done(woken.at_ns) {
            Some(reason) => {
                eprintln!("tandem view: {reason}");
                Ok(Next::Finish)
            }
            None => Ok(Next::Wait(POLL)),
        }
    }

    fn stop(&mut self, _io: &mut dyn Io) -> Result<(), Stop> {
        if let Some(live) = self.live.take() {
            let dropped: Vec<String> = live
                .dropped()
                .into_iter()
                .filter(|(_, n)| *n > 0)
                .map(|(t, n)| format!("{t} {n}"))
                .collect();
            if !dropped.is_empty() {
                eprintln!(
                    "tandem view: held back by the rate bounds: {}",
                    dropped.join(", ")
                );
            }
            live.stop();
        }
        Ok(())
    }
}
