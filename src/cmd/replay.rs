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
    /// After checking it, open the log in the browser's watch view (play,
    /// pause, seek): serves the page and the log, prints the URL.
    #[arg(long)]
    pub serve: bool,
    /// Address for --serve.
    #[arg(long, default_value = "127.0.0.1:8081")]
    pub addr: std::net::SocketAddr,
    /// Directory of the page, for --serve.
    #[arg(long, default_value = ".")]
    pub dir: PathBuf,
}

/// Runs the command; the exit status.
pub fn main(args: &ReplayArgs) -> i32 {
    let code = run(&args.log);
    if code != 0 || !args.serve {
        return code;
    }
    let serve = || -> anyhow::Result<()> {
        let data = std::env::temp_dir().join("usar-replay-serve");
        let mut config = usar_server::Config::new(args.addr, data);
        config.static_dir = Some(super::serve::static_dir(&args.dir)?);
        config.replay_log = Some(args.log.clone());
        super::serve::serve(config, |addr| {
            println!("watch the replay at http://{addr}/index.html?mode=watch&log=/api/log");
        })
    };
    match serve() {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e:#}");
            EXIT_MALFORMED
        }
    }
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
