//! The page's modes, one module each, and the one place that picks the mode.
//! A page depends only on the layers below it (`crate::shell`, `crate::dom`,
//! the drawing modules, `hud`, `keys`, `session`); only the API
//! (`crate::api`) starts a page, and pages do not import each other.

mod graph;
mod play;
mod scene;
mod solo;
mod watch;

use crate::shell::{Control, MODES, Params};
use std::future::Future;
use std::pin::Pin;

/// Sets up the mode `p.mode` names and drives it with `control`; resolves
/// once the page is set up (or failed to be). The config was checked
/// (`shell::Config::resolve`), so the mode is one of [`MODES`].
pub fn start(p: Params, control: Control) -> Pin<Box<dyn Future<Output = Result<(), String>>>> {
    match p.mode.as_str() {
        "solo" => Box::pin(solo::start(p, control)),
        "play" => Box::pin(play::start(p, control)),
        "watch" => Box::pin(watch::start(p, control)),
        "graph" => Box::pin(graph::start(p, control)),
        "scene" => Box::pin(scene::start(p, control)),
        mode => {
            let e = format!("mode must be {}, not {mode:?}", MODES.join(", "));
            Box::pin(async move { Err(e) })
        }
    }
}
