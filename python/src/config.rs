//! Configs from Python: a dict (or keyword arguments) goes through serde into
//! the core's config types, so every field, default and check is the core's.
//! A bad value raises `usar.ConfigError` naming the field.

use crate::ConfigError;
use pyo3::prelude::*;
use serde::de::DeserializeOwned;
use serde_json::Value;
use usar_core::graph::{BuildOptions, EnvConfig, GraphError};
use usar_core::grid::{self, GridConfig};
use usar_core::map::MapError;

/// A `ConfigError` whose `field` attribute names the field.
pub fn config_error(py: Python<'_>, field: Option<&str>, message: String) -> PyErr {
    let err = ConfigError::new_err(message);
    let field = field.map(str::to_string);
    // Setting an attribute on a fresh exception object cannot fail in practice;
    // if it did, the message still names the field.
    let _ = err.value(py).setattr("field", field);
    err
}

fn map_error(py: Python<'_>, e: &MapError) -> PyErr {
    let field = match e {
        MapError::Parse { path, .. } => Some(path.as_str()),
        MapError::Invalid { field, .. } => Some(field.as_str()),
        MapError::Unknown { what, .. } => Some(*what),
    };
    config_error(py, field, e.to_string())
}

pub fn grid_error(py: Python<'_>, e: &grid::ConfigError) -> PyErr {
    match e {
        grid::ConfigError::Map(m) => map_error(py, m),
        grid::ConfigError::Invalid { field, .. } => config_error(py, Some(field), e.to_string()),
    }
}

pub fn graph_error(py: Python<'_>, e: &GraphError) -> PyErr {
    match e {
        GraphError::Map(m) => map_error(py, m),
        GraphError::Config { field, .. } => config_error(py, Some(field), e.to_string()),
        _ => config_error(py, Some("region"), e.to_string()),
    }
}

/// A Python mapping (or `None`) as JSON.
pub fn to_value(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Value> {
    let py = match obj {
        Some(o) if !o.is_none() => o.py(),
        _ => return Ok(Value::Object(Default::default())),
    };
    let obj = obj.expect("checked above");
    let v: Value = pythonize::depythonize(obj)
        .map_err(|e| config_error(py, None, format!("config is not plain data: {e}")))?;
    if !v.is_object() {
        return Err(config_error(
            py,
            None,
            format!("config must be a dict, got {v}"),
        ));
    }
    Ok(v)
}

/// `T` from JSON, naming the path of the offending field.
pub fn from_value<T: DeserializeOwned>(
    py: Python<'_>,
    what: &str,
    prefix: &str,
    v: Value,
) -> PyResult<T> {
    serde_path_to_error::deserialize(v).map_err(|e| {
        let inner = e.path().to_string();
        let path = if inner == "." {
            prefix.trim_end_matches('.').to_string()
        } else {
            format!("{prefix}{inner}")
        };
        let message = format!("{what}: field `{path}`: {}", e.into_inner());
        config_error(py, Some(&path), message)
    })
}

pub fn grid_config(py: Python<'_>, v: Value) -> PyResult<GridConfig> {
    let cfg: GridConfig = from_value(py, "grid config", "", v)?;
    cfg.validate().map_err(|e| grid_error(py, &e))?;
    Ok(cfg)
}

/// The graph environment's config: the core's [`EnvConfig`] plus the map it
/// runs on (mission, region, [`BuildOptions`] under `build`).
#[derive(Clone, Debug)]
pub struct GraphConfig {
    pub mission: String,
    pub region: String,
    pub build: BuildOptions,
    pub env: EnvConfig,
}

pub fn graph_config(py: Python<'_>, v: Value) -> PyResult<GraphConfig> {
    let Value::Object(mut m) = v else {
        return Err(config_error(py, None, "config must be a dict".to_string()));
    };
    let mut string = |key: &str, default: &str| -> PyResult<String> {
        match m.remove(key) {
            None | Some(Value::Null) => Ok(default.to_string()),
            Some(Value::String(s)) => Ok(s),
            Some(other) => Err(config_error(
                py,
                Some(key),
                format!("graph config: field `{key}`: expected a string, got {other}"),
            )),
        }
    };
    let mission = string("mission", usar_core::graph::DEFAULT_MISSION)?;
    let region = string("region", "left")?;
    let build = match m.remove("build") {
        None | Some(Value::Null) => BuildOptions::default(),
        Some(b) => from_value(py, "graph config", "build.", b)?,
    };
    let env: EnvConfig = from_value(py, "graph config", "", Value::Object(m))?;
    env.validate().map_err(|e| graph_error(py, &e))?;
    Ok(GraphConfig {
        mission,
        region,
        build,
        env,
    })
}

pub fn graph_config_value(c: &GraphConfig) -> Value {
    let mut v = serde_json::to_value(&c.env).unwrap_or_default();
    if let Value::Object(m) = &mut v {
        m.insert("mission".into(), Value::String(c.mission.clone()));
        m.insert("region".into(), Value::String(c.region.clone()));
        m.insert(
            "build".into(),
            serde_json::to_value(&c.build).unwrap_or_default(),
        );
    }
    v
}

pub fn to_py<'py>(py: Python<'py>, v: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    pythonize::pythonize(py, v)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))
}

/// The complete grid config (every default filled in) for `config`, as a
/// dict; raises `ConfigError` if it cannot run.
#[pyfunction]
#[pyo3(signature = (config=None))]
fn grid_config_dict<'py>(
    py: Python<'py>,
    config: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let c = grid_config(py, to_value(config)?)?;
    // The scenario must exist too.
    usar_core::catalog::Catalog::shared()
        .scenario(&c.mission, &c.region)
        .map_err(|e| map_error(py, &e))?;
    to_py(py, &c)
}

/// The complete graph config for `config`, as a dict.
#[pyfunction]
#[pyo3(signature = (config=None))]
fn graph_config_dict<'py>(
    py: Python<'py>,
    config: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let c = graph_config(py, to_value(config)?)?;
    to_py(py, &graph_config_value(&c))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(grid_config_dict, m)?)?;
    m.add_function(wrap_pyfunction!(graph_config_dict, m)?)?;
    Ok(())
}
