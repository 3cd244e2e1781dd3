//! `usar-server`: the authoritative trial server behind `usar serve`.
//!
//! Three people in three browsers play one mission: each session runs one
//! [`usar_core::trial::Trial`] at 4 Hz (times the team's speed) in its own
//! task, takes the participants' inputs over a WebSocket speaking
//! [`usar_core::protocol`], and sends each participant only their
//! [`PlayerFrame`](usar_core::trial::PlayerFrame)s (a whole frame first, then
//! [`FrameDelta`](usar_core::protocol::FrameDelta)s). Its log is appended to
//! `DATA/sessions/ID.jsonl` every tick ([`store`]).
//!
//! The parts, and what each keeps true:
//!
//! - [`conn`]: one task per WebSocket. *Invariant:* a connection is bound to
//!   at most one seat (or to spectating), fixed by its first message; every
//!   later message acts for that seat only, so nobody can act for another
//!   seat. Malformed, oversized and flooding messages are answered with an
//!   error (or a close) without reaching the session.
//! - [`session`]: one task per team, owning its lobby, its `Trial`, its log
//!   and its connections' outboxes. *Invariant:* nothing but the session
//!   task touches its trial, so ticks are serial and the log is in order; a
//!   participant's outbox only ever receives their own frames, the lobby and
//!   replies to them.
//! - [`store`]: the data directory; closes logs a killed server left open.
//! - [`stats`]: tick lateness and bytes sent, for `usar bench serve`.
//! - [`client`]: a protocol client (tests, the load benchmark).
//!
//! Sessions share nothing but the registry (team code → session), so one
//! misbehaving client or session cannot stall another, and sessions shard
//! across machines by team code (`docs/hosting.md`).

mod admin;
pub mod bench;
pub mod client;
mod conn;
mod session;
pub mod stats;
pub mod store;
pub mod study;

use anyhow::{Context, Result};
use axum::Router;
use axum::extract::{RawQuery, State, WebSocketUpgrade};
use axum::response::{IntoResponse, Redirect, Response};
use axum::routing::get;
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::mpsc;
use tower_http::services::ServeDir;
use usar_core::advisor::{AdvisorMode, Engine};
use usar_core::protocol::{ErrorCode, MAX_MESSAGE_BYTES, TeamOptions};

pub use stats::{Snapshot, Stats};
pub use store::Recovered;

/// WebSocket read buffer, per connection (messages are a few hundred bytes).
pub(crate) const READ_BUFFER: usize = 8 * 1024;

/// How a server runs.
#[derive(Clone, Debug)]
pub struct Config {
    pub addr: SocketAddr,
    /// Where session logs go (`DATA/sessions/ID.jsonl`).
    pub data: PathBuf,
    /// Directory of the page and its assets (`None`: the WebSocket only).
    pub static_dir: Option<PathBuf>,
    /// How long a dropped participant's seat is kept for them.
    pub grace: Duration,
    /// How long a connection's frames may wait unread (their wall time at
    /// the team's speed) before it counts as dropped: an AI takes the seat
    /// and the connection is closed, so the page reconnects.
    pub behind: Duration,
    /// The fastest a team may ask to play (ticks per 250 ms).
    pub max_speed: u32,
    /// List live sessions at `/api/sessions` (their ids let anyone watch).
    pub spectate: bool,
    /// Teams at once; more are refused.
    pub max_sessions: usize,
    /// How long a finished session stays to answer late messages.
    pub linger: Duration,
    /// Print a line per session start and end.
    pub verbose: bool,
    /// A finished log served at `/api/log` (`usar replay --serve`).
    pub replay_log: Option<PathBuf>,
    /// This instance's name, the prefix of its session ids, so a proxy in
    /// front of several instances can route a spectator by session id.
    pub instance: Option<String>,
    /// The advisor every session runs (by default the rules without the
    /// projection rule, whose forecaster this crate does not load).
    pub advisor: AdvisorSource,
    /// The experimenter console's token (`/admin`, `/api/admin/…`; `None`:
    /// the console is off). Never logged; see docs/admin.md.
    pub admin_token: Option<String>,
    /// The advisors study conditions may run, one per mode (`usar serve`
    /// loads the models of `on`); `rules` and `off` need none here.
    pub advisors: Vec<AdvisorSource>,
    /// The studies served (`usar serve --study FILE.toml`; docs/studies.md).
    pub studies: Vec<study::StudyConfig>,
    /// The studies' database: `sqlite://…` or `postgres://…` (`None`:
    /// `DATA/study.db`).
    pub db: Option<String>,
    /// The learned teammate a team may ask for (`TeamOptions::teammates`;
    /// `usar serve` loads it; `None`: such teams are refused).
    pub teammate: Option<LearnedTeammate>,
}

/// A learned teammate's model and the environment it was trained in (the
/// trial a team with learned teammates plays). Like the advisor's models,
/// it is loaded by the binary, so this crate never depends on a runtime.
#[derive(Clone, Debug)]
pub struct LearnedTeammate {
    /// The model's name (its card's), for messages.
    pub name: String,
    pub policy: Arc<dyn usar_core::agents::learned::Policy>,
    pub grid: usar_core::grid::GridConfig,
}

impl Config {
    pub fn new(addr: SocketAddr, data: PathBuf) -> Config {
        Config {
            addr,
            data,
            static_dir: None,
            grace: Duration::from_secs(60),
            behind: Duration::from_secs(8),
            max_speed: 50,
            spectate: false,
            max_sessions: 2000,
            linger: Duration::from_secs(60),
            verbose: false,
            replay_log: None,
            instance: None,
            advisor: AdvisorSource::rules(),
            admin_token: None,
            advisors: Vec::new(),
            studies: Vec::new(),
            db: None,
            teammate: None,
        }
    }

    /// The advisor of a study condition running `mode`.
    pub fn advisor_for(&self, mode: AdvisorMode) -> Option<AdvisorSource> {
        std::iter::once(&self.advisor)
            .chain(&self.advisors)
            .find(|a| a.mode == mode)
            .cloned()
            .or_else(|| match mode {
                AdvisorMode::Off => Some(AdvisorSource::off()),
                AdvisorMode::Rules => Some(AdvisorSource::rules()),
                AdvisorMode::On => None,
            })
    }
}

/// Where every session's advisor comes from: the condition it runs and a
/// maker of one engine per session. The maker is the binary's, so the
/// models it reads (the forecaster of the projection rule, the learned
/// gate) are loaded once by `usar serve` and this crate never depends on
/// their runtime.
#[derive(Clone)]
pub struct AdvisorSource {
    pub mode: AdvisorMode,
    make: Arc<dyn Fn() -> Engine + Send + Sync>,
}

impl AdvisorSource {
    /// Sessions run `make()` as condition `mode` (`Off` runs nothing).
    pub fn new(mode: AdvisorMode, make: impl Fn() -> Engine + Send + Sync + 'static) -> Self {
        AdvisorSource {
            mode,
            make: Arc::new(make),
        }
    }

    pub fn off() -> Self {
        AdvisorSource::new(AdvisorMode::Off, || Engine::new(Vec::new()))
    }

    /// Every rule but the projection rule, ungated.
    pub fn rules() -> Self {
        AdvisorSource::new(AdvisorMode::Rules, || Engine::with_all_rules(None))
    }

    /// A new session's advisor (`None` when the condition is off).
    pub fn engine(&self) -> Option<Engine> {
        (self.mode != AdvisorMode::Off).then(|| (self.make)())
    }
}

impl std::fmt::Debug for AdvisorSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AdvisorSource")
            .field("mode", &self.mode)
            .finish_non_exhaustive()
    }
}

/// What every task of one server shares.
#[derive(Debug)]
pub(crate) struct Shared {
    pub config: Config,
    pub store: store::Store,
    pub stats: Stats,
    pub registry: Mutex<Registry>,
    /// The studies and their database (empty without `--study`).
    pub studies: study::Studies,
}

impl Shared {
    /// The live session `id`, if there is one.
    pub(crate) fn session(&self, id: &str) -> Option<session::Handle> {
        self.registry
            .lock()
            .expect("registry lock")
            .ids
            .get(id)
            .cloned()
    }
}

/// The live sessions, by team code and by session id.
#[derive(Debug, Default)]
pub(crate) struct Registry {
    pub teams: BTreeMap<String, session::Handle>,
    pub ids: BTreeMap<String, session::Handle>,
}

/// A started server.
#[derive(Debug)]
pub struct Running {
    pub addr: SocketAddr,
    /// Logs an earlier run left open, closed at start.
    pub recovered: Vec<Recovered>,
    shared: Arc<Shared>,
    task: tokio::task::JoinHandle<std::io::Result<()>>,
}

impl Running {
    pub fn stats(&self) -> &Stats {
        &self.shared.stats
    }

    /// The live sessions, as `/api/sessions` lists them.
    pub fn sessions(&self) -> Vec<session::Status> {
        session::statuses(&self.shared)
    }

    /// The log file of session `id`.
    pub fn log_path(&self, id: &str) -> PathBuf {
        self.shared.store.path_of(id)
    }

    /// Serves until the task fails (or forever).
    pub async fn wait(self) -> Result<()> {
        self.task
            .await
            .context("the server task")?
            .context("serving")
    }

    /// Stops accepting and drops every session.
    pub fn abort(&self) {
        self.task.abort();
    }
}

/// Binds `config.addr`, closes interrupted logs, and serves in the background
/// of the current tokio runtime.
pub async fn start(config: Config) -> Result<Running> {
    if let Some(name) = &config.instance {
        anyhow::ensure!(
            !name.is_empty()
                && name.len() <= 32
                && name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-'),
            "an instance name is 1 to 32 letters, digits or '-'"
        );
    }
    let now = unix_ms();
    let (store, recovered) = store::Store::open(&config.data, now)?;
    let listener = tokio::net::TcpListener::bind(config.addr)
        .await
        .with_context(|| format!("binding {}", config.addr))?;
    let addr = listener.local_addr()?;
    let shared = Arc::new(Shared {
        config,
        store,
        stats: Stats::default(),
        registry: Mutex::new(Registry::default()),
        studies: study::Studies::default(),
    });
    // Before serving: the studies' database, and the missions a stop
    // interrupted marked as such.
    shared.studies.open(&shared).await?;
    let app = router(shared.clone());
    let task = tokio::spawn(async move { axum::serve(listener, app).await });
    Ok(Running {
        addr,
        recovered,
        shared,
        task,
    })
}

fn router(shared: Arc<Shared>) -> Router {
    let mut app = Router::new()
        .route("/ws", get(ws))
        .route("/play", get(play))
        .route("/api/sessions", get(sessions))
        .route("/api/log", get(log))
        .merge(admin::routes())
        .merge(study::routes());
    if let Some(dir) = &shared.config.static_dir {
        app = app.fallback_service(ServeDir::new(dir));
    }
    app.with_state(shared)
}

async fn ws(State(shared): State<Arc<Shared>>, upgrade: WebSocketUpgrade) -> Response {
    // Messages up to four times the protocol's limit are read and refused
    // with an error; larger ones close the connection (code 1009).
    // The read buffer is zeroed as it grows; the default (128 KiB) costs more
    // than everything else a tick does, for messages of a few hundred bytes.
    upgrade
        .read_buffer_size(READ_BUFFER)
        .max_message_size(4 * MAX_MESSAGE_BYTES)
        .max_frame_size(4 * MAX_MESSAGE_BYTES)
        .on_upgrade(move |socket| conn::serve(socket, shared))
}

/// `/play?team=CODE&…` is the link people share; the page is `index.html`.
async fn play(RawQuery(query): RawQuery) -> Redirect {
    let query = query.unwrap_or_default();
    let sep = if query.is_empty() { "" } else { "&" };
    Redirect::to(&format!("/index.html?mode=play{sep}{query}"))
}

async fn sessions(State(shared): State<Arc<Shared>>) -> Response {
    if !shared.config.spectate {
        return (
            axum::http::StatusCode::NOT_FOUND,
            "this server does not list its sessions (start it with --spectate)",
        )
            .into_response();
    }
    axum::Json(session::statuses(&shared)).into_response()
}

/// The log of `usar replay --serve`, read when asked (JSON Lines).
async fn log(State(shared): State<Arc<Shared>>) -> Response {
    use axum::http::{StatusCode, header};
    let Some(path) = &shared.config.replay_log else {
        return (StatusCode::NOT_FOUND, "no log is served here").into_response();
    };
    match tokio::fs::read(path).await {
        Ok(bytes) => ([(header::CONTENT_TYPE, "application/jsonl")], bytes).into_response(),
        Err(e) => (
            StatusCode::INTERNAL_SERVER_ERROR,
            format!("cannot read {}: {e}", path.display()),
        )
            .into_response(),
    }
}

/// Finds or creates the session of `team`.
pub(crate) fn session_for(
    shared: &Arc<Shared>,
    team: &str,
    options: Option<&TeamOptions>,
) -> Result<session::Handle, (ErrorCode, String)> {
    check_team_code(team)?;
    let mut reg = shared.registry.lock().expect("registry lock");
    if let Some(h) = reg.teams.get(team) {
        return Ok(h.clone());
    }
    if reg.teams.len() >= shared.config.max_sessions {
        return Err((
            ErrorCode::TeamFull,
            "the server is full; try again later".to_string(),
        ));
    }
    let setup = session::Setup::from_options(options, &shared.config)
        .map_err(|m| (ErrorCode::BadMessage, m))?;
    let id = new_session_id(&shared.config);
    Ok(spawn_session(shared, &mut reg, team, id, setup))
}

/// A new session id (prefixed with the instance's name).
pub(crate) fn new_session_id(config: &Config) -> String {
    match &config.instance {
        Some(name) => format!("{name}-{}", new_token()),
        None => new_token(),
    }
}

/// Registers and starts the session `id` of `team`.
pub(crate) fn spawn_session(
    shared: &Arc<Shared>,
    reg: &mut Registry,
    team: &str,
    id: String,
    setup: session::Setup,
) -> session::Handle {
    let (tx, rx) = mpsc::channel(session::INBOX);
    let advisor = setup.advisor_in(&shared.config).mode.name();
    let h = session::Handle::new(team.to_string(), id, setup.mission.clone(), advisor, tx);
    reg.teams.insert(team.to_string(), h.clone());
    reg.ids.insert(h.id.clone(), h.clone());
    tokio::spawn(session::run(shared.clone(), h.clone(), setup, rx));
    h
}

/// Team codes go into URLs and file names: letters, digits, `-` and `_`.
fn check_team_code(team: &str) -> Result<(), (ErrorCode, String)> {
    let ok = (1..=32).contains(&team.len())
        && team
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
    if ok {
        Ok(())
    } else {
        Err((
            ErrorCode::UnknownTeam,
            "a team code is 1 to 32 letters, digits, '-' or '_'".to_string(),
        ))
    }
}

/// 128 random bits as hex: session ids and resume tokens.
pub(crate) fn new_token() -> String {
    let mut b = [0u8; 16];
    getrandom::fill(&mut b).expect("the operating system's random source");
    b.iter().map(|x| format!("{x:02x}")).collect()
}

pub(crate) fn unix_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as i64)
}
