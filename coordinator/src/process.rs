//! The coordinator process: answers the arms' cooperation requests with feasible object
//! velocities, and owns the mission phase (from the controllers' statuses).

use std::collections::BTreeMap;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use tandem_messages::bus::{Bus, COOP_REQUEST, COOP_VELOCITY, EVENTS, PHASE, STATUS};
use tandem_messages::process::{stop_flag, stopping, RunArgs};
use tandem_messages::{ControllerStatus, CoopRequest, EventKind, ProcessEvent};
use tandem_missions::phase::Sequencer;
use tandem_missions::{Mission, Outcome};

use crate::Coordinator;

/// `tandem coordinator`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: RunArgs,
}

pub fn run(args: Args) -> Result<ExitCode> {
    let mission = Mission::load(&args.run.config, &args.run.overrides)?;
    let processes = mission.processes();
    let bus = Bus::join(&args.run.run(), "coordinator").context("coordinator: joining the run")?;
    let requests_in = bus.inbox(&COOP_REQUEST)?;
    let statuses_in = bus.inbox(&STATUS)?;
    let wake = bus.wake()?;
    let mut coop_out = bus.outbox(&COOP_VELOCITY, &processes.controllers)?;
    let mut phase_out = bus.outbox(&PHASE, &processes.phase_consumers())?;
    let mut events = bus.outbox(&EVENTS, &[])?;
    let stop = stop_flag()?;
    if args.run.mode == tandem_messages::process::Mode::Realtime {
        for w in tandem_messages::process::realtime_setup(70) {
            eprintln!("warning: {w}");
        }
    }

    let coordinator = Coordinator::for_mission(&mission);
    let arms = mission.robots.len();
    let controllers = mission.controllers().len();
    let mut sequencer = Sequencer::new(&mission);
    phase_out.send(*sequencer.phase())?;
    events.send(ProcessEvent::new(EventKind::Ready, "coordinator", "ready"))?;

    // Requests and statuses by tick; ticks are answered in order and then dropped.
    let mut requests: BTreeMap<u64, Vec<CoopRequest>> = BTreeMap::new();
    let mut statuses: BTreeMap<u64, Vec<ControllerStatus>> = BTreeMap::new();
    let mut outcomes = vec![Outcome::default(); mission.tasks.len()];
    let mut answered: Option<u64> = None;
    let mut sequenced: Option<u64> = None;
    while !stopping(&stop) {
        if !wake.wait(Duration::from_millis(50))? {
            phase_out.refresh()?;
            coop_out.refresh()?;
        }
        requests_in.drain(|r| {
            if answered.is_none_or(|a| r.header.tick > a) {
                let v = requests.entry(r.header.tick).or_default();
                v.retain(|x| x.robot != r.robot);
                v.push(*r);
            }
        })?;
        statuses_in.drain(|s| {
            if sequenced.is_none_or(|a| s.header.tick > a) {
                let v = statuses.entry(s.header.tick).or_default();
                v.retain(|x| x.controller != s.controller || x.header.epoch != s.header.epoch);
                v.push(*s);
            }
        })?;
        // Cooperative ticks with every arm's request.
        let ready: Vec<u64> = requests
            .iter()
            .filter(|(_, v)| v.len() >= arms)
            .map(|(&k, _)| k)
            .collect();
        for k in ready {
            let reqs = requests.remove(&k).unwrap_or_default();
            coop_out.send(coordinator.step(k, &reqs))?;
            answered = Some(k);
            requests.retain(|&t, _| t > k);
        }
        // Ticks with every controller's status: decide the next phase.
        let ready: Vec<u64> = statuses
            .iter()
            .filter(|(_, v)| v.len() >= controllers)
            .map(|(&k, _)| k)
            .collect();
        for k in ready {
            for s in statuses.remove(&k).unwrap_or_default() {
                for t in &s.tasks[..s.task_count as usize] {
                    let o = &mut outcomes[t.task as usize];
                    o.activation = t.activation;
                    o.error = t.error;
                    o.angle_error = t.angle_error;
                    o.reached = t.reached != 0;
                }
            }
            sequencer.observe(k, &outcomes);
            let mut next = *sequencer.phase();
            next.header.tick = k + 1;
            phase_out.send(next)?;
            sequenced = Some(k);
            statuses.retain(|&t, _| t > k);
        }
    }
    Ok(ExitCode::SUCCESS)
}
