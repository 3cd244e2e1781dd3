//! `usar serve`: the trial server (`usar-server`): the page and its assets,
//! the WebSocket endpoint at `/ws` where teams of up to three people play
//! one mission on the server's authority, and the session logs under
//! `--data`. See `docs/hosting.md`.

use crate::cmd::advisor::{AdvisorOpts, Advisors};
use anyhow::{Context, Result};
use clap::Args;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;
use usar_core::advisor::AdvisorMode;
use usar_forecast::PolicyModel;
use usar_server::{AdvisorSource, Config, LearnedTeammate};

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
    /// The advisor every hosted session runs: on (the rules, delivered when
    /// the learned gate expects them to help), rules (every rule, within its
    /// limits) or off; the same conditions as the page's `&advisor=`.
    #[arg(long, default_value = "on", value_parser = AdvisorMode::parse)]
    pub advisor: AdvisorMode,
    /// The experimenter console's token (/admin; docs/admin.md). Without
    /// it a new one is made at every start and printed once, in the
    /// console's link.
    #[arg(long, value_name = "TOKEN", conflicts_with = "no_admin")]
    pub admin_token: Option<String>,
    /// Serve no experimenter console.
    #[arg(long)]
    pub no_admin: bool,
    /// A study to run (TOML; docs/studies.md), reached at /study/NAME.
    /// Give it several times to run several studies.
    #[arg(long, value_name = "FILE.toml")]
    pub study: Vec<PathBuf>,
    /// The studies' database: `sqlite://PATH` or `postgres://…`, shared by
    /// every instance that serves the same study (default: DATA/study.db).
    #[arg(long, value_name = "URL")]
    pub db: Option<String>,
    /// The advisor's models; relative paths are read from the working
    /// directory, or else from --dir.
    #[command(flatten)]
    pub models: AdvisorOpts,
    /// The learned teammate a team may ask for (`&teammates=learned`;
    /// ONNX, its card beside it), read like the advisor's models.
    #[arg(long, default_value = crate::cmd::teammates::TEAMMATE_MODEL)]
    pub teammate_model: PathBuf,
    /// Serve no learned teammate (teams that ask for one are refused).
    #[arg(long)]
    pub no_teammate: bool,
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
    config.advisor = advisor_source(args, args.advisor)?;
    if !args.no_teammate {
        config.teammate = Some(teammate(args)?);
    }
    for path in &args.study {
        config
            .studies
            .push(usar_server::study::StudyConfig::load(path)?);
    }
    // The advisors the studies' conditions run, besides the default one.
    let mut modes: Vec<AdvisorMode> = config
        .studies
        .iter()
        .flat_map(|s| s.conditions.iter().map(|c| c.advisor))
        .filter(|m| *m != args.advisor)
        .collect();
    modes.sort_by_key(|m| m.name());
    modes.dedup();
    for mode in modes {
        config.advisors.push(advisor_source(args, mode)?);
    }
    config.db.clone_from(&args.db);
    config.verbose = true;
    let console = admin_token(args)?;
    config.admin_token = console.as_ref().map(|(t, _)| t.clone());
    let page = if args.dir.join("index.html").is_file() {
        "index.html?mode=solo&mission=saturn-a&role=medic&seed=1"
    } else {
        ""
    };
    let studies: Vec<String> = config.studies.iter().map(|s| s.name.clone()).collect();
    let teammate = config.teammate.as_ref().map(|t| t.name.clone());
    serve(config, |addr| {
        println!("serving {} at http://{addr}/{page}", args.dir.display());
        println!("play together: http://{addr}/play?team=CODE (any code; share the link)");
        if let Some(t) = &teammate {
            println!(
                "learned teammates ({t}): http://{addr}/index.html?mode=solo&teammates=learned&role=medic"
            );
        }
        for name in &studies {
            println!(
                "study {name}: http://{addr}/study/{name}?PROLIFIC_PID=ID&STUDY_ID=S&SESSION_ID=X"
            );
        }
        match &console {
            // The token is in the fragment, which browsers never send.
            Some((token, true)) => {
                println!("experimenter console: http://{addr}/admin#token={token}");
            }
            Some((_, false)) => {
                println!(
                    "experimenter console: http://{addr}/admin#token=TOKEN (your --admin-token)"
                );
            }
            None => {}
        }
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

/// The console's token and whether it was made here (and so is printed):
/// `--admin-token`, else 128 random bits; `None` with `--no-admin`.
fn admin_token(args: &ServeArgs) -> Result<Option<(String, bool)>> {
    if args.no_admin {
        return Ok(None);
    }
    if let Some(t) = &args.admin_token {
        anyhow::ensure!(
            (16..=256).contains(&t.len()) && t.bytes().all(|b| b.is_ascii_graphic()),
            "--admin-token must be 16 to 256 printable characters without spaces"
        );
        return Ok(Some((t.clone(), false)));
    }
    let mut b = [0u8; 16];
    getrandom::fill(&mut b).map_err(|e| anyhow::anyhow!("the system's random source: {e}"))?;
    Ok(Some((b.iter().map(|x| format!("{x:02x}")).collect(), true)))
}

/// A model path as given, or else under --dir.
fn under_dir(args: &ServeArgs, p: &Path) -> PathBuf {
    if p.is_relative() && !p.exists() {
        args.dir.join(p)
    } else {
        p.to_path_buf()
    }
}

/// The learned teammate, loaded once and shared by every session that asks.
fn teammate(args: &ServeArgs) -> Result<LearnedTeammate> {
    let path = under_dir(args, &args.teammate_model);
    let model = PolicyModel::from_path(&path).with_context(|| {
        format!(
            "loading the learned teammate {} (name another with --teammate-model, or serve with --no-teammate)",
            path.display()
        )
    })?;
    Ok(LearnedTeammate {
        name: model.card().name.clone(),
        grid: model.grid_config().clone(),
        policy: Arc::new(model),
    })
}

/// The sessions' advisor: its models loaded once, shared by every session.
fn advisor_source(args: &ServeArgs, mode: AdvisorMode) -> Result<AdvisorSource> {
    if mode == AdvisorMode::Off {
        return Ok(AdvisorSource::off());
    }
    let opts = AdvisorOpts {
        advisor_forecast: under_dir(args, &args.models.advisor_forecast),
        advisor_model: under_dir(args, &args.models.advisor_model),
    };
    let advisors = Advisors::load(&opts, &[mode]).with_context(|| {
        format!(
            "--advisor {} reads its models from static/models under the working directory or --dir; \
             name them with --advisor-forecast and --advisor-model, or serve with --advisor off",
            mode.name()
        )
    })?;
    // What a session will run, checked once here.
    advisors.engine(mode)?;
    Ok(AdvisorSource::new(mode, move || {
        advisors
            .engine(mode)
            .expect("checked at start")
            .expect("not off")
    }))
}

pub fn static_dir(dir: &Path) -> Result<PathBuf> {
    anyhow::ensure!(dir.is_dir(), "{} is not a directory", dir.display());
    Ok(dir.to_path_buf())
}
