//! USAR team simulator core.
//!
//! Everything that decides what happens in a mission lives here, and nothing
//! here does I/O: the same code runs in the browser (wasm32), in the server and
//! in the training tools, and gives bit-identical results on each. See
//! `ARCHITECTURE.md` at the repository root for the invariants this crate keeps.

pub mod advisor;
pub mod agents;
pub mod catalog;
pub mod features;
pub mod graph;
pub mod grid;
pub mod log;
pub mod map;
pub mod protocol;
pub mod region;
pub mod role;
pub mod seed;
pub mod stats;
pub mod trial;

#[cfg(all(test, target_arch = "wasm32"))]
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_browser);
