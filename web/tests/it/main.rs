//! The browser client's integration tests, one binary: one link and one browser
//! start under `wasm-pack test` instead of one per file.

#[cfg(target_arch = "wasm32")]
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_browser);

mod fixture;
mod render;
