//! `GridCore`: one `usar_core::grid::GridSim` with its dense observations,
//! the engine under `usar.GridEnv`.

use crate::config::{grid_config, grid_error, to_py, to_value};
use crate::render;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use usar_core::grid::layout::{CHANNEL_MAX, CHANNELS};
use usar_core::grid::{Action, AgentInput, DenseObs, GridSim, N_AGENTS, Phase};

/// Number of grid actions (`usar_core::grid::Action::ALL`).
pub const N_ACTIONS: usize = Action::ALL.len();

#[pyclass(module = "usar._usar")]
#[derive(Debug)]
pub struct GridCore {
    sim: GridSim,
    dense: DenseObs,
    height: usize,
    width: usize,
}

fn inputs(actions: &[u8; N_AGENTS]) -> PyResult<[AgentInput; N_AGENTS]> {
    let mut out = [AgentInput::default(); N_AGENTS];
    for (i, &a) in actions.iter().enumerate() {
        let action = Action::from_index(a).ok_or_else(|| {
            PyValueError::new_err(format!(
                "agent {i}: action {a} is out of range (0..{N_ACTIONS})"
            ))
        })?;
        out[i] = action.into();
    }
    Ok(out)
}

impl GridCore {
    fn phase_name(&self) -> &'static str {
        match self.sim.phase() {
            Phase::Planning => "planning",
            Phase::Mission => "mission",
            Phase::Ended => "ended",
        }
    }

    /// `GridSim::action_mask` as the 0/1 row PettingZoo's masks hold.
    fn mask_row(&self) -> [i8; N_ACTIONS] {
        self.sim.action_mask().map(i8::from)
    }

    fn obs_array<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let len = self.height * self.width * CHANNELS;
        let mut v = Vec::with_capacity(len * N_AGENTS);
        for i in 0..N_AGENTS {
            v.extend_from_slice(self.dense.agent(i));
        }
        let a = v.into_pyarray(py);
        Ok(a.reshape([N_AGENTS, self.height, self.width, CHANNELS])?
            .into_any())
    }
}

#[pymethods]
impl GridCore {
    /// A simulator for `config` (a dict of `GridConfig` fields), reset with `seed`.
    #[new]
    #[pyo3(signature = (config=None, seed=0))]
    fn new(py: Python<'_>, config: Option<&Bound<'_, PyAny>>, seed: u64) -> PyResult<GridCore> {
        let cfg = grid_config(py, to_value(config)?)?;
        let mut sim = GridSim::new(cfg, seed).map_err(|e| grid_error(py, &e))?;
        let mut dense = DenseObs::new(&sim);
        dense.update(&mut sim);
        let (height, width) = (sim.building().height, sim.building().width);
        Ok(GridCore {
            sim,
            dense,
            height,
            width,
        })
    }

    /// Starts a new episode whose parent seed is `seed`.
    fn reset(&mut self, py: Python<'_>, seed: u64) -> PyResult<()> {
        self.sim.reset(seed).map_err(|e| grid_error(py, &e))?;
        self.dense.update(&mut self.sim);
        Ok(())
    }

    /// Steps the three agents' action indices; returns (per-agent rewards, score, done).
    fn step(&mut self, actions: [u8; N_AGENTS]) -> PyResult<([f32; N_AGENTS], u32, bool)> {
        let inp = inputs(&actions)?;
        let out = self.sim.step(&inp);
        self.dense.update(&mut self.sim);
        Ok((out.rewards, out.score, out.done))
    }

    /// `step`, then each agent's observation and mask: (rewards, score, done,
    /// [obs uint8 (ROW, COL, 6)] × 3, [mask int8 (A,)] × 3). One call per
    /// PettingZoo step; every array is new (one copy of each observation).
    #[allow(clippy::type_complexity)]
    fn step_observe<'py>(
        &mut self,
        py: Python<'py>,
        actions: [u8; N_AGENTS],
    ) -> PyResult<(
        [f32; N_AGENTS],
        u32,
        bool,
        Vec<Bound<'py, PyAny>>,
        Vec<Bound<'py, PyArray1<i8>>>,
    )> {
        let (r, s, d) = self.step(actions)?;
        let mut obs = Vec::with_capacity(N_AGENTS);
        for i in 0..N_AGENTS {
            let a = self.dense.agent(i).to_vec().into_pyarray(py);
            obs.push(a.reshape([self.height, self.width, CHANNELS])?.into_any());
        }
        let row = self.mask_row();
        let masks = (0..N_AGENTS)
            .map(|_| PyArray1::from_slice(py, &row))
            .collect();
        Ok((r, s, d, obs, masks))
    }

    /// Dense observations of the three agents, uint8 (3, ROW, COL, 6).
    fn observe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.obs_array(py)
    }

    /// Action masks, int8 (3, A).
    fn masks<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i8>> {
        let row = self.mask_row();
        let v: Vec<Vec<i8>> = (0..N_AGENTS).map(|_| row.to_vec()).collect();
        PyArray2::from_vec2(py, &v).expect("rows of equal length")
    }

    /// The true state, uint8 (ROW, COL, 6).
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let mut v = vec![0u8; self.height * self.width * CHANNELS];
        self.sim.encode_state(&mut v);
        Ok(v.into_pyarray(py)
            .reshape([self.height, self.width, CHANNELS])?
            .into_any())
    }

    /// An RGB picture of the true state, uint8 (ROW × scale, COL × scale, 3).
    #[pyo3(signature = (scale=8))]
    fn render<'py>(&self, py: Python<'py>, scale: usize) -> PyResult<Bound<'py, PyAny>> {
        let scale = scale.clamp(1, 64);
        let img = render::grid(&self.sim, scale);
        Ok(img
            .into_pyarray(py)
            .reshape([self.height * scale, self.width * scale, 3])?
            .into_any())
    }

    fn state_hash(&self) -> u64 {
        self.sim.state_hash()
    }

    fn step_count(&self) -> u32 {
        self.sim.step_count()
    }

    fn score(&self) -> u32 {
        self.sim.score()
    }

    fn done(&self) -> bool {
        self.sim.done()
    }

    fn phase(&self) -> &'static str {
        self.phase_name()
    }

    fn planning_steps(&self) -> u32 {
        self.sim.planning_steps()
    }

    fn total_steps(&self) -> u32 {
        self.sim.total_steps()
    }

    /// (ROW, COL) of the map.
    fn shape(&self) -> (usize, usize) {
        (self.height, self.width)
    }

    /// Role names of agents 0, 1, 2.
    fn roles(&self) -> Vec<&'static str> {
        self.sim.agents().iter().map(|a| a.role.name()).collect()
    }

    /// Each agent's (row, col, heading 0 north..3 west, carried victim index or -1).
    fn agents(&self) -> Vec<(usize, usize, u8, i32)> {
        self.sim
            .agents()
            .iter()
            .map(|a| {
                let (r, c) = self.sim.building().row_col(a.cell);
                (r, c, a.dir as u8, a.carrying.map_or(-1, i32::from))
            })
            .collect()
    }

    /// The config in force, every field filled in.
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, self.sim.config())
    }

    /// The last step's events (`usar_core::grid::Event`, as dicts).
    fn events<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.sim.events())
    }

    /// Largest value of each observation channel.
    #[staticmethod]
    fn channel_max<'py>(py: Python<'py>) -> Bound<'py, PyArray1<u8>> {
        CHANNEL_MAX.to_vec().into_pyarray(py)
    }

    /// Action names in index order.
    #[staticmethod]
    fn action_names() -> Vec<&'static str> {
        Action::ALL.map(Action::name).to_vec()
    }

    /// Runs `actions` (int (T, 3)) from a reset with `seed` in one Rust loop,
    /// without observations: (state hash after each step uint64 (T,),
    /// rewards float32 (T, 3), score uint32 (T,)). The reference the tests
    /// compare `GridEnv` with.
    #[staticmethod]
    #[pyo3(signature = (config, seed, actions))]
    #[allow(clippy::type_complexity)]
    fn trace<'py>(
        py: Python<'py>,
        config: &Bound<'py, PyAny>,
        seed: u64,
        actions: Vec<[u8; N_AGENTS]>,
    ) -> PyResult<(
        Bound<'py, PyArray1<u64>>,
        Bound<'py, PyAny>,
        Bound<'py, PyArray1<u32>>,
    )> {
        let cfg = grid_config(py, to_value(Some(config))?)?;
        let mut sim = GridSim::new(cfg, seed).map_err(|e| grid_error(py, &e))?;
        let (mut hashes, mut rewards, mut scores) = (Vec::new(), Vec::new(), Vec::new());
        for a in &actions {
            let out = sim.step(&inputs(a)?);
            hashes.push(sim.state_hash());
            rewards.extend_from_slice(&out.rewards);
            scores.push(out.score);
        }
        let t = actions.len();
        Ok((
            hashes.into_pyarray(py),
            rewards.into_pyarray(py).reshape([t, N_AGENTS])?.into_any(),
            scores.into_pyarray(py),
        ))
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<GridCore>()?;
    m.add("GRID_ACTIONS", N_ACTIONS)?;
    m.add("GRID_CHANNELS", CHANNELS)?;
    Ok(())
}
