//! Criterion bench of the grid simulator: full Saturn A, three agents,
//! uniformly random basic actions, with and without observations.
//! `usar bench grid` measures the same loops as plain steps per second.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rand::RngExt;
use std::hint::black_box;
use usar_core::grid::{Action, AgentInput, CompactObs, DenseObs, GridConfig, GridSim};

const STEPS: usize = 4096;

fn script() -> Vec<[AgentInput; 3]> {
    let mut rng = usar_core::seed::rng(2);
    (0..STEPS)
        .map(|_| std::array::from_fn(|_| Action::BASIC[rng.random_range(0..8)].into()))
        .collect()
}

fn sim() -> GridSim {
    let config = GridConfig {
        planning: false,
        ..GridConfig::default()
    };
    GridSim::new(config, 1).unwrap()
}

fn bench(c: &mut Criterion) {
    let script = script();
    let mut g = c.benchmark_group("grid_saturn_a");
    g.throughput(Throughput::Elements(STEPS as u64));
    g.bench_function("no_obs", |b| {
        let mut s = sim();
        b.iter(|| {
            for joint in &script {
                if s.step(joint).done {
                    s.reset(1).unwrap();
                }
            }
        })
    });
    g.bench_function("compact_obs", |b| {
        let mut s = sim();
        let mut obs = CompactObs::default();
        b.iter(|| {
            for joint in &script {
                if s.step(joint).done {
                    s.reset(1).unwrap();
                }
                for i in 0..3 {
                    s.compact_obs(i, &mut obs);
                    black_box(obs.cells.len());
                }
            }
        })
    });
    g.bench_function("dense_obs", |b| {
        let mut s = sim();
        let mut dense = DenseObs::new(&s);
        b.iter(|| {
            for joint in &script {
                if s.step(joint).done {
                    s.reset(1).unwrap();
                }
                dense.update(&mut s);
                black_box(dense.agent(0)[0]);
            }
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
