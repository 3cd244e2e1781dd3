//! Many graph environments stepped in one call, with flat buffers for trainers.
//!
//! Buffers are the per-environment buffers of [`GraphEnv`](super::GraphEnv)
//! stacked along a leading axis E: `graph` E × N × G × (F + 1), `agent`
//! E × N × 6, `agent_id` E × N × N, `mask` E × N × A (`u8`), `state_graph`
//! E × G × (F + N), `state_agent` E × N × 6, `rewards` E (the team
//! reward), `agent_rewards` E × N (each agent's reward, per
//! [`EnvConfig::agent_rewards`]), `dones` E (`u8`).
//! Actions come in as a flat E × N slice.
//!
//! Seeds: environment `i`'s `k`-th episode has parent seed
//! `child_seed(child_seed(seed, i), k)`.

use super::build::{GraphError, GraphMap};
use super::env::{EnvConfig, EpisodeStats, GraphEnv, ObsMut, ObsShapes, StepError};
use crate::seed::child_seed;
use std::sync::Arc;

/// A batch of environments on one map.
#[derive(Clone, Debug)]
pub struct VecEnv {
    envs: Vec<GraphEnv>,
    seed: u64,
    episode: Vec<u64>,
    /// Reset an environment as soon as its episode ends; the buffers then hold
    /// the new episode's first observation, `dones` and `rewards` the finished step.
    pub auto_reset: bool,
    shapes: ObsShapes,
    lens: [usize; 6],
    graph: Vec<f32>,
    agent: Vec<f32>,
    agent_id: Vec<f32>,
    mask: Vec<u8>,
    state_graph: Vec<f32>,
    state_agent: Vec<f32>,
    rewards: Vec<f32>,
    agent_rewards: Vec<f32>,
    dones: Vec<u8>,
    /// Stats of each environment's last finished episode.
    finished: Vec<Option<EpisodeStats>>,
}

impl VecEnv {
    pub fn new(
        map: &Arc<GraphMap>,
        cfg: &EnvConfig,
        n_envs: usize,
        seed: u64,
        auto_reset: bool,
    ) -> Result<VecEnv, GraphError> {
        if n_envs == 0 {
            return Err(GraphError::Config {
                field: "n_envs".to_string(),
                message: "must be positive".to_string(),
            });
        }
        let envs = (0..n_envs)
            .map(|i| {
                GraphEnv::new(
                    Arc::clone(map),
                    cfg.clone(),
                    child_seed(child_seed(seed, i as u64), 0),
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        let shapes = envs[0].shapes();
        let lens = shapes.lens();
        let mut v = VecEnv {
            seed,
            episode: vec![0; n_envs],
            auto_reset,
            shapes,
            lens,
            graph: vec![0.0; n_envs * lens[0]],
            agent: vec![0.0; n_envs * lens[1]],
            agent_id: vec![0.0; n_envs * lens[2]],
            mask: vec![0; n_envs * lens[3]],
            state_graph: vec![0.0; n_envs * lens[4]],
            state_agent: vec![0.0; n_envs * lens[5]],
            rewards: vec![0.0; n_envs],
            agent_rewards: vec![0.0; n_envs * shapes.agent[0]],
            dones: vec![0; n_envs],
            finished: vec![None; n_envs],
            envs,
        };
        for i in 0..n_envs {
            v.write(i, true);
        }
        Ok(v)
    }

    fn write(&mut self, i: usize, full: bool) {
        let l = self.lens;
        let mut out = ObsMut {
            graph: &mut self.graph[i * l[0]..(i + 1) * l[0]],
            agent: &mut self.agent[i * l[1]..(i + 1) * l[1]],
            agent_id: &mut self.agent_id[i * l[2]..(i + 1) * l[2]],
            mask: &mut self.mask[i * l[3]..(i + 1) * l[3]],
            state_graph: &mut self.state_graph[i * l[4]..(i + 1) * l[4]],
            state_agent: &mut self.state_agent[i * l[5]..(i + 1) * l[5]],
        };
        if full {
            self.envs[i].write_obs_full(&mut out);
        } else {
            self.envs[i].write_obs(&mut out);
        }
    }

    pub fn n_envs(&self) -> usize {
        self.envs.len()
    }

    /// Per-environment shapes (without the leading E axis).
    pub fn shapes(&self) -> ObsShapes {
        self.shapes
    }

    pub fn envs(&self) -> &[GraphEnv] {
        &self.envs
    }

    pub fn env(&self, i: usize) -> &GraphEnv {
        &self.envs[i]
    }

    /// Starts environment `i`'s next episode.
    pub fn reset_env(&mut self, i: usize) {
        self.episode[i] += 1;
        let s = child_seed(child_seed(self.seed, i as u64), self.episode[i]);
        self.envs[i].reset(s);
        self.write(i, true);
    }

    pub fn reset_all(&mut self) {
        for i in 0..self.envs.len() {
            self.reset_env(i);
        }
    }

    /// Steps every environment with its agents' actions (`actions[i * N + a]`).
    /// All actions are checked first: on an error nothing changes. Without
    /// `auto_reset`, an environment whose episode is over must be reset first.
    pub fn step(&mut self, actions: &[u32]) -> Result<(), VecStepError> {
        let n = self.shapes.agent[0];
        if actions.len() != self.envs.len() * n {
            return Err(VecStepError {
                env: None,
                error: StepError::WrongLength {
                    expected: self.envs.len() * n,
                    got: actions.len(),
                },
            });
        }
        for (i, e) in self.envs.iter().enumerate() {
            e.validate(&actions[i * n..(i + 1) * n])
                .map_err(|error| VecStepError {
                    env: Some(i),
                    error,
                })?;
        }
        for i in 0..self.envs.len() {
            let out = self.envs[i].apply(&actions[i * n..(i + 1) * n]);
            self.rewards[i] = out.reward;
            self.agent_rewards[i * n..(i + 1) * n].copy_from_slice(out.agent_rewards());
            self.dones[i] = out.done as u8;
            if out.done {
                self.finished[i] = Some(self.envs[i].stats().clone());
                if self.auto_reset {
                    self.reset_env(i);
                    continue;
                }
            }
            self.write(i, false);
        }
        Ok(())
    }

    pub fn obs_graph(&self) -> &[f32] {
        &self.graph
    }

    pub fn obs_agent(&self) -> &[f32] {
        &self.agent
    }

    pub fn agent_ids(&self) -> &[f32] {
        &self.agent_id
    }

    pub fn masks(&self) -> &[u8] {
        &self.mask
    }

    pub fn state_graph(&self) -> &[f32] {
        &self.state_graph
    }

    pub fn state_agent(&self) -> &[f32] {
        &self.state_agent
    }

    /// The team reward of each environment's last step, E.
    pub fn rewards(&self) -> &[f32] {
        &self.rewards
    }

    /// Each agent's reward of the last step, E × N row-major
    /// (`agent_rewards()[i * N + a]`), per [`EnvConfig::agent_rewards`].
    pub fn agent_rewards(&self) -> &[f32] {
        &self.agent_rewards
    }

    pub fn dones(&self) -> &[u8] {
        &self.dones
    }

    /// Stats of environment `i`'s last finished episode, if any.
    pub fn finished(&self, i: usize) -> Option<&EpisodeStats> {
        self.finished[i].as_ref()
    }
}

/// A rejected batched step: which environment, and why.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{}{error}", env.map_or_else(String::new, |i| format!("environment {i}: ")))]
pub struct VecStepError {
    pub env: Option<usize>,
    pub error: StepError,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::catalog::Catalog;
    use crate::graph::{Action, BuildOptions, Obs};

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn batch_matches_single_environments() {
        let map = Arc::new(
            GraphMap::build(
                &Catalog::builtin(),
                "saturn-a",
                "left",
                &BuildOptions::default(),
            )
            .unwrap(),
        );
        let cfg = EnvConfig::default();
        let mut v = VecEnv::new(&map, &cfg, 3, 77, false).unwrap();
        let mut singles: Vec<GraphEnv> = (0..3)
            .map(|i| {
                GraphEnv::new(
                    Arc::clone(&map),
                    cfg.clone(),
                    child_seed(child_seed(77, i), 0),
                )
                .unwrap()
            })
            .collect();
        let g = map.n_nodes();
        for step in 0..50u32 {
            // Each agent moves to its first neighbour, or stays.
            let mut acts = Vec::new();
            for e in &singles {
                for a in 0..3 {
                    let nb = e.map().neighbours(e.agent_node(a));
                    acts.push(if step % 3 == 0 || nb.is_empty() {
                        Action::Still.index(g)
                    } else {
                        nb[(step as usize + a) % nb.len()] as u32
                    });
                }
            }
            v.step(&acts).unwrap();
            for (i, e) in singles.iter_mut().enumerate() {
                let out = e.step(&acts[i * 3..(i + 1) * 3]).unwrap();
                let o: Obs = e.new_obs();
                let l = v.shapes().lens();
                assert_eq!(&v.obs_graph()[i * l[0]..(i + 1) * l[0]], &o.graph[..]);
                assert_eq!(&v.masks()[i * l[3]..(i + 1) * l[3]], &o.mask[..]);
                assert_eq!(
                    &v.state_graph()[i * l[4]..(i + 1) * l[4]],
                    &o.state_graph[..]
                );
                assert_eq!(v.env(i).state_hash(), e.state_hash());
                assert_eq!(v.rewards()[i], out.reward);
                assert_eq!(&v.agent_rewards()[i * 3..(i + 1) * 3], out.agent_rewards());
            }
        }
        // A bad action in one environment rejects the whole batch.
        let before: Vec<u64> = v.envs().iter().map(|e| e.state_hash()).collect();
        let mut acts = vec![Action::Still.index(g); 9];
        acts[4] = Action::Clean.index(g);
        let err = v.step(&acts).unwrap_err();
        assert_eq!(err.env, Some(1));
        assert_eq!(
            before,
            v.envs().iter().map(|e| e.state_hash()).collect::<Vec<_>>()
        );
    }

    /// Random play with auto-reset, on every reward split and a level that
    /// moves zones: the batch's buffers (observations, masks, team and
    /// per-agent rewards, dones) equal environments stepped one by one and
    /// reset with the documented seeds.
    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn batch_with_auto_reset_matches_single_environments() {
        use crate::graph::{AgentRewards, Randomize, policy};
        use crate::seed;
        let map = Arc::new(
            GraphMap::build(
                &Catalog::builtin(),
                "saturn-a",
                "right",
                &BuildOptions::default(),
            )
            .unwrap(),
        );
        for (agent_rewards, randomize) in [
            (AgentRewards::Own, Randomize::Contents),
            (AgentRewards::Shared, Randomize::All),
            (AgentRewards::Own, Randomize::Independent),
        ] {
            let cfg = EnvConfig {
                max_steps: 30,
                agent_rewards,
                randomize,
                all_roles_carry: true,
                ..EnvConfig::default()
            };
            let (e_n, n) = (4usize, 3usize);
            let mut v = VecEnv::new(&map, &cfg, e_n, 5, true).unwrap();
            let mut singles: Vec<GraphEnv> = (0..e_n)
                .map(|i| {
                    GraphEnv::new(
                        Arc::clone(&map),
                        cfg.clone(),
                        child_seed(child_seed(5, i as u64), 0),
                    )
                    .unwrap()
                })
                .collect();
            let mut episode = vec![0u64; e_n];
            let mut rng = seed::rng(9);
            let mut acts = vec![0u32; e_n * n];
            let mut nonzero = 0;
            for _ in 0..100 {
                for (i, e) in singles.iter().enumerate() {
                    for a in 0..n {
                        acts[i * n + a] = policy::sample_valid(e, a, &mut rng);
                    }
                }
                v.step(&acts).unwrap();
                assert_eq!(v.agent_rewards().len(), e_n * n);
                for (i, e) in singles.iter_mut().enumerate() {
                    let out = e.step(&acts[i * n..(i + 1) * n]).unwrap();
                    assert_eq!(v.rewards()[i], out.reward);
                    assert_eq!(&v.agent_rewards()[i * n..(i + 1) * n], out.agent_rewards());
                    assert_eq!(v.dones()[i], out.done as u8);
                    nonzero += out.agent_rewards().iter().filter(|&&r| r != 0.0).count();
                    if out.done {
                        assert_eq!(v.finished(i), Some(e.stats()));
                        episode[i] += 1;
                        e.reset(child_seed(child_seed(5, i as u64), episode[i]));
                    }
                    let o: Obs = e.new_obs();
                    let l = v.shapes().lens();
                    assert_eq!(&v.obs_graph()[i * l[0]..(i + 1) * l[0]], &o.graph[..]);
                    assert_eq!(&v.obs_agent()[i * l[1]..(i + 1) * l[1]], &o.agent[..]);
                    assert_eq!(&v.masks()[i * l[3]..(i + 1) * l[3]], &o.mask[..]);
                    assert_eq!(
                        &v.state_graph()[i * l[4]..(i + 1) * l[4]],
                        &o.state_graph[..]
                    );
                    assert_eq!(v.env(i).state_hash(), e.state_hash());
                }
            }
            assert!(nonzero > 0, "some agent earned a reward");
            assert!(episode.iter().all(|&k| k >= 3), "every environment reset");
        }
    }
}
