//! `usar graph …`: the room-graph environment's statistics and baselines
//! (its throughput is `usar bench graph`, in [`super::bench`]).

use anyhow::{Context, Result};
use clap::{Args, Subcommand, ValueEnum};
use std::sync::Arc;
use usar_core::catalog::Catalog;
use usar_core::graph::policy::{
    self, Evaluation, GreedyPolicy, Knowledge, RandomPolicy, TeamPolicy,
};
use usar_core::graph::{
    BuildOptions, DEFAULT_MISSION, EnvConfig, GRAPH_REGIONS, GraphMap, GraphStats, Randomize,
    RubbleCount,
};

#[derive(Subcommand, Debug)]
pub enum GraphCommand {
    /// Nodes, edges, victims, rubble and M1 maximum of each region's graph
    /// (a JSON array with --json).
    Stats {
        #[command(flatten)]
        map: MapArgs,
        #[arg(long)]
        json: bool,
    },
    /// Mean M1 ± 95% CI of the random and greedy baseline teams per region.
    Baselines {
        #[command(flatten)]
        map: MapArgs,
        #[arg(long, default_value_t = 100)]
        episodes: u32,
        /// Parent seed: episode k uses child_seed(seed, k) (`entropy`: drawn
        /// from the system and printed).
        #[arg(long, default_value = "entropy", value_parser = super::seed_arg)]
        seed: u64,
        #[arg(long, value_enum, default_value_t = RandomizeArg::Contents)]
        randomize: RandomizeArg,
        /// Every role may pick up and evacuate.
        #[arg(long)]
        all_roles_carry: bool,
        /// Episode length in steps.
        #[arg(long, default_value_t = 400)]
        max_steps: u32,
        #[arg(long)]
        json: bool,
    },
}

/// How the graph is built (see docs/graph.md).
#[derive(Args, Debug, Clone)]
pub struct MapArgs {
    /// Mission id (saturn-a, saturn-b, saturn-c, saturn-d, training).
    #[arg(long, default_value = DEFAULT_MISSION)]
    pub mission: String,
    /// Regions (default: left, middle, right, full).
    #[arg(long, value_delimiter = ',')]
    pub regions: Vec<String>,
    /// Cut hallways into segments of at most about this many metres.
    #[arg(long)]
    pub segment_m: Option<u32>,
    /// Evacuation zones as nodes of their own.
    #[arg(long)]
    pub zones_as_nodes: bool,
    #[arg(long, value_enum, default_value_t = RubbleArg::Separating)]
    pub rubble: RubbleArg,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum RubbleArg {
    Separating,
    Piles,
    Blocks,
    /// The thesis's counts per region (left 19 in 12 nodes, middle 22 in 13,
    /// right 15 in 13), placed on the mission's rubble.
    Thesis,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum RandomizeArg {
    Fixed,
    Victims,
    Contents,
    /// Victims, rubble and zones moved together, node by node.
    All,
    /// Victims, rubble and zones each moved by their own permutation.
    Independent,
}

impl MapArgs {
    fn options(&self) -> BuildOptions {
        BuildOptions {
            zones_as_nodes: self.zones_as_nodes,
            hallway_segment_m: self.segment_m,
            rubble: match self.rubble {
                RubbleArg::Separating => RubbleCount::Separating,
                RubbleArg::Piles => RubbleCount::Piles,
                RubbleArg::Blocks => RubbleCount::Blocks,
                RubbleArg::Thesis => RubbleCount::Thesis,
            },
        }
    }

    fn regions(&self) -> Vec<String> {
        if self.regions.is_empty() {
            GRAPH_REGIONS.iter().map(|s| s.to_string()).collect()
        } else {
            self.regions.clone()
        }
    }

    fn maps(&self, catalog: &Catalog) -> Result<Vec<Arc<GraphMap>>> {
        self.regions()
            .iter()
            .map(|r| {
                GraphMap::build(catalog, &self.mission, r, &self.options())
                    .map(Arc::new)
                    .with_context(|| {
                        format!("building the graph of {} on region {r}", self.mission)
                    })
            })
            .collect()
    }
}

pub fn run(cmd: GraphCommand) -> Result<()> {
    let catalog = Catalog::builtin();
    match cmd {
        GraphCommand::Stats { map, json } => {
            let stats: Vec<GraphStats> = map.maps(&catalog)?.iter().map(|m| m.stats()).collect();
            if json {
                println!("{}", serde_json::to_string(&stats)?);
            } else {
                for s in &stats {
                    println!("{}", serde_json::to_string(s)?);
                }
            }
        }
        GraphCommand::Baselines {
            map,
            episodes,
            seed,
            randomize,
            all_roles_carry,
            max_steps,
            json,
        } => {
            let cfg = EnvConfig {
                randomize: match randomize {
                    RandomizeArg::Fixed => Randomize::Fixed,
                    RandomizeArg::Victims => Randomize::Victims,
                    RandomizeArg::Contents => Randomize::Contents,
                    RandomizeArg::All => Randomize::All,
                    RandomizeArg::Independent => Randomize::Independent,
                },
                all_roles_carry,
                max_steps,
                ..EnvConfig::default()
            };
            let results = baselines(&map.maps(&catalog)?, &cfg, episodes, seed)?;
            if json {
                println!("{}", serde_json::to_string(&results)?);
            } else {
                println!("| region | M1 max | random | greedy (seen) | greedy (oracle) |");
                println!("|---|---:|---:|---:|---:|");
                let cell = |e: &Evaluation| format!("{:.1} ± {:.1}", e.m1_mean, e.m1_ci95);
                for r in results.chunks(3) {
                    println!(
                        "| {} | {} | {} | {} | {} |",
                        r[0].region,
                        r[0].m1_max,
                        cell(&r[0]),
                        cell(&r[1]),
                        cell(&r[2])
                    );
                }
                println!("\n{episodes} episodes per cell, parent seed {seed}.");
            }
        }
    }
    Ok(())
}

/// Random, greedy (what the team has seen) and greedy (oracle), per map.
pub fn baselines(
    maps: &[Arc<GraphMap>],
    cfg: &EnvConfig,
    episodes: u32,
    seed: u64,
) -> Result<Vec<Evaluation>> {
    let mut out = Vec::new();
    for m in maps {
        let policies: [Box<dyn TeamPolicy>; 3] = [
            Box::new(RandomPolicy::new()),
            Box::new(GreedyPolicy::new(Knowledge::Observed)),
            Box::new(GreedyPolicy::new(Knowledge::Oracle)),
        ];
        for mut p in policies {
            out.push(policy::evaluate(m, cfg, p.as_mut(), episodes, seed)?);
        }
    }
    Ok(out)
}
