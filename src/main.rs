//! `usar`: the project's one command line.

mod import;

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
        },
    }
    Ok(())
}

fn maps_stats(catalog: &Catalog) -> Vec<serde_json::Value> {
    MISSION_IDS
        .iter()
        .map(|id| {
            let m = catalog.mission(id).expect("builtin mission");
            let b = &catalog.building;
            let [a, bb, c] = m.victim_counts();
            serde_json::json!({
                "mission": id,
                "width": b.width,
                "height": b.height,
                "rooms": b.rooms(),
                "victims": {"A": a, "B": bb, "C": c},
                "rubble_blocks": m.rubble_blocks(),
                "threat_plates": m.threat_plates.len(),
                "signal_plates": m.signal_plates.len(),
                "evacuation_zones": b.zones.len(),
            })
        })
        .collect()
}
