//! The page shell, written once for every mode: the mission's config and
//! parameters, the events it fires and the controls the embedding page
//! holds (`Control`), the step clock, the requestAnimationFrame loop that drives a `Page`, the `#perf`
//! frame recorder, the graphics set-up, the status line and the error display.
//!
//! A page (`crate::pages`) builds its state asynchronously and hands it to
//! `launch`; from then on the shell calls `Page::advance` every animation
//! frame, `Page::refresh` and `Page::hud` when the simulation stepped, and
//! `Page::draw`, and times the frame. The shell knows no simulation: it
//! depends on `crate::dom` and, for the canvas, on `crate::gfx`.
//!
//! `Socket` is the WebSocket to the page's own server (hosted play, the live
//! watch view), with its reconnection [`Backoff`].
//!
//! [`Clock`], [`Backoff`], [`Config`] and the event [`Tracker`] are pure, so
//! they are tested natively too.

mod backoff;
mod clock;
mod config;
#[cfg(target_arch = "wasm32")]
mod control;
mod events;
mod params;
#[cfg(target_arch = "wasm32")]
mod perf;
#[cfg(target_arch = "wasm32")]
mod run;
#[cfg(target_arch = "wasm32")]
mod socket;

pub use backoff::Backoff;
pub use clock::{Clock, MAX_STEPS_PER_FRAME};
pub use config::{Config, ConfigError, FIELDS, MODES, SCENES, TEAMMATES, parse_pose};
#[cfg(target_arch = "wasm32")]
pub use control::{Control, State};
pub use events::{EVENTS, Event, Summary, Tracker};
pub use params::Params;
#[cfg(target_arch = "wasm32")]
pub use run::{Page, entropy_seed, fail, gfx, launch, status};
#[cfg(target_arch = "wasm32")]
pub use socket::{Socket, SocketEvent};
