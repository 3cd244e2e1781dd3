//! Session logs (`usar_core::log`) and their forecasting features
//! (`usar_core::features`) for Python: parsed, replayed and featurized by the
//! core, handed back as dicts and numpy arrays.

use crate::LogError;
use crate::config::to_py;
use numpy::{IntoPyArray, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use usar_core::features::{FEATURE_NAMES, FEATURES_VERSION, N_FEATURES, WINDOW_STEPS, from_log};
use usar_core::grid::{Action, N_AGENTS};
use usar_core::log::{Data, Message, hash_hex, parse_log, replay};

/// A parsed session log.
#[pyclass(module = "usar._usar")]
#[derive(Debug)]
pub struct SessionLog {
    messages: Vec<Message>,
}

fn log_error(e: impl std::fmt::Display) -> PyErr {
    LogError::new_err(e.to_string())
}

#[pymethods]
impl SessionLog {
    /// Parses the text of a log (`usar_core::log::parse_log`); errors name the line and field.
    #[new]
    fn new(text: &str) -> PyResult<SessionLog> {
        let messages = parse_log(text).map_err(log_error)?;
        Ok(SessionLog { messages })
    }

    fn __len__(&self) -> usize {
        self.messages.len()
    }

    /// Every line as a dict (`header`, `msg`, `data`).
    fn messages<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.messages)
    }

    #[getter]
    fn trial_id(&self) -> String {
        self.messages
            .first()
            .map(|m| m.msg.trial_id.clone())
            .unwrap_or_default()
    }

    /// The trial-start data (config, seeds, players) as a dict.
    fn start<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.messages
            .iter()
            .find_map(|m| match &m.data {
                Data::TrialStart(s) => Some(to_py(py, s)),
                _ => None,
            })
            .transpose()
    }

    /// The trial-stop data as a dict, or None for a log left open.
    fn stop<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.messages
            .iter()
            .rev()
            .find_map(|m| match &m.data {
                Data::TrialStop(s) => Some(to_py(py, s)),
                _ => None,
            })
            .transpose()
    }

    /// The state lines as arrays (T steps): `step` uint32 (T,), `actions`
    /// uint8 (T, 3) (indices of `usar_core::grid::Action::ALL`), `markers`
    /// bool (T, 3) (a marker command went with the action), `x`, `z` int32
    /// (T, 3), `yaw` float32 (T, 3), `score` uint32 (T,).
    fn steps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (mut step, mut actions, mut markers) = (Vec::new(), Vec::new(), Vec::new());
        let (mut x, mut z, mut yaw, mut score) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for m in &self.messages {
            let Data::State(s) = &m.data else { continue };
            step.push(s.step);
            score.push(s.score);
            for i in 0..N_AGENTS {
                let a = s.inputs[i].action;
                actions.push(Action::ALL.iter().position(|&b| b == a).unwrap_or(0) as u8);
                markers.push(s.inputs[i].marker.is_some());
                x.push(s.players[i].x);
                z.push(s.players[i].z);
                yaw.push(s.players[i].yaw);
            }
        }
        let t = step.len();
        let d = PyDict::new(py);
        d.set_item("step", step.into_pyarray(py))?;
        d.set_item("actions", actions.into_pyarray(py).reshape([t, N_AGENTS])?)?;
        d.set_item("markers", markers.into_pyarray(py).reshape([t, N_AGENTS])?)?;
        d.set_item("x", x.into_pyarray(py).reshape([t, N_AGENTS])?)?;
        d.set_item("z", z.into_pyarray(py).reshape([t, N_AGENTS])?)?;
        d.set_item("yaw", yaw.into_pyarray(py).reshape([t, N_AGENTS])?)?;
        d.set_item("score", score.into_pyarray(py))?;
        Ok(d)
    }

    /// The event lines' data as dicts.
    fn events<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let ev: Vec<_> = self
            .messages
            .iter()
            .filter_map(|m| match &m.data {
                Data::Event(e) => Some(e),
                _ => None,
            })
            .collect();
        to_py(py, &ev)
    }

    /// The chat lines' data as dicts.
    fn chats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let ev: Vec<_> = self
            .messages
            .iter()
            .filter_map(|m| match &m.data {
                Data::Chat(c) => Some(c),
                _ => None,
            })
            .collect();
        to_py(py, &ev)
    }

    /// Re-simulates the log and checks every step (`usar_core::log::replay`,
    /// what `usar replay` runs); raises `LogError` at the first difference.
    /// Returns steps, score, state_hash (hex), evacuated, reason.
    fn replay<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let r = replay(&self.messages).map_err(log_error)?;
        let d = PyDict::new(py);
        d.set_item("trial_id", &r.trial_id)?;
        d.set_item("steps", r.steps)?;
        d.set_item("score", r.score)?;
        d.set_item("state_hash", hash_hex(r.state_hash))?;
        d.set_item("evacuated", to_py(py, &r.evacuated)?)?;
        d.set_item("reason", to_py(py, &r.reason)?)?;
        Ok(d)
    }

    /// The forecasting features of the log (`usar_core::features::from_log`),
    /// every `every`-th mission step, as `usar features --every` writes one
    /// mission: `features` float32 (R, 18), `step` int32 (R,), `m1`,
    /// `m1_ahead` float32 (R,), `m1_final` float.
    #[pyo3(signature = (every=1))]
    fn features<'py>(&self, py: Python<'py>, every: u32) -> PyResult<Bound<'py, PyDict>> {
        if every == 0 {
            return Err(pyo3::exceptions::PyValueError::new_err(
                "every must be at least 1",
            ));
        }
        let f = from_log(&self.messages).map_err(log_error)?;
        let ks: Vec<usize> = f.sampled(every).collect();
        let r = ks.len();
        let rows: Vec<f32> = ks.iter().flat_map(|&k| f.rows[k]).collect();
        let d = PyDict::new(py);
        d.set_item("features", rows.into_pyarray(py).reshape([r, N_FEATURES])?)?;
        let step: Vec<i32> = ks.iter().map(|&k| k as i32 + 1).collect();
        d.set_item("step", step.into_pyarray(py))?;
        let m1: Vec<f32> = ks.iter().map(|&k| f.m1[k] as f32).collect();
        d.set_item("m1", m1.into_pyarray(py))?;
        let ahead: Vec<f32> = ks.iter().map(|&k| f.m1_ahead(k) as f32).collect();
        d.set_item("m1_ahead", ahead.into_pyarray(py))?;
        d.set_item("m1_final", f.m1_final() as f32)?;
        Ok(d)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<SessionLog>()?;
    m.add("FEATURE_NAMES", FEATURE_NAMES.to_vec())?;
    m.add("FEATURES_VERSION", FEATURES_VERSION)?;
    m.add("FEATURE_WINDOW_STEPS", WINDOW_STEPS)?;
    Ok(())
}
