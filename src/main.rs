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
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Kin(args) => cmd::kin::run(args),
        Command::Solve(args) => cmd::solve::run(args),
        Command::Sim(args) => cmd::sim::run(args),
    };
    match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {err:#}");
            cmd::exit_code_of(&err)
        }
    }
}
