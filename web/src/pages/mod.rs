//! The page's modes, one module each, and the one place that picks the mode
//! from the URL. A page depends only on the layers below it (`crate::shell`,
//! `crate::dom`, the drawing modules, `hud`, `keys`, `session`); no module imports
//! a page, and pages do not import each other.

mod graph;
mod play;
mod solo;
mod watch;

use crate::dom::{self, START, START_NOTE, STATUS};
use crate::shell::Params;

/// Starts the mode `p.mode` names; without one (or with an unknown one) shows
/// the start screen to choose a role and mission.
pub fn start(p: Params) {
    match p.mode.as_str() {
        "solo" => solo::start(p),
        "play" => play::start(p),
        "watch" => watch::start(p),
        "graph" => graph::start(p),
        mode => {
            if !mode.is_empty() {
                dom::set_text(
                    START_NOTE,
                    &format!(
                        "Mode \u{201c}{mode}\u{201d} is not available; modes: solo, play, watch, graph."
                    ),
                );
            }
            dom::show(START, true);
            dom::set_text(STATUS, "choose a role and mission");
        }
    }
}
