//! `usar bench grid`: throughput of the grid simulator on one core.
//!
//! Full mission map, three agents, uniformly random basic actions (drawn up
//! front so the generator's cost is not measured), no planning stage, episodes
//! reset when they end. Three figures:
//! - `steps_per_sec_no_obs`: dynamics only;
//! - `steps_per_sec`: dynamics plus every agent's visibility and compact
//!   observation (visible cells and their contents) every step;
//! - `steps_per_sec_dense_obs`: as above plus the three (ROW, COL, 6) tensors.

use rand::RngExt;
use serde::Serialize;
use std::time::{Duration, Instant};
use usar_core::grid::{Action, AgentInput, CompactObs, DenseObs, GridConfig, GridSim};

#[derive(Debug, Serialize)]
pub struct GridBench {
    pub steps_per_sec: f64,
    pub steps_per_sec_dense_obs: f64,
    pub steps_per_sec_no_obs: f64,
    pub agents: usize,
    pub mission: String,
}

#[derive(Clone, Copy, Debug)]
enum Mode {
    NoObs,
    Compact,
    Dense,
}

fn inputs(seed: u64, n: usize) -> Vec<[AgentInput; 3]> {
    let mut rng = usar_core::seed::rng(seed);
    (0..n)
        .map(|_| {
            std::array::from_fn(|_| Action::BASIC[rng.random_range(0..Action::BASIC.len())].into())
        })
        .collect()
}

fn run(mission: &str, mode: Mode, min_time: Duration) -> anyhow::Result<f64> {
    let config = GridConfig {
        mission: mission.to_string(),
        planning: false,
        ..GridConfig::default()
    };
    let mut sim = GridSim::new(config, 1)?;
    let script = inputs(2, 1 << 16);
    let mut compact = CompactObs::default();
    let mut dense = DenseObs::new(&sim);
    let mut episode = 1;
    let mut steps = 0u64;
    let start = Instant::now();
    let mut sink = 0usize;
    loop {
        for chunk in script.chunks(4096) {
            for joint in chunk {
                let out = sim.step(joint);
                match mode {
                    Mode::NoObs => {}
                    Mode::Compact => {
                        for i in 0..3 {
                            sim.compact_obs(i, &mut compact);
                            sink += compact.cells.len();
                        }
                    }
                    Mode::Dense => {
                        dense.update(&mut sim);
                        sink += dense.agent(0)[0] as usize;
                    }
                }
                if out.done {
                    episode += 1;
                    sim.reset(episode)?;
                }
            }
            steps += chunk.len() as u64;
            if start.elapsed() >= min_time {
                std::hint::black_box(sink);
                return Ok(steps as f64 / start.elapsed().as_secs_f64());
            }
        }
    }
}

pub fn grid(mission: &str, seconds: f64) -> anyhow::Result<GridBench> {
    let t = Duration::from_secs_f64(seconds.max(0.1));
    Ok(GridBench {
        steps_per_sec_no_obs: run(mission, Mode::NoObs, t)?,
        steps_per_sec: run(mission, Mode::Compact, t)?,
        steps_per_sec_dense_obs: run(mission, Mode::Dense, t)?,
        agents: 3,
        mission: mission.to_string(),
    })
}
