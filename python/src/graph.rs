//! `GraphCore` (one `usar_core::graph::GraphEnv`, under `usar.GraphEnv`) and
//! `VecGraph` (a `usar_core::graph::VecEnv`, the batched API).

use crate::config::{GraphConfig, graph_config, graph_config_value, graph_error, to_py, to_value};
use crate::render;
use numpy::{
    IntoPyArray, PyArray1, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyIndexError, PyValueError};
use pyo3::prelude::*;
use std::sync::Arc;
use usar_core::catalog::Catalog;
use usar_core::graph::{
    ACT_STILL, AGENT_FEATURES, GraphEnv, GraphMap, NODE_FEATURES, Obs, ObsShapes, VecEnv,
};

fn build_map(py: Python<'_>, c: &GraphConfig) -> PyResult<Arc<GraphMap>> {
    GraphMap::build(Catalog::shared(), &c.mission, &c.region, &c.build)
        .map(Arc::new)
        .map_err(|e| graph_error(py, &e))
}

/// Length of one agent's flat observation: its G × (F + 1) graph rows, its
/// agent row (6), its one-hot index (N).
fn flat_obs_len(s: &ObsShapes) -> usize {
    s.graph[1] * s.graph[2] + AGENT_FEATURES + s.agent_id[1]
}

/// Writes every agent's flat observation (N × D) from `obs`.
fn flatten_obs(obs: &Obs, out: &mut Vec<f32>) {
    let s = obs.shapes;
    let (n, gl) = (s.graph[0], s.graph[1] * s.graph[2]);
    out.clear();
    for a in 0..n {
        out.extend_from_slice(&obs.graph[a * gl..(a + 1) * gl]);
        out.extend_from_slice(&obs.agent[a * AGENT_FEATURES..(a + 1) * AGENT_FEATURES]);
        out.extend_from_slice(&obs.agent_id[a * n..(a + 1) * n]);
    }
}

fn shapes_dict<'py>(py: Python<'py>, s: &ObsShapes) -> PyResult<Bound<'py, PyAny>> {
    to_py(py, s)
}

#[pyclass(module = "usar._usar")]
#[derive(Debug)]
pub struct GraphCore {
    env: GraphEnv,
    obs: Obs,
    cfg: GraphConfig,
    flat: Vec<f32>,
}

impl GraphCore {
    fn arrays<'py>(&mut self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        self.env.observe(&mut self.obs);
        flatten_obs(&self.obs, &mut self.flat);
        let n = self.env.n_agents();
        let d = flat_obs_len(&self.obs.shapes);
        let obs = self
            .flat
            .clone()
            .into_pyarray(py)
            .reshape([n, d])?
            .into_any();
        let mask: Vec<i8> = self.obs.mask.iter().map(|&m| m as i8).collect();
        let mask = mask
            .into_pyarray(py)
            .reshape([n, self.env.n_actions()])?
            .into_any();
        Ok((obs, mask))
    }
}

#[pymethods]
impl GraphCore {
    /// An environment for `config` (mission, region, build options and the
    /// fields of `EnvConfig`), reset with `seed`.
    #[new]
    #[pyo3(signature = (config=None, seed=0))]
    fn new(py: Python<'_>, config: Option<&Bound<'_, PyAny>>, seed: u64) -> PyResult<GraphCore> {
        let cfg = graph_config(py, to_value(config)?)?;
        let map = build_map(py, &cfg)?;
        let mut env = GraphEnv::new(map, cfg.env.clone(), seed).map_err(|e| graph_error(py, &e))?;
        let obs = env.new_obs();
        Ok(GraphCore {
            env,
            obs,
            cfg,
            flat: Vec::new(),
        })
    }

    fn reset(&mut self, seed: u64) {
        self.env.reset(seed);
    }

    /// Steps one action index per agent. With `invalid_as_still`, an action
    /// the mask forbids is replaced by `still` (and reported in the returned
    /// list); otherwise it raises `ValueError` with the simulator's reason.
    /// Returns (team reward, each agent's reward (per the config's
    /// `agent_rewards`), terminated, truncated, replaced per agent).
    #[pyo3(signature = (actions, invalid_as_still=true))]
    #[allow(clippy::type_complexity)]
    fn step(
        &mut self,
        mut actions: Vec<u32>,
        invalid_as_still: bool,
    ) -> PyResult<(f32, Vec<f32>, bool, bool, Vec<bool>)> {
        let n = self.env.n_agents();
        let still = (self.env.n_nodes() + ACT_STILL) as u32;
        let mut replaced = vec![false; actions.len()];
        if invalid_as_still && actions.len() == n && !self.env.is_done() {
            for (a, act) in actions.iter_mut().enumerate() {
                if (*act as usize) < self.env.n_actions() && self.env.mask(a)[*act as usize] == 0 {
                    *act = still;
                    replaced[a] = true;
                }
            }
        }
        let out = self
            .env
            .step(&actions)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok((
            out.reward,
            out.agent_rewards().to_vec(),
            out.terminated,
            out.truncated,
            replaced,
        ))
    }

    /// Per-agent flat observations float32 (N, D) and masks int8 (N, A).
    fn observe<'py>(
        &mut self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        self.arrays(py)
    }

    /// The global state, flat float32: `state_graph` (G × (F + N)) then `state_agent` (N × 6).
    fn state<'py>(&mut self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        self.env.observe(&mut self.obs);
        let mut v = self.obs.state_graph.clone();
        v.extend_from_slice(&self.obs.state_agent);
        v.into_pyarray(py)
    }

    /// An RGB picture of the region's plan with the nodes' contents and the agents.
    #[pyo3(signature = (scale=6))]
    fn render<'py>(&self, py: Python<'py>, scale: usize) -> PyResult<Bound<'py, PyAny>> {
        let (img, h, w) = render::graph(&self.env, scale.clamp(1, 64));
        Ok(img.into_pyarray(py).reshape([h, w, 3])?.into_any())
    }

    fn n_agents(&self) -> usize {
        self.env.n_agents()
    }

    fn n_nodes(&self) -> usize {
        self.env.n_nodes()
    }

    fn n_actions(&self) -> usize {
        self.env.n_actions()
    }

    fn obs_len(&self) -> usize {
        flat_obs_len(&self.obs.shapes)
    }

    fn state_len(&self) -> usize {
        let l = self.obs.shapes.lens();
        l[4] + l[5]
    }

    fn shapes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        shapes_dict(py, &self.obs.shapes)
    }

    fn roles(&self) -> Vec<&'static str> {
        (0..self.env.n_agents())
            .map(|a| self.env.role(a).name())
            .collect()
    }

    fn agent_nodes(&self) -> Vec<u16> {
        (0..self.env.n_agents())
            .map(|a| self.env.agent_node(a))
            .collect()
    }

    /// Node ids in index order (action `j < G` moves to node `j`).
    fn node_ids(&self) -> Vec<String> {
        self.env
            .map()
            .nodes()
            .iter()
            .map(|n| n.id.clone())
            .collect()
    }

    fn state_hash(&self) -> u64 {
        self.env.state_hash()
    }

    fn step_count(&self) -> u32 {
        self.env.step_count()
    }

    fn is_done(&self) -> bool {
        self.env.is_done()
    }

    /// The episode's counters (`EpisodeStats`) as a dict.
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, self.env.stats())
    }

    /// Each agent's rewards summed over the episode so far (per the config's
    /// `agent_rewards`).
    fn episode_agent_rewards(&self) -> Vec<f32> {
        self.env.episode_agent_rewards().to_vec()
    }

    /// The last step's events as dicts.
    fn events<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.env.events())
    }

    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &graph_config_value(&self.cfg))
    }

    /// Runs `actions` (int (T, N)) from a reset with `seed` in one Rust loop,
    /// resetting with `usar.child_seed(seed, k)` after the k-th episode ends:
    /// (state hash after each step uint64 (T,), team reward float32 (T,),
    /// each agent's reward float32 (T, N), done (T,) bool). An invalid
    /// action raises. The reference the tests compare `GraphEnv` and
    /// `VecGraph` with.
    #[staticmethod]
    #[allow(clippy::type_complexity)]
    fn trace<'py>(
        py: Python<'py>,
        config: &Bound<'py, PyAny>,
        seed: u64,
        actions: Vec<Vec<u32>>,
    ) -> PyResult<(
        Bound<'py, PyArray1<u64>>,
        Bound<'py, PyArray1<f32>>,
        Bound<'py, PyAny>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let cfg = graph_config(py, to_value(Some(config))?)?;
        let map = build_map(py, &cfg)?;
        let mut env = GraphEnv::new(map, cfg.env, seed).map_err(|e| graph_error(py, &e))?;
        let (mut hashes, mut rewards, mut dones) = (Vec::new(), Vec::new(), Vec::new());
        let mut agent_rewards = Vec::new();
        let mut episode = 0;
        for (t, a) in actions.iter().enumerate() {
            let out = env
                .step(a)
                .map_err(|e| PyValueError::new_err(format!("step {t}: {e}")))?;
            hashes.push(env.state_hash());
            rewards.push(out.reward);
            agent_rewards.extend_from_slice(out.agent_rewards());
            dones.push(out.done);
            if out.done {
                episode += 1;
                env.reset(usar_core::seed::child_seed(seed, episode));
            }
        }
        let agent_rewards = agent_rewards
            .into_pyarray(py)
            .reshape([actions.len(), env.n_agents()])?
            .into_any();
        Ok((
            hashes.into_pyarray(py),
            rewards.into_pyarray(py),
            agent_rewards,
            dones.into_pyarray(py),
        ))
    }
}

/// The batched graph simulator: E environments on one map stepped in one
/// call. Its buffers are numpy arrays owned by this object and overwritten
/// by every step (one copy from the simulator's buffers per call).
#[pyclass(module = "usar._usar")]
#[derive(Debug)]
pub struct VecGraph {
    venv: VecEnv,
    cfg: GraphConfig,
    observations: bool,
    state: bool,
    graph: Py<PyArrayDyn<f32>>,
    agent: Py<PyArrayDyn<f32>>,
    agent_id: Py<PyArrayDyn<f32>>,
    mask: Py<PyArrayDyn<u8>>,
    state_graph: Py<PyArrayDyn<f32>>,
    state_agent: Py<PyArrayDyn<f32>>,
    rewards: Py<PyArrayDyn<f32>>,
    agent_rewards: Py<PyArrayDyn<f32>>,
    dones: Py<PyArrayDyn<u8>>,
}

fn zeros<T: numpy::Element>(py: Python<'_>, shape: Vec<usize>) -> Py<PyArrayDyn<T>> {
    PyArrayDyn::<T>::zeros(py, shape, false).unbind()
}

fn fill<T: numpy::Element + Copy>(
    py: Python<'_>,
    dst: &Py<PyArrayDyn<T>>,
    src: &[T],
) -> PyResult<()> {
    let a = dst.bind(py);
    let mut rw = a.try_readwrite()?;
    rw.as_slice_mut()?.copy_from_slice(src);
    Ok(())
}

fn with_e(e: usize, s: &[usize]) -> Vec<usize> {
    let mut v = vec![e];
    v.extend_from_slice(s);
    v
}

impl VecGraph {
    fn sync(&self, py: Python<'_>) -> PyResult<()> {
        let v = &self.venv;
        fill(py, &self.mask, v.masks())?;
        fill(py, &self.rewards, v.rewards())?;
        fill(py, &self.agent_rewards, v.agent_rewards())?;
        fill(py, &self.dones, v.dones())?;
        if self.observations {
            fill(py, &self.graph, v.obs_graph())?;
            fill(py, &self.agent, v.obs_agent())?;
            fill(py, &self.agent_id, v.agent_ids())?;
        }
        if self.state {
            fill(py, &self.state_graph, v.state_graph())?;
            fill(py, &self.state_agent, v.state_agent())?;
        }
        Ok(())
    }

    fn check_env(&self, i: usize) -> PyResult<()> {
        if i >= self.venv.n_envs() {
            return Err(PyIndexError::new_err(format!(
                "environment {i} out of range (0..{})",
                self.venv.n_envs()
            )));
        }
        Ok(())
    }
}

#[pymethods]
impl VecGraph {
    /// `n_envs` environments for `config`; environment i's k-th episode has
    /// parent seed `child_seed(child_seed(seed, i), k)`. `observations` and
    /// `state` choose which buffers each step copies out (masks, team and
    /// agent rewards and dones always).
    #[new]
    #[pyo3(signature = (config=None, n_envs=64, seed=0, auto_reset=true, observations=true, state=false))]
    fn new(
        py: Python<'_>,
        config: Option<&Bound<'_, PyAny>>,
        n_envs: usize,
        seed: u64,
        auto_reset: bool,
        observations: bool,
        state: bool,
    ) -> PyResult<VecGraph> {
        let cfg = graph_config(py, to_value(config)?)?;
        let map = build_map(py, &cfg)?;
        let venv = VecEnv::new(&map, &cfg.env, n_envs, seed, auto_reset)
            .map_err(|e| graph_error(py, &e))?;
        let s = venv.shapes();
        let e = n_envs;
        let v = VecGraph {
            graph: zeros(py, with_e(e, &s.graph)),
            agent: zeros(py, with_e(e, &s.agent)),
            agent_id: zeros(py, with_e(e, &s.agent_id)),
            mask: zeros(py, with_e(e, &s.mask)),
            state_graph: zeros(py, with_e(e, &s.state_graph)),
            state_agent: zeros(py, with_e(e, &s.state_agent)),
            rewards: zeros(py, vec![e]),
            agent_rewards: zeros(py, vec![e, s.agent[0]]),
            dones: zeros(py, vec![e]),
            venv,
            cfg,
            observations,
            state,
        };
        v.sync(py)?;
        Ok(v)
    }

    /// Steps every environment; `actions` uint32 (E, N) or (E × N,), C-contiguous.
    /// On an invalid action nothing changes and `ValueError` names the
    /// environment, the agent and the reason.
    fn step(&mut self, py: Python<'_>, actions: PyReadonlyArrayDyn<'_, u32>) -> PyResult<()> {
        let acts = actions
            .as_slice()
            .map_err(|_| PyValueError::new_err("actions must be a C-contiguous uint32 array"))?;
        if actions.len() != acts.len() {
            return Err(PyValueError::new_err("actions must be C-contiguous"));
        }
        self.venv
            .step(acts)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        self.sync(py)
    }

    fn reset_all(&mut self, py: Python<'_>) -> PyResult<()> {
        self.venv.reset_all();
        self.sync(py)
    }

    fn reset_env(&mut self, py: Python<'_>, i: usize) -> PyResult<()> {
        self.check_env(i)?;
        self.venv.reset_env(i);
        self.sync(py)
    }

    #[getter]
    fn n_envs(&self) -> usize {
        self.venv.n_envs()
    }

    #[getter]
    fn n_agents(&self) -> usize {
        self.venv.shapes().agent[0]
    }

    #[getter]
    fn n_actions(&self) -> usize {
        self.venv.shapes().mask[1]
    }

    #[getter]
    fn n_nodes(&self) -> usize {
        self.venv.shapes().graph[1]
    }

    /// float32 (E, N, G, F + 1), F = 13 node features.
    #[getter]
    fn obs_graph<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f32>> {
        self.graph.bind(py).clone()
    }

    /// float32 (E, N, 6).
    #[getter]
    fn obs_agent<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f32>> {
        self.agent.bind(py).clone()
    }

    /// float32 (E, N, N).
    #[getter]
    fn agent_ids<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f32>> {
        self.agent_id.bind(py).clone()
    }

    /// uint8 (E, N, A).
    #[getter]
    fn masks<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<u8>> {
        self.mask.bind(py).clone()
    }

    /// float32 (E, G, F + N) (copied only with `state=True`).
    #[getter]
    fn state_graph<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f32>> {
        self.state_graph.bind(py).clone()
    }

    /// float32 (E, N, 6) (copied only with `state=True`).
    #[getter]
    fn state_agent<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f32>> {
        self.state_agent.bind(py).clone()
    }

    /// float32 (E,): the team reward of the last step.
    #[getter]
    fn rewards<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f32>> {
        self.rewards.bind(py).clone()
    }

    /// float32 (E, N): each agent's reward of the last step, per the config's
    /// `agent_rewards` (`own`: the agent that acted earns each event's
    /// reward, they sum to the team reward; `shared`: the team reward).
    #[getter]
    fn agent_rewards<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f32>> {
        self.agent_rewards.bind(py).clone()
    }

    /// uint8 (E,): the last step ended the episode (with `auto_reset` the
    /// observations are already the next episode's first).
    #[getter]
    fn dones<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<u8>> {
        self.dones.bind(py).clone()
    }

    /// State hash of each environment, uint64 (E,).
    fn state_hashes<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        let v: Vec<u64> = self.venv.envs().iter().map(|e| e.state_hash()).collect();
        v.into_pyarray(py)
    }

    /// Stats of environment `i`'s last finished episode (a dict), or None.
    fn finished<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.check_env(i)?;
        self.venv.finished(i).map(|s| to_py(py, s)).transpose()
    }

    fn shapes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        shapes_dict(py, &self.venv.shapes())
    }

    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &graph_config_value(&self.cfg))
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<GraphCore>()?;
    m.add_class::<VecGraph>()?;
    m.add("GRAPH_NODE_FEATURES", NODE_FEATURES)?;
    m.add("GRAPH_AGENT_FEATURES", AGENT_FEATURES)?;
    m.add("GRAPH_ACT_STILL", ACT_STILL)?;
    Ok(())
}
