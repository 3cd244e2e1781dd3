//! `usar._usar`, the compiled half of the `usar` Python package: thin
//! wrappers over `usar-core`. Every rule of the simulators stays in the core;
//! this crate converts configs (Python dicts through serde, so fields added in
//! Rust appear here unchanged), moves buffers into numpy arrays and turns
//! errors into Python exceptions. The PettingZoo classes are in `usar/`.

use pyo3::prelude::*;

mod config;
mod graph;
mod grid;
mod logs;
mod render;

pyo3::create_exception!(
    _usar,
    ConfigError,
    pyo3::exceptions::PyValueError,
    "A config that cannot run. `field` names the offending field (a dotted path), when known."
);
pyo3::create_exception!(
    _usar,
    LogError,
    pyo3::exceptions::PyValueError,
    "A session log that cannot be read or does not replay."
);

/// Child seed `k` of `parent` (`usar_core::seed::child_seed`): how batched
/// environments and later episodes derive their seeds.
#[pyfunction]
fn child_seed(parent: u64, k: u64) -> u64 {
    usar_core::seed::child_seed(parent, k)
}

/// A parent seed from eight bytes of the operating system's entropy
/// (`usar_core::seed::parent_from_entropy`: below 2^53, as every producer
/// of the project draws them).
#[pyfunction]
fn parent_from_entropy(bytes: [u8; 8]) -> u64 {
    usar_core::seed::parent_from_entropy(bytes)
}

#[pymodule]
fn _usar(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    m.add("LogError", py.get_type::<LogError>())?;
    m.add_function(wrap_pyfunction!(child_seed, m)?)?;
    m.add_function(wrap_pyfunction!(parent_from_entropy, m)?)?;
    config::register(m)?;
    grid::register(m)?;
    graph::register(m)?;
    logs::register(m)?;
    Ok(())
}
