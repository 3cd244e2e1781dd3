//! The core's integration tests, one binary (natively, and in the browser under
//! `wasm-pack test`): one link and one browser start instead of one per file.

#[cfg(target_arch = "wasm32")]
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_browser);

mod agents;
mod graph;
mod humans;
mod log;
mod maps;
