//! The USAR simulator in the browser: solo mode (the participant plays one
//! role), hosted play, watch mode (an all-AI team) and graph mode (the
//! room-graph simulator), with wgpu rendering and a DOM HUD, behind one
//! JavaScript API (`api`: `Mission.create(element, config)`), which the
//! repository's `index.html` uses like any embedding page
//! (`docs/embedding.md`).
//!
//! # Layers
//!
//! Each layer imports only the layers below it, so there are no import cycles:
//!
//! 0. `api`: the exported API, the only entry point. It checks the config,
//!    puts the screen into the given element and starts a page.
//! 1. `pages::{solo, play, watch, graph}`: one module per mode
//!    (`pages::start` picks one from the checked config). Pages never import
//!    each other, and only `api` starts one.
//! 2. `shell`: the page shell, written once: the config and its checks, the
//!    events and the controls the embedding page holds, the step clock,
//!    the requestAnimationFrame loop driving a `shell::Page`, the `#perf`
//!    recorder, the graphics set-up, the status line and error display.
//! 3. Drawing and page helpers: `gfx` (wgpu on the canvas, context loss),
//!    `render`, `gpu`, `scene`, `graph_scene`, `camera`, `hud`; `forecast`
//!    (the HUD's projected score, from the model the second wasm module runs);
//!    `advisor` (solo mode's advisor engine, and the slots through which it
//!    reads the learned gate and the forecast as they load); `learned`
//!    (solo's learned teammates: the model card's environment, and the
//!    model as a `Policy`);
//!    `keys` (key
//!    map) and `session` (collects the session log a trial writes). They know
//!    nothing of the shell or pages.
//! 4. `dom`: element ids (constants) and small `web_sys` helpers. Imports
//!    nothing from the crate.
//!
//! The pure modules (`camera`, `scene`, `graph_scene`, `hud`, `keys`, `forecast`'s projection,
//! `advisor`'s slots, `learned`'s card,
//! `session`, `shell`'s clock, config and events) also build natively, so their
//! unit tests run without a browser.
//!
//! # What a page may read
//!
//! Solo and watch pages run a `usar_core::trial::Trial`. A participant's page
//! (solo) draws its views and HUD from the participant's `PlayerFrame`, the
//! `scene::Memory` it keeps of earlier frames and the public building plan,
//! never from the simulator, so a page fed frames by a server can share the
//! drawing code. Only the spectator's page (watch) reads `Trial::sim`.

pub mod advisor;
pub mod camera;
pub mod forecast;
pub mod graph_scene;
pub mod hud;
pub mod keys;
pub mod learned;
pub mod lobby;
pub mod remote;
pub mod scene;
pub mod session;
pub mod shell;
pub mod spectate;
pub mod staging;
pub mod target;
pub mod tutorial;

#[cfg(target_arch = "wasm32")]
pub mod api;
#[cfg(target_arch = "wasm32")]
pub mod audio;
#[cfg(target_arch = "wasm32")]
pub mod dom;
#[cfg(target_arch = "wasm32")]
pub mod gfx;
#[cfg(target_arch = "wasm32")]
pub mod gpu;
#[cfg(target_arch = "wasm32")]
mod pages;
#[cfg(target_arch = "wasm32")]
pub mod participant;
#[cfg(target_arch = "wasm32")]
pub mod render;

#[cfg(all(test, target_arch = "wasm32"))]
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_browser);
