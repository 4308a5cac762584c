//! The logger as a [`Process`]: records every topic it drains, reports its progress (the
//! lockstep plant paces itself on it), flushes on time. Not in the control loop: it polls
//! every millisecond while idle (the subscriber buffers hold 128 samples per topic).

use std::path::PathBuf;
use std::time::Duration;

use tandem_bus::TopicId;
use tandem_messages::protocol::LOGGER_PROGRESS_EVERY;
use tandem_messages::{EventKind, LoggerProgress, Role};
use tandem_runtime::{Io, IoError, Msg, Next, Process, Spec, Woken};

use crate::{RecordError, Recorder};

/// How long the logger sleeps when a poll found nothing.
const IDLE_POLL: Duration = Duration::from_millis(1);

/// A logger failure.
#[derive(Debug, thiserror::Error)]
pub enum LoggerError {
    #[error(transparent)]
    Io(#[from] IoError),
    #[error(transparent)]
    Record(#[from] RecordError),
}

/// The logger process: a [`Recorder`] fed from the bus.
pub struct Logger {
    rec: Option<Recorder>,
    path: PathBuf,
    reported: Option<u64>,
}

impl Logger {
    /// Records into `rec`, which writes `path`.
    pub fn new(rec: Recorder, path: PathBuf) -> Self {
        Self {
            rec: Some(rec),
            path,
            reported: None,
        }
    }

    fn rec(&mut self) -> &mut Recorder {
        self.rec.as_mut().expect("the recorder lives until stop")
    }

    /// The progress to report now, if the recording moved on far enough.
    fn progress_due(&mut self) -> Option<LoggerProgress> {
        let tick = self.rec.as_ref()?.last_state_tick()?;
        if self
            .reported
            .is_some_and(|r| tick < r + LOGGER_PROGRESS_EVERY)
        {
            return None;
        }
        self.reported = Some(tick);
        let mut p = LoggerProgress::default();
        p.header.tick = tick;
        Some(p)
    }
}

impl Process for Logger {
    type Error = LoggerError;

    fn spec(&self) -> Spec {
        use TopicId::*;
        Spec {
            role: Role::Logger,
            inputs: vec![
                State, Command, Request, Velocity, Phase, Status, Events, Timing,
            ],
            outputs: vec![Progress],
            priority: None,
        }
    }

    fn start(&mut self, _io: &mut dyn Io) -> Result<Next, LoggerError> {
        Ok(Next::Wait(Duration::ZERO))
    }

    fn ready_text(&self) -> String {
        format!("recording to {}", self.path.display())
    }

    fn input(&mut self, msg: Msg<'_>, _io: &mut dyn Io) -> Result<(), LoggerError> {
        let rec = self.rec();
        match msg {
            Msg::State(m) => rec.state(m)?,
            Msg::Command(m) => rec.command(m)?,
            Msg::Request(m) => rec.request(m)?,
            Msg::Velocity(m) => rec.coop(m)?,
            Msg::Phase(m) => rec.phase(m)?,
            Msg::Status(m) => rec.status(m)?,
            // Heartbeats only prove life to the supervisor.
            Msg::Event(m) if m.is(EventKind::Heartbeat) => {}
            Msg::Event(m) => rec.event(m)?,
            Msg::Timing(m) => rec.timing(m)?,
            Msg::Restore(_) | Msg::Progress(_) => {}
        }
        Ok(())
    }

    fn wake(&mut self, woken: Woken, io: &mut dyn Io) -> Result<Next, LoggerError> {
        if let Some(p) = self.progress_due() {
            io.send(Msg::Progress(&p))?;
        }
        self.rec().flush_if_due()?;
        Ok(Next::Wait(if woken.received == 0 {
            IDLE_POLL
        } else {
            Duration::ZERO
        }))
    }

    fn stop(&mut self, _io: &mut dyn Io) -> Result<(), LoggerError> {
        if let Some(rec) = self.rec.take() {
            let n = rec.messages();
            rec.finish()?;
            eprintln!("recorded {n} messages to {}", self.path.display());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_messages::{PlantState, ProcessEvent};
    use tandem_runtime::{MemoryIo, Owned};

    fn logger(name: &str) -> (Logger, PathBuf) {
        let config = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/cooperative.toml");
        let mission = tandem_missions::Mission::load(config, &[]).unwrap();
        let dir = std::env::temp_dir().join(format!("tandem-logger-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("{name}.mcap"));
        let rec = Recorder::create(&path, &mission).unwrap();
        (Logger::new(rec, path.clone()), path)
    }

    fn state(tick: u64) -> PlantState {
        let mut s = PlantState::default();
        s.header.tick = tick;
        s
    }

    #[test]
    fn progress_is_reported_every_few_recorded_ticks() {
        let (mut l, _) = logger("progress");
        let mut io = MemoryIo::at(0);
        let mut progress = Vec::new();
        for k in 0..20 {
            l.input(Msg::State(&state(k)), &mut io).unwrap();
            l.wake(
                Woken {
                    received: 1,
                    ..Woken::default()
                },
                &mut io,
            )
            .unwrap();
            for m in io.take() {
                if let Owned::Progress(p) = m {
                    progress.push(p.header.tick);
                }
            }
        }
        assert_eq!(progress, [0, 8, 16]);
    }

    #[test]
    fn it_polls_only_when_a_poll_found_nothing_and_skips_heartbeats() {
        let (mut l, _) = logger("poll");
        let mut io = MemoryIo::at(0);
        let busy = l
            .wake(
                Woken {
                    received: 3,
                    ..Woken::default()
                },
                &mut io,
            )
            .unwrap();
        let idle = l.wake(Woken::default(), &mut io).unwrap();
        assert_eq!(
            (busy, idle),
            (Next::Wait(Duration::ZERO), Next::Wait(IDLE_POLL))
        );
        let beat = ProcessEvent::new(EventKind::Heartbeat, "plant", "");
        l.input(Msg::Event(&beat), &mut io).unwrap();
        assert_eq!(l.rec().messages(), 0);
        l.input(
            Msg::Event(&ProcessEvent::new(EventKind::Ready, "plant", "ready")),
            &mut io,
        )
        .unwrap();
        assert_eq!(l.rec().messages(), 1);
        l.stop(&mut io).unwrap();
    }
}
