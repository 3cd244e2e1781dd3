//! `usar`: the project's one command line.

mod bench;
mod cmd_graph;
mod generate;
mod import;
mod render;
mod replay;
mod serve;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use usar_core::catalog::{Catalog, MISSION_IDS};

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
        command: MapsCommand,
    },
    /// The room-graph environment: statistics and baselines.
    Graph {
        #[command(subcommand)]
        command: cmd_graph::GraphCommand,
    },
    /// Throughput benchmarks (one core; build with --release).
    Bench {
        #[command(subcommand)]
        command: BenchCommand,
    },
    /// Serve the browser client (index.html, static/) over HTTP on 127.0.0.1.
    Serve {
        #[arg(long, default_value_t = 8080)]
        port: u16,
        /// Directory to serve (the repository root holds index.html).
        #[arg(long, default_value = ".")]
        dir: PathBuf,
    },
    /// Synthetic sessions played by the faux-human planning agents (one log
    /// per episode), or with --eval the agents' quality table.
    Generate(generate::GenerateArgs),
    /// Re-simulate a session log and check it reproduces its final state
    /// (exit 1: unreadable or malformed, 2: divergence).
    Replay {
        /// The session log (JSON Lines, docs/session-log.md).
        log: PathBuf,
    },
}

#[derive(Subcommand, Debug)]
enum BenchCommand {
    /// Graph simulator: joint steps per second with observations and masks.
    Graph(cmd_graph::BenchGraphArgs),
    /// Grid simulator: joint steps per second with and without observations.
    Grid {
        #[arg(long, default_value = "saturn-a")]
        mission: String,
        /// Seconds to run each of the three measurements.
        #[arg(long, default_value_t = 3.0)]
        seconds: f64,
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand, Debug)]
enum MapsCommand {
    /// Convert the ASIST Study 3 map data into the project's map files.
    Import {
        #[arg(long, default_value = "../shared/maps-source")]
        source: PathBuf,
        #[arg(long, default_value = "maps")]
        out: PathBuf,
    },
    /// Counts per mission (victims, rubble, plates, zones).
    Stats {
        #[arg(long)]
        json: bool,
    },
    /// Draw a mission map (walls, furniture, rooms, rubble, victims, zones, plates) as a PNG.
    Render {
        /// Mission id (saturn-a, saturn-b, saturn-c, saturn-d, training).
        mission: String,
        /// Region id from maps/regions.json (full, top-left, left, middle, right).
        #[arg(long, default_value = "full")]
        region: String,
        /// Pixels per 1 m cell.
        #[arg(long, default_value_t = render::DEFAULT_SCALE)]
        scale: u32,
        /// Output PNG file.
        #[arg(long)]
        out: PathBuf,
    },
}

fn main() {
    if let Err(e) = run(Cli::parse()) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Maps { command } => match command {
            MapsCommand::Import { source, out } => {
                let report = import::import(&source, &out)
                    .with_context(|| format!("importing maps from {}", source.display()))?;
                for line in report.lines {
                    println!("{line}");
                }
                println!("wrote {}", out.display());
            }
            MapsCommand::Stats { json } => {
                let stats = maps_stats(&Catalog::builtin());
                if json {
                    println!("{}", serde_json::to_string(&stats)?);
                } else {
                    for s in stats {
                        println!("{s}");
                    }
                }
            }
            MapsCommand::Render {
                mission,
                region,
                scale,
                out,
            } => {
                let (w, h) = render::run(&Catalog::builtin(), &mission, &region, scale, &out)
                    .with_context(|| format!("rendering {mission} on region {region}"))?;
                println!("wrote {} ({w}x{h} px)", out.display());
            }
        },
        Command::Graph { command } => cmd_graph::run(command)?,
        Command::Bench { command } => match command {
            BenchCommand::Graph(args) => cmd_graph::bench_cli(&args)?,
            BenchCommand::Grid {
                mission,
                seconds,
                json,
            } => {
                let r = bench::grid(&mission, seconds)?;
                if json {
                    println!("{}", serde_json::to_string(&r)?);
                } else {
                    println!(
                        "grid {}: {:.0} steps/s (compact obs), {:.0} (dense obs), {:.0} (no obs)",
                        r.mission,
                        r.steps_per_sec,
                        r.steps_per_sec_dense_obs,
                        r.steps_per_sec_no_obs
                    );
                }
            }
        },
        Command::Serve { port, dir } => serve::serve(port, &dir)?,
        Command::Generate(args) => generate::run(&args)?,
        Command::Replay { log } => {
            let code = replay::run(&log);
            if code != 0 {
                std::process::exit(code);
            }
        }
    }
    Ok(())
}

/// One line of `usar maps stats`; the JSON keys come out in field order.
#[derive(serde::Serialize, Debug)]
struct MissionStats {
    mission: &'static str,
    width: usize,
    height: usize,
    rooms: usize,
    victims: VictimCounts,
    rubble_blocks: u32,
    threat_plates: usize,
    signal_plates: usize,
    evacuation_zones: usize,
}

#[derive(serde::Serialize, Debug)]
struct VictimCounts {
    #[serde(rename = "A")]
    a: usize,
    #[serde(rename = "B")]
    b: usize,
    #[serde(rename = "C")]
    c: usize,
}

/// Without `--json`, each mission's line is its JSON object.
impl std::fmt::Display for MissionStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&serde_json::to_string(self).map_err(|_| std::fmt::Error)?)
    }
}

fn maps_stats(catalog: &Catalog) -> Vec<MissionStats> {
    MISSION_IDS
        .iter()
        .map(|&id| {
            let m = catalog.mission(id).expect("builtin mission");
            let b = &catalog.building;
            let [a, bb, c] = m.victim_counts();
            MissionStats {
                mission: id,
                width: b.width,
                height: b.height,
                rooms: b.rooms(),
                victims: VictimCounts { a, b: bb, c },
                rubble_blocks: m.rubble_blocks(),
                threat_plates: m.threat_plates.len(),
                signal_plates: m.signal_plates.len(),
                evacuation_zones: b.zones.len(),
            }
        })
        .collect()
}
