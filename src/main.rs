//! `usar`: the project's one command line.
//!
//! This file only parses the arguments (clap) and dispatches; each command
//! lives in its own module under `cmd/`, next to its arguments.

mod cmd;

use clap::{Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(
    name = "usar",
    version,
    about = "USAR team simulator on the ASIST Saturn building"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Map data: import from the ASIST sources, statistics, pictures.
    Maps {
        #[command(subcommand)]
        command: cmd::maps::MapsCommand,
    },
    /// The room-graph environment: statistics and baselines.
    Graph {
        #[command(subcommand)]
        command: cmd::graph::GraphCommand,
    },
    /// Benchmarks: simulator throughput (one core; build with --release) and
    /// the browser client's budgets.
    Bench {
        #[command(subcommand)]
        command: cmd::bench::BenchCommand,
    },
    /// The trial server: the page, remote play for teams of three (WebSocket
    /// /ws, ad-hoc teams at /play?team=CODE), session logs under --data.
    Serve(cmd::serve::ServeArgs),
    /// Synthetic sessions played by the faux-human planning agents (one log
    /// per episode), or with --eval the agents' quality table.
    Generate(cmd::generate::GenerateArgs),
    /// Forecasting features of session logs (the thesis's 18 values per
    /// step) as an .npz that numpy reads, with a manifest.
    Features(cmd::features::FeaturesArgs),
    /// Fit the planning agents' parameters so their missions' features
    /// match a target set of sessions (coordinate search; writes a report).
    Calibrate(cmd::calibrate::CalibrateArgs),
    /// The advisor: training data for its gate (counterfactual
    /// continuations), and its measured effect on AI teams by condition.
    Advisor {
        #[command(subcommand)]
        command: cmd::advisor::AdvisorCommand,
    },
    /// Re-simulate a session log and check it reproduces its final state
    /// (exit 1: unreadable or malformed, 2: divergence); --serve then opens
    /// it in the browser's watch view.
    Replay(cmd::replay::ReplayArgs),
    /// The learned teammate (the shipped ONNX policy): its M1 as a team of
    /// three and next to the planning agents, against the agents alone.
    Teammates {
        #[command(subcommand)]
        command: cmd::teammates::TeammatesCommand,
    },
}

fn main() {
    let result = match Cli::parse().command {
        Command::Maps { command } => cmd::maps::run(command),
        Command::Graph { command } => cmd::graph::run(command),
        Command::Bench { command } => cmd::bench::run(command),
        Command::Serve(args) => cmd::serve::run(&args),
        Command::Generate(args) => cmd::generate::run(&args),
        Command::Features(args) => cmd::features::run(&args),
        Command::Calibrate(args) => cmd::calibrate::run(&args),
        Command::Advisor { command } => cmd::advisor::run(command),
        Command::Teammates { command } => cmd::teammates::run(command),
        Command::Replay(args) => match cmd::replay::main(&args) {
            0 => Ok(()),
            code => std::process::exit(code),
        },
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
