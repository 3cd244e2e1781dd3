//! `usar replay LOG`: re-simulates a session log and checks that it
//! reproduces what was recorded (see `docs/session-log.md`).

use clap::Args;
use serde::Serialize;
use std::path::{Path, PathBuf};
use usar_core::log::{parse_log, replay};

/// Exit status when the log cannot be read or is not a well-formed trial.
pub const EXIT_MALFORMED: i32 = 1;
/// Exit status when re-simulating the log gives something else than it records.
pub const EXIT_DIVERGENCE: i32 = 2;

#[derive(Args, Debug)]
pub struct ReplayArgs {
    /// The session log (JSON Lines, docs/session-log.md).
    pub log: PathBuf,
}

/// The one-line summary printed on success.
#[derive(Debug, Serialize)]
struct Summary {
    steps: u32,
    score: u32,
    state_hash: String,
    ok: bool,
}

/// Replays the log at `path`: prints the JSON summary and returns 0, or
/// prints what is wrong (file, line, what) to stderr and returns the exit status.
pub fn run(path: &Path) -> i32 {
    let file = path.display();
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: {file}: cannot read the log: {e}");
            return EXIT_MALFORMED;
        }
    };
    let messages = match parse_log(&text) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("error: {file}: {e}");
            return EXIT_MALFORMED;
        }
    };
    match replay(&messages) {
        Ok(report) => {
            let summary = Summary {
                steps: report.steps,
                score: report.score,
                state_hash: report.state_hash_hex(),
                ok: true,
            };
            println!(
                "{}",
                serde_json::to_string(&summary).expect("a summary serializes")
            );
            0
        }
        Err(e) => {
            eprintln!("error: {file}: {e}");
            if e.is_divergence() {
                EXIT_DIVERGENCE
            } else {
                EXIT_MALFORMED
            }
        }
    }
}
