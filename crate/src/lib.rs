//! USAR team simulator core.
//!
//! Everything that decides what happens in a mission lives here, and nothing
//! here does I/O: the same code runs in the browser (wasm32), in the server and
//! in the training tools, and gives bit-identical results on each. See
//! `ARCHITECTURE.md` at the repository root for the invariants this crate keeps.

pub mod catalog;
pub mod map;
pub mod region;
