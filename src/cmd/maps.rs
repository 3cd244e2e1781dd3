//! `usar maps …`: import the ASIST data ([`super::import`]), print the
//! statistics of each mission (computed by `usar_core::map::MapStats`, only
//! formatted here), draw a mission as a PNG ([`super::picture`]).

use super::{import, picture};
use anyhow::{Context, Result};
use clap::Subcommand;
use std::path::PathBuf;
use usar_core::catalog::Catalog;
use usar_core::map::MapStats;

#[derive(Subcommand, Debug)]
pub enum MapsCommand {
    /// Convert the ASIST Study 3 map data into the project's map files.
    Import {
        #[arg(long, default_value = "../shared/maps-source")]
        source: PathBuf,
        #[arg(long, default_value = "maps")]
        out: PathBuf,
    },
    /// Counts per mission (victims, rubble, plates, zones): a Markdown table,
    /// or with --json one JSON array.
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
            let stats = Catalog::shared().map_stats();
            if json {
                println!("{}", serde_json::to_string(&stats)?);
            } else {
                print!("{}", stats_table(&stats));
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

/// The table of `usar maps stats` (the one in `maps/README.md`).
fn stats_table(stats: &[MapStats]) -> String {
    let mut out = String::from(
        "| mission | width | height | rooms | victims A | B | C | rubble_blocks | threat_plates | signal_plates | evacuation_zones |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for s in stats {
        out += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            s.mission,
            s.width,
            s.height,
            s.rooms,
            s.victims.a,
            s.victims.b,
            s.victims.c,
            s.rubble_blocks,
            s.threat_plates,
            s.signal_plates,
            s.evacuation_zones
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_the_one_in_the_maps_readme() {
        let table = stats_table(&Catalog::shared().map_stats());
        let readme = include_str!("../../maps/README.md");
        assert!(readme.contains(&table), "maps/README.md lacks:\n{table}");
    }
}
