//! `tandem`: the command-line entry point. Each subcommand lives in `cmd/`.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;

#[derive(Parser)]
#[command(
    name = "tandem",
    version,
    about = "Task-priority control stack: solver, robot models, missions"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Pose and geometric Jacobian of a robot frame in the arm base frame.
    Kin(cmd::kin::Args),
    /// Solve one task-priority stack given as JSON (a file, or - for stdin).
    Solve(cmd::solve::Args),
    /// Run a mission in one process, deterministically, as fast as possible.
    Sim(cmd::sim::Args),
    /// Run a mission as separate processes (plant, controllers, coordinator, logger) under
    /// a supervisor: the main job.
    Launch(tandem_supervisor::Args),
    /// The plant process (normally started by `launch`).
    Plant(tandem_plant::process::Args),
    /// A controller process (normally started by `launch`).
    Controller(tandem_controller::process::Args),
    /// The coordinator process (normally started by `launch`).
    Coordinator(tandem_coordinator::process::Args),
    /// The logger process (normally started by `launch`).
    Logger(tandem_logger::process::Args),
    /// The bridge of one host of a deployment (normally started by `launch --deploy`).
    Bridge(tandem_bridge::process::Args),
    /// Print the services and payload layouts (docs/ABI.md).
    Abi(cmd::abi::Args),
    /// Figures (PNG, SVG) of a recorded run, or a parameter study of a mission.
    Plot(cmd::plot::Args),
    /// Lockstep launches with random kills and stops across all processes; a reliability
    /// report (docs/RELIABILITY.md).
    Soak(cmd::soak::Args),
    /// A live terminal view of a running stack (rates, latency, epochs, restarts, actions).
    Top(cmd::top::Args),
    /// Serve a running stack live to Foxglove (WebSocket), the arms in 3D.
    View(cmd::view::Args),
    /// Run a command (a third-party client) inside a running run's namespace, where its
    /// shared memory is (docs/ABI.md).
    Join(cmd::join::Args),
    /// Attach a recorder (MCAP) to a running stack, as an observer, until the run ends,
    /// Ctrl-C or --duration.
    Record(cmd::record::Args),
    /// Re-run processes of a recorded run on the inputs they consumed and compare their
    /// outputs with the recorded ones, field by field (`--set`: a what-if).
    Replay(cmd::replay::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Kin(args) => cmd::kin::run(args),
        Command::Solve(args) => cmd::solve::run(args),
        Command::Sim(args) => cmd::sim::run(args),
        Command::Launch(args) => tandem_supervisor::run(args),
        Command::Plant(args) => tandem_plant::process::run(args),
        Command::Controller(args) => tandem_controller::process::run(args),
        Command::Coordinator(args) => tandem_coordinator::process::run(args),
        Command::Logger(args) => tandem_logger::process::run(args),
        Command::Bridge(args) => tandem_bridge::process::run(args),
        Command::Abi(args) => cmd::abi::run(args),
        Command::Plot(args) => cmd::plot::run(args),
        Command::Soak(args) => cmd::soak::run(args),
        Command::Top(args) => cmd::top::run(args),
        Command::View(args) => cmd::view::run(args),
        Command::Join(args) => cmd::join::run(args),
        Command::Record(args) => cmd::record::run(args),
        Command::Replay(args) => cmd::replay::run(args),
    };
    match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {err:#}");
            cmd::exit_code_of(&err)
        }
    }
}
