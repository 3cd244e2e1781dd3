//! Criterion bench of the graph simulator: the full building, the default team
//! of three, uniformly random valid actions, with observations, global state
//! and masks written every step (and without, for the dynamics alone).
//! `usar bench graph` measures the same loop as plain steps per second.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use std::sync::Arc;
use usar_core::catalog::Catalog;
use usar_core::graph::policy::random_rollout;
use usar_core::graph::{BuildOptions, EnvConfig, GraphEnv, GraphMap, VecEnv};

const STEPS: u64 = 4096;

fn env(region: &str) -> GraphEnv {
    let map = GraphMap::build(
        &Catalog::builtin(),
        "saturn-a",
        region,
        &BuildOptions::default(),
    )
    .expect("builtin map");
    GraphEnv::new(Arc::new(map), EnvConfig::default(), 1).expect("default config")
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("graph_full");
    g.throughput(Throughput::Elements(STEPS));
    g.bench_function("obs_and_masks", |b| {
        let mut e = env("full");
        let mut obs = e.new_obs();
        let mut rng = usar_core::seed::rng(7);
        b.iter(|| black_box(random_rollout(&mut e, Some(&mut obs), &mut rng, STEPS)))
    });
    g.bench_function("dynamics_only", |b| {
        let mut e = env("full");
        let mut rng = usar_core::seed::rng(7);
        b.iter(|| black_box(random_rollout(&mut e, None, &mut rng, STEPS)))
    });
    g.bench_function("vec_env_64", |b| {
        let map = Arc::new(
            GraphMap::build(
                &Catalog::builtin(),
                "saturn-a",
                "full",
                &BuildOptions::default(),
            )
            .expect("builtin map"),
        );
        let mut v = VecEnv::new(&map, &EnvConfig::default(), 64, 3, true).expect("config");
        let mut rng = usar_core::seed::rng(5);
        let mut actions = vec![0u32; 64 * 3];
        let rounds = STEPS / 64;
        b.iter(|| {
            for _ in 0..rounds {
                for (i, e) in v.envs().iter().enumerate() {
                    for a in 0..3 {
                        actions[i * 3 + a] = usar_core::graph::policy::sample_valid(e, a, &mut rng);
                    }
                }
                v.step(&actions).expect("valid actions");
            }
            black_box(v.rewards()[0])
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
