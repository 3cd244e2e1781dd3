//! Baseline teams for the graph environment and their evaluation.
//!
//! * [`RandomPolicy`]: every agent picks uniformly among its valid actions
//!   (from the action mask), with its own generator seeded from the episode's
//!   agent seed.
//! * [`GreedyPolicy`]: a hand-written team that moves on shortest paths and
//!   acts on what it knows ([`Knowledge`]: what the team has seen, exploring
//!   the nearest unknown nodes, or the global state as an oracle). The
//!   medic goes to the nearest node with unstabilized victims (rubble-free ones
//!   first) and stabilizes; when it waits at a critical victim, the nearest
//!   free teammate comes to help. The engineer clears rubble where the medic is
//!   heading, then rubble on victims, then rubble on zones, then any rubble.
//!   The transporter picks up stabilized victims and carries each to the
//!   nearest zone of its type.
//!
//! [`evaluate`] runs a policy for a number of episodes and reports mean M1 with
//! a 95% confidence interval.

use super::build::{GraphError, GraphMap, NodeIdx};
use super::env::{
    ACT_CLEAN, ACT_EVACUATE, ACT_PICK, ACT_STABILIZE, ACT_STILL, EnvConfig, GraphEnv, Obs,
};
use crate::role::Role;
use crate::seed::{self, SimRng, child_seed, stream};
use crate::stats::mean_ci95;
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// A team policy: one action per agent each step.
pub trait TeamPolicy {
    fn name(&self) -> &'static str;
    /// Called at the start of every episode (after the environment's reset).
    fn reset(&mut self, env: &GraphEnv);
    /// Writes one valid action per agent into `actions`.
    fn act(&mut self, env: &GraphEnv, actions: &mut [u32]);
}

/// The seed of agent `i`'s stream for an episode (the recorded agent seeds for
/// the first three agents).
fn agent_seed(env: &GraphEnv, i: usize) -> u64 {
    let s = env.seeds();
    s.agents
        .get(i)
        .copied()
        .unwrap_or_else(|| child_seed(s.parent, stream::AGENT + i as u64))
}

/// Uniformly random valid actions.
#[derive(Clone, Debug, Default)]
pub struct RandomPolicy {
    rngs: Vec<SimRng>,
}

impl RandomPolicy {
    pub fn new() -> RandomPolicy {
        RandomPolicy::default()
    }
}

/// A uniformly random set entry of `mask` (which always has `still` set).
pub fn sample_mask(mask: &[u8], rng: &mut SimRng) -> u32 {
    let count: u32 = mask.iter().map(|&m| m as u32).sum();
    let mut k = rng.random_range(0..count.max(1));
    for (i, &m) in mask.iter().enumerate() {
        if m != 0 {
            if k == 0 {
                return i as u32;
            }
            k -= 1;
        }
    }
    (mask.len() - 1) as u32
}

/// A uniformly random valid action of agent `a`: the same draw as
/// [`sample_mask`] on `env.mask(a)`, without scanning the navigation part
/// (the valid moves are exactly the neighbours, in ascending order).
#[inline]
pub fn sample_valid(env: &GraphEnv, a: usize, rng: &mut SimRng) -> u32 {
    let g = env.n_nodes();
    let nb = env.map().neighbours(env.agent_node(a));
    let special = &env.mask(a)[g..];
    let count = nb.len() as u32 + special.iter().map(|&m| m as u32).sum::<u32>();
    let mut k = rng.random_range(0..count.max(1));
    if (k as usize) < nb.len() {
        return nb[k as usize] as u32;
    }
    k -= nb.len() as u32;
    for (i, &m) in special.iter().enumerate() {
        if m != 0 {
            if k == 0 {
                return (g + i) as u32;
            }
            k -= 1;
        }
    }
    (g + ACT_STILL) as u32
}

/// Steps `env` `steps` times with uniformly random valid actions drawn from
/// `rng`, writing `obs` after every step when given and starting a new
/// episode (seeded from `rng`) whenever one ends. Returns the summed reward.
/// This is the loop `usar bench graph` and the criterion bench time.
pub fn random_rollout(
    env: &mut GraphEnv,
    mut obs: Option<&mut Obs>,
    rng: &mut SimRng,
    steps: u64,
) -> f64 {
    let mut actions = [0u32; super::env::MAX_AGENTS];
    let n = env.n_agents();
    let mut total = 0.0f64;
    for _ in 0..steps {
        for (a, act) in actions.iter_mut().enumerate().take(n) {
            *act = sample_valid(env, a, rng);
        }
        let out = env
            .step(&actions[..n])
            .expect("actions drawn from the masks are valid");
        total += out.reward as f64;
        if out.done {
            env.reset(rng.next_u64());
        }
        if let Some(o) = obs.as_deref_mut() {
            env.observe(o);
        }
    }
    total
}

impl TeamPolicy for RandomPolicy {
    fn name(&self) -> &'static str {
        "random"
    }

    fn reset(&mut self, env: &GraphEnv) {
        self.rngs = (0..env.n_agents())
            .map(|i| seed::rng(agent_seed(env, i)))
            .collect();
    }

    fn act(&mut self, env: &GraphEnv, actions: &mut [u32]) {
        if self.rngs.len() != env.n_agents() {
            self.reset(env);
        }
        for (a, act) in actions.iter_mut().enumerate() {
            *act = sample_valid(env, a, &mut self.rngs[a]);
        }
    }
}

/// What the greedy team knows about the nodes' contents.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Knowledge {
    /// Every node's true contents (the global state).
    Oracle,
    /// What the team has seen: a node's victims and rubble are known once an
    /// agent has stood in it (the team shares its observations; the last seen
    /// contents are remembered). Zones are known from the map, unless the
    /// randomization level moves them ([`Randomize::moves_zones`](super::Randomize::moves_zones)):
    /// then they too are known once seen. Unknown nodes are explored, nearest
    /// first.
    Observed,
}

/// The greedy heuristic team (see the module documentation).
#[derive(Clone, Debug)]
pub struct GreedyPolicy {
    pub knowledge: Knowledge,
    target: Vec<Option<NodeIdx>>,
    helper: Vec<Option<NodeIdx>>,
    known: Vec<bool>,
    unstab: Vec<[u8; 3]>,
    stab: Vec<[u8; 3]>,
    rubble: Vec<u8>,
    zones: Vec<[u8; 3]>,
    claimed: Vec<bool>,
}

impl GreedyPolicy {
    pub fn new(knowledge: Knowledge) -> GreedyPolicy {
        GreedyPolicy {
            knowledge,
            target: Vec::new(),
            helper: Vec::new(),
            known: Vec::new(),
            unstab: Vec::new(),
            stab: Vec::new(),
            rubble: Vec::new(),
            zones: Vec::new(),
            claimed: Vec::new(),
        }
    }

    fn observe(&mut self, env: &GraphEnv) {
        let g = env.n_nodes();
        let see = |p: &mut GreedyPolicy, v: NodeIdx| {
            let i = v as usize;
            p.known[i] = true;
            p.unstab[i] = env.unstabilized(v);
            p.stab[i] = env.stabilized(v);
            p.rubble[i] = env.rubble(v);
            p.zones[i] = env.zones(v);
        };
        match self.knowledge {
            Knowledge::Oracle => {
                for v in 0..g as NodeIdx {
                    see(self, v);
                }
            }
            Knowledge::Observed => {
                for a in 0..env.n_agents() {
                    see(self, env.agent_node(a));
                }
            }
        }
    }
}

/// The nearest node satisfying `pred` (ties: lowest index).
fn nearest(map: &GraphMap, from: NodeIdx, pred: impl Fn(NodeIdx) -> bool) -> Option<NodeIdx> {
    (0..map.n_nodes() as NodeIdx)
        .filter(|&n| pred(n))
        .min_by_key(|&n| (map.dist(from, n), n))
}

fn sum3(v: [u8; 3]) -> u32 {
    v.iter().map(|&x| x as u32).sum()
}

impl TeamPolicy for GreedyPolicy {
    fn name(&self) -> &'static str {
        match self.knowledge {
            Knowledge::Oracle => "greedy_oracle",
            Knowledge::Observed => "greedy",
        }
    }

    fn reset(&mut self, env: &GraphEnv) {
        let (n, g) = (env.n_agents(), env.n_nodes());
        self.target = vec![None; n];
        self.helper = vec![None; n];
        self.known = vec![false; g];
        self.unstab = vec![[0; 3]; g];
        self.stab = vec![[0; 3]; g];
        self.rubble = vec![0; g];
        // Zones that stay where the map has them are part of the known
        // building; zones that move are found like victims.
        self.zones = (0..g as NodeIdx)
            .map(|v| {
                if self.knowledge == Knowledge::Oracle || !env.config().randomize.moves_zones() {
                    env.zones(v)
                } else {
                    [0; 3]
                }
            })
            .collect();
        self.claimed = vec![false; g];
    }

    // Agents index several per-agent arrays at once.
    #[allow(clippy::needless_range_loop)]
    fn act(&mut self, env: &GraphEnv, actions: &mut [u32]) {
        let n = env.n_agents();
        if self.target.len() != n || self.known.len() != env.n_nodes() {
            self.reset(env);
        }
        self.observe(env);
        let map = env.map();
        let g = env.n_nodes();
        let special = |k: usize| (g + k) as u32;
        let still = special(ACT_STILL);
        let toward = |from: NodeIdx, to: Option<NodeIdx>| match to {
            Some(t) if t != from => map.next_hop(from, t) as u32,
            _ => still,
        };
        let can = |a: usize, k: usize| env.mask(a)[g + k] == 1;
        self.target.fill(None);
        self.helper.fill(None);
        self.claimed.fill(false);
        let (known, unstab, stab, rubble, zones) = (
            &self.known,
            &self.unstab,
            &self.stab,
            &self.rubble,
            &self.zones,
        );
        let claimed = &mut self.claimed;
        // The nearest unknown node nobody else is exploring.
        let mut explore = |from: NodeIdx| {
            let t = nearest(map, from, |v| !known[v as usize] && !claimed[v as usize]);
            if let Some(t) = t {
                claimed[t as usize] = true;
            }
            t
        };
        let unstab_at = |v: NodeIdx| sum3(unstab[v as usize]);
        let stab_at = |v: NodeIdx| sum3(stab[v as usize]);
        let rubble_at = |v: NodeIdx| rubble[v as usize];

        // Medics first: the others follow their targets.
        let mut waiting = Vec::new();
        for a in 0..n {
            if env.role(a) != Role::Medic {
                continue;
            }
            let here = env.agent_node(a);
            if can(a, ACT_STABILIZE) {
                actions[a] = special(ACT_STABILIZE);
                self.target[a] = Some(here);
                continue;
            }
            let t = nearest(map, here, |v| unstab_at(v) > 0 && rubble_at(v) == 0)
                .or_else(|| nearest(map, here, |v| unstab_at(v) > 0));
            self.target[a] = t;
            actions[a] = match t {
                Some(_) => toward(here, t),
                None => toward(here, explore(here)),
            };
            if t == Some(here)
                && rubble_at(here) == 0
                && unstab[here as usize][2] > 0
                && env.agents_at(here) < 2
            {
                waiting.push(here);
            }
        }
        // The nearest free teammate helps a medic waiting at a critical victim.
        for &w in &waiting {
            let h = (0..n)
                .filter(|&a| {
                    env.role(a) != Role::Medic
                        && env.carrying(a).is_none()
                        && self.helper[a].is_none()
                })
                .min_by_key(|&a| (map.dist(env.agent_node(a), w), a));
            if let Some(h) = h {
                self.helper[h] = Some(w);
            }
        }
        let medic_targets: Vec<NodeIdx> = (0..n)
            .filter(|&a| env.role(a) == Role::Medic)
            .filter_map(|a| self.target[a])
            .collect();

        for a in 0..n {
            let here = env.agent_node(a);
            match env.role(a) {
                Role::Medic => {}
                Role::Engineer => {
                    actions[a] = if can(a, ACT_CLEAN) {
                        special(ACT_CLEAN)
                    } else if let Some(w) = self.helper[a] {
                        toward(here, Some(w))
                    } else {
                        let has_rubble = |v: NodeIdx| rubble_at(v) > 0;
                        let t = nearest(map, here, |v| has_rubble(v) && medic_targets.contains(&v))
                            .or_else(|| {
                                nearest(map, here, |v| {
                                    has_rubble(v) && unstab_at(v) + stab_at(v) > 0
                                })
                            })
                            .or_else(|| {
                                nearest(map, here, |v| has_rubble(v) && sum3(zones[v as usize]) > 0)
                            })
                            .or_else(|| nearest(map, here, has_rubble))
                            .or_else(|| explore(here))
                            .or_else(|| medic_targets.first().copied());
                        toward(here, t)
                    };
                }
                Role::Transporter => {
                    actions[a] = if let Some(t) = env.carrying(a) {
                        if can(a, ACT_EVACUATE) {
                            special(ACT_EVACUATE)
                        } else {
                            let zone = |v: NodeIdx| zones[v as usize][t.index()] > 0;
                            let z = nearest(map, here, |v| zone(v) && rubble_at(v) == 0)
                                .or_else(|| nearest(map, here, zone))
                                .or_else(|| explore(here));
                            toward(here, z)
                        }
                    } else if can(a, ACT_PICK) {
                        special(ACT_PICK)
                    } else if let Some(w) = self.helper[a] {
                        toward(here, Some(w))
                    } else {
                        let t = nearest(map, here, |v| stab_at(v) > 0 && rubble_at(v) == 0)
                            .or_else(|| explore(here))
                            .or_else(|| medic_targets.first().copied());
                        toward(here, t)
                    };
                }
            }
            // Never send an invalid action (e.g. a move while the target is here).
            if env.mask(a)[actions[a] as usize] == 0 {
                actions[a] = still;
            }
        }
    }
}

/// Results of [`evaluate`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    pub policy: String,
    pub mission: String,
    pub region: String,
    pub episodes: u32,
    pub seed: u64,
    pub m1_mean: f64,
    /// Half-width of the 95% confidence interval of the mean (normal
    /// approximation, 1.96 standard errors).
    pub m1_ci95: f64,
    pub m1_std: f64,
    pub m1_max: u32,
    pub reward_mean: f64,
    pub rubble_cleared_mean: f64,
    /// By victim type A, B, C.
    pub stabilized_mean: [f64; 3],
    pub evacuated_mean: [f64; 3],
    pub steps_mean: f64,
    /// M1 of each episode.
    pub m1: Vec<u32>,
}

/// Runs `episodes` episodes (episode `k` has parent seed `child_seed(seed, k)`).
pub fn evaluate(
    map: &Arc<GraphMap>,
    cfg: &EnvConfig,
    policy: &mut dyn TeamPolicy,
    episodes: u32,
    seed: u64,
) -> Result<Evaluation, GraphError> {
    let mut env = GraphEnv::new(Arc::clone(map), cfg.clone(), child_seed(seed, 0))?;
    let mut actions = vec![0u32; env.n_agents()];
    let mut m1 = Vec::with_capacity(episodes as usize);
    let (mut reward, mut rubble, mut steps) = (Vec::new(), Vec::new(), Vec::new());
    let mut stab = [0.0f64; 3];
    let mut evac = [0.0f64; 3];
    for k in 0..episodes {
        env.reset(child_seed(seed, k as u64));
        policy.reset(&env);
        while !env.is_done() {
            policy.act(&env, &mut actions);
            env.step(&actions).map_err(|e| GraphError::Config {
                field: "policy".to_string(),
                message: format!("{} sent an invalid action: {e}", policy.name()),
            })?;
        }
        let s = env.stats();
        m1.push(s.m1);
        reward.push(s.total_reward as f64);
        rubble.push(s.rubble_cleared as f64);
        steps.push(s.steps as f64);
        for t in 0..3 {
            stab[t] += s.stabilized[t] as f64;
            evac[t] += s.evacuated[t] as f64;
        }
    }
    let m1f: Vec<f64> = m1.iter().map(|&v| v as f64).collect();
    let m1s = mean_ci95(&m1f);
    let e = episodes.max(1) as f64;
    Ok(Evaluation {
        policy: policy.name().to_string(),
        mission: map.mission.clone(),
        region: map.region.clone(),
        episodes,
        seed,
        m1_mean: m1s.mean,
        m1_ci95: m1s.ci95,
        m1_std: m1s.sd,
        m1_max: map.m1_max(),
        reward_mean: mean_ci95(&reward).mean,
        rubble_cleared_mean: mean_ci95(&rubble).mean,
        stabilized_mean: stab.map(|v| v / e),
        evacuated_mean: evac.map(|v| v / e),
        steps_mean: mean_ci95(&steps).mean,
        m1,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::catalog::Catalog;
    use crate::graph::BuildOptions;

    fn map(region: &str) -> Arc<GraphMap> {
        Arc::new(
            GraphMap::build(
                &Catalog::builtin(),
                "saturn-a",
                region,
                &BuildOptions::default(),
            )
            .unwrap(),
        )
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn greedy_beats_random_and_is_deterministic() {
        let m = map("right");
        let cfg = EnvConfig::default();
        let greedy = evaluate(&m, &cfg, &mut GreedyPolicy::new(Knowledge::Observed), 5, 1).unwrap();
        let random = evaluate(&m, &cfg, &mut RandomPolicy::new(), 5, 1).unwrap();
        assert!(
            greedy.m1_mean > random.m1_mean,
            "{} vs {}",
            greedy.m1_mean,
            random.m1_mean
        );
        assert_eq!(
            greedy,
            evaluate(&m, &cfg, &mut GreedyPolicy::new(Knowledge::Observed), 5, 1).unwrap()
        );
        let oracle = evaluate(&m, &cfg, &mut GreedyPolicy::new(Knowledge::Oracle), 5, 1).unwrap();
        assert!(oracle.m1_mean >= greedy.m1_mean);
        assert_eq!(
            random,
            evaluate(&m, &cfg, &mut RandomPolicy::new(), 5, 1).unwrap()
        );
    }
}
