//! Integration tests of the graph simulator: map statistics, rules and masks
//! under random play, invariants, determinism, batching and baselines. The
//! first two also run in the browser; the rest (random play, proptest) natively.

use std::sync::Arc;
use usar_core::catalog::Catalog;
use usar_core::graph::{BuildOptions, EnvConfig, GRAPH_REGIONS, GraphEnv, GraphError, GraphMap};

fn map(mission: &str, region: &str, opts: &BuildOptions) -> Arc<GraphMap> {
    Arc::new(GraphMap::build(&Catalog::builtin(), mission, region, opts).unwrap())
}

fn default_map(region: &str) -> Arc<GraphMap> {
    map("saturn-a", region, &BuildOptions::default())
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn stats_are_stable() {
    let cat = Catalog::builtin();
    let got: Vec<(String, usize, usize, usize, u32, u32, usize)> = GRAPH_REGIONS
        .iter()
        .map(|r| {
            let s = GraphMap::build(&cat, "saturn-a", r, &BuildOptions::default())
                .unwrap()
                .stats();
            (
                s.region,
                s.nodes,
                s.edges,
                s.victims,
                s.rubble,
                s.m1_max,
                s.rubble_nodes,
            )
        })
        .collect();
    let want = [
        ("left", 28, 33, 12, 16, 320, 13),
        ("middle", 24, 23, 9, 12, 210, 12),
        ("right", 27, 28, 14, 8, 420, 8),
        ("full", 79, 90, 35, 36, 950, 33),
    ];
    for (g, w) in got.iter().zip(want) {
        assert_eq!(
            (g.0.as_str(), g.1, g.2, g.3, g.4, g.5, g.6),
            w,
            "region {} changed",
            w.0
        );
    }
    let right = default_map("right").stats();
    assert_eq!(
        right.max_critical_in_node, 3,
        "one room holds three critical victims"
    );
    assert_eq!(right.max_critical_node.as_deref(), Some("I4A"));
    // The stats JSON has the documented keys.
    let v = serde_json::to_value(default_map("left").stats()).unwrap();
    for k in ["region", "nodes", "edges", "victims", "rubble", "m1_max"] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
}

/// `RubbleCount::Thesis` gives the thesis's rubble per third (section
/// 4.3.2), and the full building the sum of the thirds, node by node.
#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn thesis_rubble_counts() {
    use usar_core::graph::{RubbleCount, THESIS_RUBBLE};
    let opts = BuildOptions {
        rubble: RubbleCount::Thesis,
        ..BuildOptions::default()
    };
    let got: Vec<(String, u32, usize)> = GRAPH_REGIONS
        .iter()
        .map(|r| {
            let s = map("saturn-a", r, &opts).stats();
            (s.region, s.rubble, s.rubble_nodes)
        })
        .collect();
    let want = [
        ("left", 19, 12),
        ("middle", 22, 13),
        ("right", 15, 13),
        ("full", 56, 38),
    ];
    for (g, w) in got.iter().zip(want) {
        assert_eq!((g.0.as_str(), g.1, g.2), w);
    }
    for (i, t) in THESIS_RUBBLE.iter().enumerate() {
        assert_eq!((t.0, t.1, t.2), want[i]);
    }
    // The full building holds, node by node, what each third holds.
    let full = map("saturn-a", "full", &opts);
    for r in ["left", "middle", "right"] {
        let third = map("saturn-a", r, &opts);
        for (node, &units) in third.nodes().iter().zip(third.rubble()) {
            let l = full.node_index(&node.id).unwrap();
            assert_eq!(full.rubble()[l as usize], units, "{r} {}", node.id);
        }
    }
    // The other Saturn missions get the same counts; the training mission
    // has too little rubble, which is an error naming the field.
    for m in ["saturn-b", "saturn-c", "saturn-d"] {
        for (r, w) in GRAPH_REGIONS.iter().zip(want) {
            let s = map(m, r, &opts).stats();
            assert_eq!((s.rubble, s.rubble_nodes), (w.1, w.2), "{m} {r}");
        }
    }
    let err = GraphMap::build(&Catalog::builtin(), "training", "left", &opts).unwrap_err();
    assert!(err.to_string().contains("field `rubble`"), "{err}");
    // Without the catalog a region the thesis does not count is an error
    // naming the field.
    let cat = Catalog::builtin();
    let err = GraphMap::from_parts(
        &cat.building,
        cat.mission("saturn-a").unwrap(),
        cat.region("full").unwrap(),
        &opts,
    )
    .unwrap_err();
    assert!(err.to_string().contains("field `rubble`"), "{err}");
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn bad_names_are_errors() {
    let cat = Catalog::builtin();
    let err = GraphMap::build(&cat, "saturn-z", "left", &BuildOptions::default()).unwrap_err();
    assert!(
        err.to_string().contains("unknown mission `saturn-z`"),
        "{err}"
    );
    let err = GraphMap::build(&cat, "saturn-a", "nowhere", &BuildOptions::default()).unwrap_err();
    assert!(
        err.to_string().contains("unknown region `nowhere`"),
        "{err}"
    );
    // The grid's top-left crop cuts every room it touches: no graph there.
    let err = GraphMap::build(&cat, "saturn-a", "top-left", &BuildOptions::default()).unwrap_err();
    assert!(matches!(err, GraphError::EmptyRegion { .. }), "{err}");
    let bad = EnvConfig {
        roles: vec![],
        ..EnvConfig::default()
    };
    let err = GraphEnv::new(default_map("left"), bad, 0).unwrap_err();
    assert!(err.to_string().contains("roles"), "{err}");
    let bad = EnvConfig {
        max_steps: 0,
        ..EnvConfig::default()
    };
    assert!(GraphEnv::new(default_map("left"), bad, 0).is_err());
}

#[cfg(not(target_arch = "wasm32"))]
mod native {
    use super::*;
    use proptest::prelude::*;
    use rand::{Rng, RngExt};
    use usar_core::catalog::MISSION_IDS;
    use usar_core::graph::policy::{self, GreedyPolicy, Knowledge, RandomPolicy};
    use usar_core::graph::{Action, EventKind, NodeIdx, Randomize, RubbleCount, StepError, VecEnv};
    use usar_core::map::VictimType;
    use usar_core::role::Role;
    use usar_core::seed;

    /// Victims by type: in nodes (unstabilized + stabilized) + carried + evacuated.
    fn accounted(e: &GraphEnv) -> [u32; 3] {
        let mut c = [0u32; 3];
        for v in 0..e.n_nodes() as NodeIdx {
            let (u, s) = (e.unstabilized(v), e.stabilized(v));
            for (t, ct) in c.iter_mut().enumerate() {
                *ct += (u[t] + s[t]) as u32;
            }
        }
        for a in 0..e.n_agents() {
            if let Some(t) = e.carrying(a) {
                c[t.index()] += 1;
            }
        }
        for (ct, ev) in c.iter_mut().zip(e.stats().evacuated) {
            *ct += ev;
        }
        c
    }

    fn random_valid(e: &GraphEnv, rng: &mut seed::SimRng) -> Vec<u32> {
        (0..e.n_agents())
            .map(|a| policy::sample_mask(e.mask(a), rng))
            .collect()
    }

    #[test]
    fn every_mission_builds_on_every_region() {
        let cat = Catalog::builtin();
        for m in MISSION_IDS {
            let mut victims = 0;
            for r in ["left", "middle", "right"] {
                let g = GraphMap::build(&cat, m, r, &BuildOptions::default()).unwrap();
                assert!(g.dropped().is_empty(), "{m} {r}: {:?}", g.dropped());
                victims += g.victims().len();
            }
            let full = GraphMap::build(&cat, m, "full", &BuildOptions::default()).unwrap();
            assert_eq!(victims, full.victims().len(), "{m}");
            assert_eq!(
                full.victims().len(),
                cat.mission(m).unwrap().victims.len(),
                "{m}"
            );
            for rule in [
                RubbleCount::Separating,
                RubbleCount::Piles,
                RubbleCount::Blocks,
            ] {
                let opts = BuildOptions {
                    rubble: rule,
                    ..BuildOptions::default()
                };
                GraphMap::build(&cat, m, "full", &opts).unwrap();
            }
        }
        let blocks = map(
            "saturn-a",
            "full",
            &BuildOptions {
                rubble: RubbleCount::Blocks,
                ..BuildOptions::default()
            },
        );
        // Blocks are capped at 255 per node; Saturn A has 951 blocks in all.
        let total: u32 = blocks.rubble().iter().map(|&r| r as u32).sum();
        assert_eq!(total, 951);
    }

    /// Every masked-in action steps Ok and does what it says; every masked-out
    /// action is an error and changes nothing. Checked for every agent and every
    /// action index along random rollouts, on several configs.
    #[test]
    fn masks_allow_exactly_the_possible_actions() {
        let configs = [
            EnvConfig::default(),
            EnvConfig {
                all_roles_carry: true,
                randomize: Randomize::Victims,
                ..EnvConfig::default()
            },
            EnvConfig {
                roles: vec![Role::Medic, Role::Medic, Role::Engineer, Role::Transporter],
                randomize: Randomize::Fixed,
                max_steps: 60,
                ..EnvConfig::default()
            },
        ];
        let opts = [
            BuildOptions::default(),
            BuildOptions {
                hallway_segment_m: Some(15),
                zones_as_nodes: true,
                rubble: RubbleCount::Piles,
            },
        ];
        let mut rng = seed::rng(123);
        for (ci, cfg) in configs.iter().enumerate() {
            for o in &opts {
                for region in ["left", "right"] {
                    let m = map("saturn-a", region, o);
                    let mut e = GraphEnv::new(Arc::clone(&m), cfg.clone(), ci as u64).unwrap();
                    let g = e.n_nodes();
                    let still = Action::Still.index(g);
                    for _ in 0..120 {
                        for a in 0..e.n_agents() {
                            for act in 0..e.n_actions() as u32 {
                                let mut joint = vec![still; e.n_agents()];
                                joint[a] = act;
                                let mut trial = e.clone();
                                let before = trial.state_hash();
                                let allowed = e.mask(a)[act as usize] == 1;
                                match trial.step(&joint) {
                                    Ok(_) => {
                                        assert!(
                                            allowed,
                                            "cfg {ci} {region}: agent {a} action {act} stepped but is masked out"
                                        );
                                        match Action::from_index(act, g).unwrap() {
                                            Action::Move(to) => assert_eq!(trial.agent_node(a), to),
                                            Action::Still => {}
                                            _ => assert_eq!(
                                                trial.events().len(),
                                                1,
                                                "cfg {ci} {region}: agent {a} action {act} was allowed but did nothing"
                                            ),
                                        }
                                    }
                                    Err(err) => {
                                        assert!(
                                            !allowed,
                                            "cfg {ci} {region}: agent {a} action {act} is masked in but failed: {err}"
                                        );
                                        assert_eq!(trial.state_hash(), before);
                                        assert_eq!(trial.step_count(), e.step_count());
                                    }
                                }
                            }
                        }
                        let joint = random_valid(&e, &mut rng);
                        if e.step(&joint).unwrap().done {
                            e.reset(rng.next_u64());
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn invariants_hold_under_random_play() {
        for region in GRAPH_REGIONS {
            let m = default_map(region);
            for cfg in [
                EnvConfig::default(),
                EnvConfig {
                    all_roles_carry: true,
                    ..EnvConfig::default()
                },
            ] {
                let mut e = GraphEnv::new(Arc::clone(&m), cfg.clone(), 5).unwrap();
                let mut rng = seed::rng(99);
                for episode in 0..6u64 {
                    e.reset(seed::child_seed(17, episode));
                    let initial = e.initial_victims();
                    assert_eq!(initial.iter().sum::<u32>() as usize, m.victims().len());
                    let (mut m1, mut reward, mut evac) = (0u32, 0.0f64, [0u32; 3]);
                    let mut steps = 0;
                    loop {
                        let out = e.step(&random_valid(&e, &mut rng)).unwrap();
                        steps += 1;
                        for ev in e.events() {
                            reward += ev.reward as f64;
                            m1 += ev.points;
                            if let EventKind::Evacuated(t) = ev.kind {
                                evac[t.index()] += 1;
                                assert_eq!(ev.points, m.points(t));
                            } else {
                                assert_eq!(ev.points, 0);
                            }
                        }
                        assert!(
                            (out.reward as f64
                                - e.events().iter().map(|ev| ev.reward as f64).sum::<f64>())
                            .abs()
                                < 1e-6
                        );
                        assert_eq!(accounted(&e), initial, "victims are conserved");
                        assert_eq!(e.stats().m1, m1, "M1 equals the sum of evacuation events");
                        assert_eq!(e.stats().evacuated, evac);
                        for a in 0..e.n_agents() {
                            assert!((e.agent_node(a) as usize) < e.n_nodes());
                        }
                        if out.done {
                            assert!(out.terminated || steps == cfg.max_steps);
                            break;
                        }
                    }
                    assert!((e.stats().total_reward as f64 - reward).abs() < 1e-3);
                    // A finished episode refuses further steps.
                    let still = vec![Action::Still.index(e.n_nodes()); e.n_agents()];
                    assert!(matches!(e.step(&still), Err(StepError::EpisodeOver { .. })));
                    assert!(e.masks().iter().all(|&v| v == 0));
                }
            }
        }
    }

    #[test]
    fn episodes_are_reproducible_from_their_seed() {
        let m = default_map("full");
        let run = |seed_: u64| {
            let mut e = GraphEnv::new(Arc::clone(&m), EnvConfig::default(), seed_).unwrap();
            let mut obs = e.new_obs();
            let mut rng = seed::rng(e.seeds().agents[0]);
            let mut trace = vec![e.state_hash()];
            let mut obs_sum = 0.0f64;
            while !e.is_done() {
                e.step(&random_valid(&e, &mut rng)).unwrap();
                e.observe(&mut obs);
                trace.push(e.state_hash());
                obs_sum += obs
                    .graph
                    .iter()
                    .chain(&obs.state_graph)
                    .map(|&v| v as f64)
                    .sum::<f64>();
            }
            (trace, obs_sum.to_bits(), e.stats().clone())
        };
        assert_eq!(run(42), run(42));
        assert_ne!(run(42).0, run(43).0);
    }

    #[test]
    fn randomization_levels() {
        let m = default_map("full");
        let fixed = EnvConfig {
            randomize: Randomize::Fixed,
            ..EnvConfig::default()
        };
        let victims_only = EnvConfig {
            randomize: Randomize::Victims,
            ..EnvConfig::default()
        };
        let mut f = GraphEnv::new(Arc::clone(&m), fixed, 1).unwrap();
        let mut f2 = f.clone();
        f2.reset(2);
        let mut v = GraphEnv::new(Arc::clone(&m), victims_only, 1).unwrap();
        let mut c = GraphEnv::new(Arc::clone(&m), EnvConfig::default(), 1).unwrap();
        let per_node = |e: &GraphEnv| -> Vec<[u8; 3]> {
            (0..e.n_nodes() as NodeIdx)
                .map(|n| e.unstabilized(n))
                .collect()
        };
        let totals = |e: &GraphEnv| -> (u32, Vec<u8>) {
            let mut r: Vec<u8> = (0..e.n_nodes() as NodeIdx).map(|n| e.rubble(n)).collect();
            r.sort_unstable();
            (
                per_node(e)
                    .iter()
                    .map(|u| u.iter().map(|&x| x as u32).sum::<u32>())
                    .sum(),
                r,
            )
        };
        // Fixed: the map's contents, whatever the seed.
        assert_eq!(per_node(&f), per_node(&f2));
        for (n, &r) in m.rubble().iter().enumerate() {
            assert_eq!(f.rubble(n as NodeIdx), r);
        }
        // Victims: same places (counts per node), types shuffled.
        let count_per_node =
            |e: &GraphEnv| -> Vec<u8> { per_node(e).iter().map(|u| u.iter().sum()).collect() };
        let mut differs = false;
        for s in 0..10 {
            v.reset(s);
            assert_eq!(count_per_node(&v), count_per_node(&f));
            assert_eq!(v.initial_victims(), f.initial_victims());
            differs |= per_node(&v) != per_node(&f);
        }
        assert!(differs);
        // Contents: nodes permuted, multisets kept, zones fixed.
        for s in 0..10 {
            c.reset(s);
            assert_eq!(totals(&c), totals(&f));
            assert_eq!(c.initial_victims(), f.initial_victims());
            for n in 0..c.n_nodes() as NodeIdx {
                assert_eq!(c.zones(n), m.zones()[n as usize]);
            }
        }
        f.reset(5);
        assert_eq!(per_node(&f), per_node(&f2));
    }

    /// What one layout of an episode holds, node by node: (unstabilized
    /// victims, rubble, zones).
    fn layout(e: &GraphEnv) -> Vec<([u8; 3], u8, [u8; 3])> {
        (0..e.n_nodes() as NodeIdx)
            .map(|n| (e.unstabilized(n), e.rubble(n), e.zones(n)))
            .collect()
    }

    /// `all` and `independent` move the zones too (thesis 4.1.3): the
    /// placement is valid (victims, rubble and zones are permuted over the
    /// region's nodes, so every type keeps its zone and M1 max is reachable),
    /// reproducible from the seed, and different seeds give different layouts.
    #[test]
    fn zones_randomized_with_contents() {
        let cfg = |randomize| EnvConfig {
            randomize,
            ..EnvConfig::default()
        };
        for region in GRAPH_REGIONS {
            let m = default_map(region);
            let fixed = GraphEnv::new(Arc::clone(&m), cfg(Randomize::Fixed), 0).unwrap();
            let mut base = layout(&fixed);
            base.sort_unstable();
            let multiset = |l: &[([u8; 3], u8, [u8; 3])]| {
                let mut v: Vec<[u8; 3]> = l.iter().map(|x| x.0).collect();
                let mut r: Vec<u8> = l.iter().map(|x| x.1).collect();
                let mut z: Vec<[u8; 3]> = l.iter().map(|x| x.2).collect();
                v.sort_unstable();
                r.sort_unstable();
                z.sort_unstable();
                (v, r, z)
            };
            for level in [Randomize::All, Randomize::Independent] {
                let mut e = GraphEnv::new(Arc::clone(&m), cfg(level), 0).unwrap();
                let mut layouts = Vec::new();
                let mut zones_moved = false;
                for s in 0..12u64 {
                    e.reset(s);
                    let l = layout(&e);
                    assert_eq!(multiset(&l), multiset(&base), "{region} {level:?}");
                    if level == Randomize::All {
                        // A node's victims, rubble and zones move together.
                        let mut sorted = l.clone();
                        sorted.sort_unstable();
                        assert_eq!(sorted, base, "{region}: contents stay together");
                    }
                    for t in 0..3 {
                        let victims: u32 = l.iter().map(|x| x.0[t] as u32).sum();
                        let zones: u32 = l.iter().map(|x| x.2[t] as u32).sum();
                        assert!(victims == 0 || zones > 0, "{region}: type {t} has a zone");
                    }
                    assert_eq!(e.initial_victims(), fixed.initial_victims());
                    zones_moved |= (0..m.n_nodes()).any(|n| l[n].2 != m.zones()[n]);
                    // Reproducible from the seed.
                    let again = GraphEnv::new(Arc::clone(&m), cfg(level), s).unwrap();
                    assert_eq!(layout(&again), l);
                    assert_eq!(again.state_hash(), e.state_hash());
                    layouts.push(l);
                }
                assert!(zones_moved, "{region} {level:?}: zones move");
                layouts.sort_unstable();
                layouts.dedup();
                assert!(
                    layouts.len() >= 10,
                    "{region} {level:?}: seeds give different layouts"
                );
            }
            // Under `independent` a node's rubble and zones are no longer tied
            // to its victims in some episode.
            let mut e = GraphEnv::new(Arc::clone(&m), cfg(Randomize::Independent), 0).unwrap();
            let split = (0..12u64).any(|s| {
                e.reset(s);
                let mut l = layout(&e);
                l.sort_unstable();
                l != base
            });
            assert!(split, "{region}: independent permutations");
        }
        // The greedy team finds moved zones by exploring and still rescues
        // everyone in the left region.
        let m = default_map("left");
        let ev = policy::evaluate(
            &m,
            &cfg(Randomize::All),
            &mut GreedyPolicy::new(Knowledge::Observed),
            10,
            3,
        )
        .unwrap();
        assert_eq!(ev.m1_mean, m.m1_max() as f64);
    }

    /// Per-agent rewards (equation 4.13): under `own` each event's reward goes
    /// to the agent that acted (cleaning to the engineer, stabilizing to the
    /// medic, picking up and evacuating to the carrier), the helper of a
    /// critical victim earns nothing, and the agents' rewards add up to the
    /// team reward; under `shared` every agent gets the team reward.
    #[test]
    fn per_agent_rewards() {
        use usar_core::graph::AgentRewards;
        use usar_core::graph::policy::TeamPolicy;
        for region in ["left", "right"] {
            let m = default_map(region);
            for (mode, carry) in [
                (AgentRewards::Own, false),
                (AgentRewards::Own, true),
                (AgentRewards::Shared, false),
            ] {
                let cfg = EnvConfig {
                    agent_rewards: mode,
                    all_roles_carry: carry,
                    ..EnvConfig::default()
                };
                let mut e = GraphEnv::new(Arc::clone(&m), cfg, 3).unwrap();
                let mut greedy = GreedyPolicy::new(Knowledge::Oracle);
                let mut rng = seed::rng(7);
                let mut actions = vec![0u32; 3];
                let mut earned_by = [[0.0f64; 3]; 3]; // [agent][clean, stabilize, carry]
                for episode in 0..4u64 {
                    e.reset(seed::child_seed(5, episode));
                    greedy.reset(&e);
                    let mut totals = [0.0f64; 3];
                    assert!(e.agent_rewards().iter().all(|&r| r == 0.0));
                    while !e.is_done() {
                        // Mostly greedy, sometimes random, so that every kind of
                        // event happens and not always to the same agent.
                        if rng.random_range(0..4u32) == 0 {
                            actions = random_valid(&e, &mut rng);
                        } else {
                            greedy.act(&e, &mut actions);
                        }
                        let out = e.step(&actions).unwrap();
                        assert_eq!(out.agent_rewards(), e.agent_rewards());
                        assert_eq!(out.agent_rewards().len(), 3);
                        let mut own = [0.0f32; 3];
                        for ev in e.events() {
                            own[ev.agent as usize] += ev.reward;
                            let role = e.role(ev.agent as usize);
                            let k = match ev.kind {
                                EventKind::RubbleCleared => {
                                    assert_eq!(role, Role::Engineer);
                                    0
                                }
                                EventKind::Stabilized(_) => {
                                    assert_eq!(role, Role::Medic);
                                    1
                                }
                                EventKind::PickedUp(_) | EventKind::Evacuated(_) => 2,
                            };
                            earned_by[ev.agent as usize][k] += ev.reward as f64;
                        }
                        match mode {
                            AgentRewards::Own => {
                                assert_eq!(out.agent_rewards(), &own[..]);
                                let sum: f32 = out.agent_rewards().iter().sum();
                                assert_eq!(sum, out.reward);
                            }
                            AgentRewards::Shared => {
                                assert!(out.agent_rewards().iter().all(|&r| r == out.reward));
                            }
                        }
                        for (t, &r) in totals.iter_mut().zip(out.agent_rewards()) {
                            *t += r as f64;
                        }
                    }
                    for (a, t) in totals.iter().enumerate() {
                        assert!((e.episode_agent_rewards()[a] as f64 - t).abs() < 1e-3);
                    }
                }
                if mode == AgentRewards::Own {
                    // The engineer (0) earned by cleaning, the medic (1) by
                    // stabilizing, and without all_roles_carry only the
                    // transporter (2) by carrying.
                    assert!(
                        earned_by[0][0] > 0.0 && earned_by[1][1] > 0.0 && earned_by[2][2] > 0.0
                    );
                    if !carry {
                        assert_eq!(earned_by[0][2] + earned_by[1][2], 0.0);
                    }
                }
            }
        }
    }

    #[test]
    fn vec_env_auto_resets_and_is_deterministic() {
        let m = default_map("middle");
        let cfg = EnvConfig {
            max_steps: 25,
            ..EnvConfig::default()
        };
        let run = || {
            let mut v = VecEnv::new(&m, &cfg, 8, 2024, true).unwrap();
            let mut rng = seed::rng(1);
            let n = 3;
            let mut actions = vec![0u32; 8 * n];
            let mut dones = 0;
            let mut hashes = Vec::new();
            for _ in 0..60 {
                for (i, e) in v.envs().iter().enumerate() {
                    for a in 0..n {
                        actions[i * n + a] = policy::sample_valid(e, a, &mut rng);
                    }
                }
                v.step(&actions).unwrap();
                dones += v.dones().iter().filter(|&&d| d == 1).count();
                hashes.push(v.envs().iter().map(|e| e.state_hash()).collect::<Vec<_>>());
                // Buffers hold the current (possibly new-episode) observation.
                for (i, e) in v.envs().iter().enumerate() {
                    let l = v.shapes().lens();
                    assert_eq!(&v.masks()[i * l[3]..(i + 1) * l[3]], e.masks());
                    assert!(!e.is_done());
                }
            }
            assert_eq!(dones, 8 * 2, "every env finished two 25-step episodes");
            assert!(v.finished(0).is_some());
            hashes
        };
        assert_eq!(run(), run());
        // Without auto-reset, a finished environment must be reset explicitly.
        let mut v = VecEnv::new(&m, &cfg, 2, 1, false).unwrap();
        let still = vec![Action::Still.index(m.n_nodes()); 6];
        for _ in 0..25 {
            v.step(&still).unwrap();
        }
        assert_eq!(v.dones(), &[1, 1]);
        let err = v.step(&still).unwrap_err();
        assert_eq!(err.env, Some(0));
        v.reset_all();
        v.step(&still).unwrap();
    }

    #[test]
    fn baselines_order_and_greedy_solves_the_regions() {
        let cfg = EnvConfig::default();
        for region in ["left", "right"] {
            let m = default_map(region);
            let random = policy::evaluate(&m, &cfg, &mut RandomPolicy::new(), 10, 3).unwrap();
            let greedy =
                policy::evaluate(&m, &cfg, &mut GreedyPolicy::new(Knowledge::Observed), 10, 3)
                    .unwrap();
            let oracle =
                policy::evaluate(&m, &cfg, &mut GreedyPolicy::new(Knowledge::Oracle), 10, 3)
                    .unwrap();
            assert!(random.m1_mean < greedy.m1_mean);
            assert!(greedy.m1_mean <= oracle.m1_mean + 1e-9);
            assert_eq!(
                greedy.m1_mean,
                m.m1_max() as f64,
                "{region}: {:?}",
                greedy.m1
            );
            assert!(greedy.steps_mean < cfg.max_steps as f64);
        }
    }

    #[test]
    fn critical_victims_need_a_second_agent_in_the_node() {
        // The right region's I4A holds three critical victims.
        let m = default_map("right");
        let i4a = m.node_index("I4A").unwrap();
        let cfg = EnvConfig {
            randomize: Randomize::Fixed,
            max_steps: 2000,
            ..EnvConfig::default()
        };
        let mut e = GraphEnv::new(Arc::clone(&m), cfg, 3).unwrap();
        assert_eq!(e.unstabilized(i4a), [0, 0, 3]);
        let g = e.n_nodes();
        let still = Action::Still.index(g);
        // Walk an agent along shortest paths to `to`, the others still.
        let walk = |e: &mut GraphEnv, a: usize, to: NodeIdx| {
            while e.agent_node(a) != to {
                let mut j = vec![still; 3];
                j[a] = m.next_hop(e.agent_node(a), to) as u32;
                e.step(&j).unwrap();
            }
        };
        // The engineer clears I4A first if it holds rubble.
        walk(&mut e, 0, i4a);
        while e.rubble(i4a) > 0 {
            e.step(&[Action::Clean.index(g), still, still]).unwrap();
        }
        let away = m.neighbours(i4a)[0];
        walk(&mut e, 0, away);
        walk(&mut e, 2, away);
        walk(&mut e, 1, i4a);
        assert_eq!(e.agents_at(i4a), 1);
        let err = e
            .step(&[still, Action::Stabilize.index(g), still])
            .unwrap_err();
        assert!(err.to_string().contains("critical_players"), "{err}");
        walk(&mut e, 2, i4a);
        e.step(&[still, Action::Stabilize.index(g), still]).unwrap();
        assert_eq!(e.stabilized(i4a), [0, 0, 1]);
        assert_eq!(e.events()[0].kind, EventKind::Stabilized(VictimType::C));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        /// Arbitrary action indices (valid or not): invalid joint actions are
        /// rejected without a change, valid ones keep the invariants.
        #[test]
        fn arbitrary_actions_never_break_the_state(seed_ in any::<u64>(), raw in prop::collection::vec(0u32..120, 3 * 150)) {
            let m = default_map("left");
            let mut e = GraphEnv::new(Arc::clone(&m), EnvConfig::default(), seed_).unwrap();
            let mut rng = seed::rng(seed_);
            for joint in raw.chunks(3) {
                let before = e.state_hash();
                let valid = (0..3).all(|a| (joint[a] as usize) < e.n_actions() && e.mask(a)[joint[a] as usize] == 1);
                match e.step(joint) {
                    Ok(out) => {
                        prop_assert!(valid);
                        if out.done { e.reset(rng.random::<u64>()); }
                    }
                    Err(_) => {
                        prop_assert!(!valid);
                        prop_assert_eq!(e.state_hash(), before);
                        // Keep the episode moving with a valid joint action.
                        let j = random_valid(&e, &mut rng);
                        if e.step(&j).unwrap().done { e.reset(rng.next_u64()); }
                    }
                }
                prop_assert_eq!(accounted(&e), e.initial_victims());
            }
        }
    }
}
