//! `usar maps …`: import the ASIST data ([`super::import`]), print the
//! statistics of each mission, draw a mission as a PNG ([`super::picture`]).

use super::{import, picture};
use anyhow::{Context, Result};
use clap::Subcommand;
use std::path::PathBuf;
use usar_core::catalog::{Catalog, MISSION_IDS};

#[derive(Subcommand, Debug)]
pub enum MapsCommand {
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
        #[arg(long, default_value_t = picture::DEFAULT_SCALE)]
        scale: u32,
        /// Output PNG file.
        #[arg(long)]
        out: PathBuf,
    },
}

pub fn run(cmd: MapsCommand) -> Result<()> {
    match cmd {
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
            let (w, h) = picture::run(&Catalog::builtin(), &mission, &region, scale, &out)
                .with_context(|| format!("rendering {mission} on region {region}"))?;
            println!("wrote {} ({w}x{h} px)", out.display());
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
