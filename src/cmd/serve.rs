//! `usar serve`: the trial server (`usar-server`): the page and its assets,
//! the WebSocket endpoint at `/ws` where teams of up to three people play
//! one mission on the server's authority, and the session logs under
//! `--data`. See `docs/hosting.md`.

use anyhow::{Context, Result};
use clap::Args;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;
use usar_core::advisor::AdvisorMode;
use usar_server::Config;

#[derive(Args, Debug)]
pub struct ServeArgs {
    /// Address to listen on (port 0: any free port; the printed URL names it).
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub addr: SocketAddr,
    /// Port on the --addr host (kept for scripts that only pick the port).
    #[arg(long)]
    pub port: Option<u16>,
    /// Directory of the page (the repository root holds index.html).
    #[arg(long, default_value = ".")]
    pub dir: PathBuf,
    /// Where session logs go (DATA/sessions/ID.jsonl).
    #[arg(long, default_value = "data")]
    pub data: PathBuf,
    /// Seconds a dropped participant's seat is kept for them (an AI plays it meanwhile).
    #[arg(long, default_value_t = 60)]
    pub grace_secs: u64,
    /// The fastest a team may ask to play, in ticks per 250 ms.
    #[arg(long, default_value_t = 50)]
    pub max_speed: u32,
    /// List live sessions at /api/sessions (anyone with a session id can watch it).
    #[arg(long)]
    pub spectate: bool,
    /// This instance's name, the prefix of its session ids (see docs/hosting.md).
    #[arg(long)]
    pub instance: Option<String>,
    /// The advisor every hosted session runs: rules (every rule, within its
    /// limits) or off. `on` (gated by the learned model) needs the model,
    /// which the server cannot run yet.
    #[arg(long, default_value = "rules", value_parser = parse_advisor)]
    pub advisor: AdvisorMode,
}

fn parse_advisor(s: &str) -> Result<AdvisorMode, String> {
    match AdvisorMode::parse(s)? {
        AdvisorMode::On => {
            Err("the server cannot run the learned gate yet (advisor on); use rules or off".into())
        }
        mode => Ok(mode),
    }
}

pub fn run(args: &ServeArgs) -> Result<()> {
    let mut addr = args.addr;
    if let Some(p) = args.port {
        addr.set_port(p);
    }
    let mut config = Config::new(addr, args.data.clone());
    config.static_dir = Some(static_dir(&args.dir)?);
    config.grace = Duration::from_secs(args.grace_secs);
    config.max_speed = args.max_speed;
    config.spectate = args.spectate;
    config.instance.clone_from(&args.instance);
    config.advisor = args.advisor;
    config.verbose = true;
    let page = if args.dir.join("index.html").is_file() {
        "index.html?mode=solo&mission=saturn-a&role=medic&seed=1"
    } else {
        ""
    };
    serve(config, |addr| {
        println!("serving {} at http://{addr}/{page}", args.dir.display());
        println!("play together: http://{addr}/play?team=CODE (any code; share the link)");
    })
}

/// Starts `config` on a runtime of its own and serves until killed; `ready`
/// is told the bound address first.
pub fn serve(config: Config, ready: impl FnOnce(SocketAddr)) -> Result<()> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    rt.block_on(async {
        let running = usar_server::start(config).await?;
        for r in &running.recovered {
            match &r.outcome {
                Ok(()) => println!(
                    "closed {} (interrupted at step {}; it replays with usar replay)",
                    r.path.display(),
                    r.steps
                ),
                Err(e) => eprintln!("could not close {}: {e}", r.path.display()),
            }
        }
        ready(running.addr);
        running.wait().await
    })
}

pub fn static_dir(dir: &Path) -> Result<PathBuf> {
    anyhow::ensure!(dir.is_dir(), "{} is not a directory", dir.display());
    Ok(dir.to_path_buf())
}
