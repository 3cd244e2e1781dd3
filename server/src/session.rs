//! One team's session: the lobby, then one `Trial` ticking at 4 Hz (times
//! the team's speed), in one task that owns everything about it.
//!
//! Seats: a person holds a seat from their hello until they leave; a lost
//! connection keeps the seat for the grace period while a planning agent
//! plays it (logged), and a hello with the seat's resume token takes it
//! back mid-mission (the participant gets what they had seen, then a whole
//! frame). After the grace period the agent keeps the seat. Free seats are
//! played by planning agents from the start.
//!
//! Inputs are tagged with the step of the frame they were made on; each
//! tick takes the oldest queued input of every person; one made on an
//! earlier frame than the last is applied now and logged as late.
//!
//! The trial runs the server's advisor (`Config::advisor`; `usar serve
//! --advisor`), or the one its [`Setup`] names (a study condition's): its
//! interventions reach the receivers' frames and the log, and what it held
//! back the log only.
//!
//! A study's session ([`Reserve`]) has its seats reserved for its
//! participants: only their resume tokens join, it starts when they are all
//! connected (or after the join timeout, AI teammates playing the seats of
//! those who are not), and it reports seats lost past the grace period and
//! its end (after the log is on disk) to the study.

use crate::Shared;
use crate::store::LogFile;
use axum::extract::ws::Message;
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{mpsc, oneshot, watch};
use tokio::time::{Interval, MissedTickBehavior};
use usar_core::agents::learned::Policy;
use usar_core::catalog::Catalog;
use usar_core::grid::layout::{OBJECT, STATE};
use usar_core::grid::{AgentInput, GridConfig, N_AGENTS};
use usar_core::log::{INTERVENTION_DURATION_MS, Intervention, InterventionData};
use usar_core::log::{LateInput, Message as LogLine, SeatReason, StopReason, VictimCounts};
use usar_core::protocol::{
    ClientMsg, ErrorCode, FrameDelta, MAX_MESSAGE_BYTES, PROTOCOL_VERSION, QuickChatOption,
    SeatInfo, ServerMsg, TeamOptions, Teammates,
};
use usar_core::role::Role;
use usar_core::trial::{LogSpec, PlayerFrame, Seat, Trial, TrialConfig};

/// Events a session's inbox holds before senders wait (or, for inputs, are
/// told the session is busy).
pub const INBOX: usize = 256;
/// Inputs a person may have queued (two seconds of play).
const MAX_QUEUED: usize = 8;
/// Longest display name, in characters.
const MAX_NAME: usize = 40;
/// A lobby nobody is connected to closes after this.
const EMPTY_LOBBY: Duration = Duration::from_secs(300);
/// Cells per recall message (each about a dozen bytes of JSON).
const RECALL_CHUNK: usize = 3000;

/// A connection as a session sees it: its id, its outbox, and the switch
/// that closes it.
#[derive(Clone, Debug)]
pub struct Conn {
    pub id: u64,
    pub tx: mpsc::Sender<Message>,
    pub kick: Arc<watch::Sender<bool>>,
}

impl Conn {
    /// Messages waiting in the outbox.
    pub fn queued(&self) -> usize {
        self.tx.max_capacity() - self.tx.capacity()
    }

    /// Closes the connection (the page reconnects and, with its token,
    /// takes its seat back with a whole frame), even if it is not reading.
    pub fn kick(&self) {
        let _ = self.kick.send(true);
    }
}

/// Messages per second a team playing at `speed` gets: one frame a tick.
pub fn frames_per_second(speed: u32) -> usize {
    4 * speed.max(1) as usize
}

/// The seats of a study's session, reserved for its participants.
#[derive(Clone, Debug)]
pub struct Reserve {
    pub seats: [Option<ReservedSeat>; N_AGENTS],
    /// Starts without those not connected by then.
    pub join_timeout: Duration,
    /// The grace period of this session (instead of the server's).
    pub grace: Duration,
    /// A participant away past the grace period ends the mission (else an
    /// AI keeps their seat).
    pub end_on_drop: bool,
    pub report: mpsc::UnboundedSender<Report>,
}

/// A participant's seat: their display name, their id in the log (a
/// pseudonym) and the resume token that joins it.
#[derive(Clone, Debug)]
pub struct ReservedSeat {
    pub name: String,
    pub pid: String,
    pub token: String,
}

/// What a study's session tells its study.
#[derive(Clone, Debug)]
pub enum Report {
    /// Seat `seat`'s participant was away past the grace period; an AI
    /// keeps the seat and the mission goes on.
    SeatGone { session: String, seat: u8 },
    /// The session is over, its log closed (`synced`: and on disk).
    Ended {
        session: String,
        /// The mission ran to its end.
        completed: bool,
        /// Seats whose participant was away past the grace period.
        dropped: Vec<u8>,
        synced: bool,
    },
}

/// What connections tell their session.
#[derive(Debug)]
pub enum Event {
    /// A hello: take a seat, or take one back with `resume`. The reply is
    /// the team's speed, or `None` when refused (the reason went to the outbox).
    Join {
        conn: Conn,
        name: String,
        role: Option<Role>,
        resume: Option<String>,
        reply: oneshot::Sender<Option<u32>>,
    },
    /// A message from connection `conn` (the session knows its seat).
    Msg {
        conn: u64,
        msg: ClientMsg,
    },
    /// Connection `conn` closed.
    Gone {
        conn: u64,
    },
    Watch {
        conn: Conn,
    },
    Unwatch {
        conn: u64,
    },
    /// The experimenter's console asks something of the session
    /// (`crate::admin`); the reply says what was done, or why not.
    Admin {
        action: AdminAction,
        reply: oneshot::Sender<Result<String, String>>,
    },
    /// The participant logged as `pid` is removed from the study: an AI
    /// takes their seat for good and their connection is closed.
    Remove {
        pid: String,
    },
}

/// What the experimenter's console may do to a session.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum AdminAction {
    /// Stops the trial's clock: no tick until `Resume` (both logged as
    /// interventions of kind `pause` and `resume` from the experimenter).
    Pause,
    Resume,
    /// Ends the mission now (stop reason `aborted`).
    End,
    /// A chat line from the experimenter that only seat `seat` sees.
    Message {
        seat: usize,
        text: String,
    },
    /// A Wizard-of-Oz intervention: delivered to `seats` like an advisor's
    /// and logged as one, from advisor `experimenter`.
    Intervene {
        seats: Vec<usize>,
        text: String,
        kind: String,
    },
    /// The person in `seat` is removed: an AI plays the seat for good.
    Remove {
        seat: usize,
    },
}

/// The advisor id of everything the experimenter sends by hand.
pub const EXPERIMENTER: &str = "experimenter";
/// Interventions a session keeps for the console.
const RECENT_INTERVENTIONS: usize = 30;

/// A session as the experimenter's console sees it (never shown to
/// participants or at `/api/sessions`: it names people).
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Detail {
    pub paused: bool,
    pub speed: u32,
    /// The advisor condition the trial runs: `on`, `rules` or `off` (a
    /// study condition's, or the server's).
    pub advisor: &'static str,
    /// The latest tick's lateness (ms; the worst of the last half second).
    pub tick_lag_ms: u32,
    pub players: Vec<PlayerStatus>,
    /// Advisor interventions delivered, and candidates held back.
    pub delivered: u32,
    pub withheld: u32,
    /// Interventions and messages the experimenter sent by hand.
    pub by_hand: u32,
    /// The latest interventions (delivered, held back, by hand), oldest first.
    pub recent: Vec<InterventionData>,
}

/// One seat, for the console.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct PlayerStatus {
    pub seat: u8,
    pub role: &'static str,
    /// The person's display name and id in the log (`None`: nobody, an AI's seat).
    pub name: Option<String>,
    pub pid: Option<String>,
    /// A person plays the seat now (else an AI teammate).
    pub human: bool,
    pub connected: bool,
    /// Away past the grace period, left, or removed.
    pub gone: bool,
    /// The page's last reports.
    pub rtt_ms: Option<u32>,
    pub behind: Option<u32>,
    pub hidden: bool,
    pub focus_losses: u32,
    /// Messages waiting in the connection's outbox.
    pub queued: u32,
}

/// What a page last reported (`ClientMsg::Report`).
#[derive(Clone, Copy, Debug, Default)]
struct Net {
    rtt_ms: Option<u32>,
    behind: Option<u32>,
    hidden: bool,
    focus_losses: u32,
}

/// The console's side of a session.
#[derive(Debug, Default)]
struct Console {
    paused: bool,
    net: [Net; N_AGENTS],
    lag_ms: u32,
    delivered: u32,
    withheld: u32,
    by_hand: u32,
    recent: VecDeque<InterventionData>,
}

impl Console {
    fn keep(&mut self, i: &InterventionData) {
        if self.recent.len() >= RECENT_INTERVENTIONS {
            self.recent.pop_front();
        }
        self.recent.push_back(i.clone());
    }
}

/// How to reach a session, and what it says about itself.
#[derive(Clone, Debug)]
pub struct Handle {
    pub id: String,
    pub team: String,
    pub tx: mpsc::Sender<Event>,
    status: Arc<Mutex<Status>>,
    detail: Arc<Mutex<Detail>>,
}

/// A session as `/api/sessions` lists it.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Status {
    pub session: String,
    pub team: String,
    pub mission: String,
    /// `lobby`, `running` or `ended`.
    pub state: &'static str,
    pub step: u32,
    pub score: u32,
    /// People holding a seat, and of those, connected now.
    pub people: u32,
    pub connected: u32,
}

impl Handle {
    /// `advisor` is the advisor's name, shown before the first refresh.
    pub fn new(
        team: String,
        id: String,
        mission: String,
        advisor: &'static str,
        tx: mpsc::Sender<Event>,
    ) -> Handle {
        let status = Status {
            session: id.clone(),
            team: team.clone(),
            mission,
            state: "lobby",
            step: 0,
            score: 0,
            people: 0,
            connected: 0,
        };
        Handle {
            id,
            team,
            tx,
            status: Arc::new(Mutex::new(status)),
            detail: Arc::new(Mutex::new(Detail {
                advisor,
                ..Detail::default()
            })),
        }
    }

    pub fn status(&self) -> Status {
        self.status.lock().expect("status lock").clone()
    }

    /// What the console shows (refreshed every half second).
    pub fn detail(&self) -> Detail {
        self.detail.lock().expect("detail lock").clone()
    }
}

pub fn statuses(shared: &Shared) -> Vec<Status> {
    let reg = shared.registry.lock().expect("registry lock");
    reg.ids
        .values()
        .map(|h| h.status.lock().expect("status lock").clone())
        .collect()
}

/// The trial a team asked for (checked when the session is made).
#[derive(Clone, Debug)]
pub struct Setup {
    pub mission: String,
    pub seed: u64,
    pub speed: u32,
    pub grid: GridConfig,
    /// A study's seats (`None`: anyone may join).
    pub reserve: Option<Reserve>,
    /// The advisor, when not the server's (a study condition's).
    pub advisor: Option<crate::AdvisorSource>,
    /// The model of the AI seats, when the team asked for learned
    /// teammates (else the planning agents play them).
    pub learned: Option<Arc<dyn Policy>>,
}

impl Setup {
    /// The advisor this trial runs: its own, or else the server's.
    pub fn advisor_in<'a>(&'a self, config: &'a crate::Config) -> &'a crate::AdvisorSource {
        self.advisor.as_ref().unwrap_or(&config.advisor)
    }

    /// Who plays a seat no person holds, or one a person left.
    pub fn ai_seat(&self) -> Seat {
        if self.learned.is_some() {
            Seat::Learned
        } else {
            Seat::Planner
        }
    }

    /// The trial a team's options ask for, within the server's limits.
    pub fn from_options(o: Option<&TeamOptions>, config: &crate::Config) -> Result<Setup, String> {
        Setup::with_max_speed(o, config.max_speed, config.teammate.as_ref())
    }

    /// [`Setup::from_options`] with a speed limit of its own and `teammate`
    /// the learned teammate the server has, if any.
    pub fn with_max_speed(
        o: Option<&TeamOptions>,
        max_speed: u32,
        teammate: Option<&crate::LearnedTeammate>,
    ) -> Result<Setup, String> {
        let d = TeamOptions::default();
        let o = o.unwrap_or(&d);
        if o.teammates == Some(Teammates::Learned) {
            return Setup::learned(o, max_speed, teammate);
        }
        let mission = o.mission.clone().unwrap_or_else(|| "saturn-a".to_string());
        Catalog::shared()
            .mission(&mission)
            .map_err(|e| e.to_string())?;
        if o.mission_steps.is_some_and(|s| s == 0 || s > 3600) {
            return Err("mission_steps must be 1 to 3600".to_string());
        }
        let grid = GridConfig {
            mission: mission.clone(),
            planning: o.planning.unwrap_or(true),
            mission_steps: o.mission_steps,
            ..GridConfig::default()
        };
        grid.validate().map_err(|e| e.to_string())?;
        Ok(Setup {
            mission,
            seed: o.seed.unwrap_or_else(new_seed),
            speed: check_speed(o.speed, max_speed)?,
            grid,
            reserve: None,
            advisor: None,
            learned: None,
        })
    }

    /// A team with learned teammates plays the environment the model was
    /// trained in (its card's config): the mission and its length are the
    /// model's, so a team may not name them.
    fn learned(
        o: &TeamOptions,
        max_speed: u32,
        teammate: Option<&crate::LearnedTeammate>,
    ) -> Result<Setup, String> {
        let Some(t) = teammate else {
            return Err("this server has no learned teammate (usar serve --teammate-model)".into());
        };
        let named = [
            ("mission", o.mission.is_some()),
            ("mission_steps", o.mission_steps.is_some()),
            ("planning", o.planning.is_some()),
        ];
        if let Some((field, _)) = named.iter().find(|(_, set)| *set) {
            return Err(format!(
                "{field}: learned teammates play the environment their model {} was trained in \
                 (mission {}, region {}); leave {field} out",
                t.name, t.grid.mission, t.grid.region
            ));
        }
        Ok(Setup {
            mission: t.grid.mission.clone(),
            seed: o.seed.unwrap_or_else(new_seed),
            speed: check_speed(o.speed, max_speed)?,
            grid: t.grid.clone(),
            reserve: None,
            advisor: None,
            learned: Some(t.policy.clone()),
        })
    }
}

fn check_speed(speed: Option<u32>, max_speed: u32) -> Result<u32, String> {
    let speed = speed.unwrap_or(1);
    if speed == 0 || speed > max_speed {
        return Err(format!(
            "speed {speed} is not allowed here (1 to {max_speed})"
        ));
    }
    Ok(speed)
}

/// A seed from the operating system's entropy (recorded in the log).
fn new_seed() -> u64 {
    let mut b = [0u8; 8];
    getrandom::fill(&mut b).expect("the operating system's random source");
    usar_core::seed::parent_from_entropy(b)
}

/// A person holding a seat.
#[derive(Debug)]
struct Occupant {
    name: String,
    /// The participant id in the log (the name, made unique in the team).
    pid: String,
    token: String,
    conn: Option<Conn>,
    /// When the connection was lost.
    away_since: Option<Instant>,
    /// The grace period ran out (or they left): the AI keeps the seat.
    gone: bool,
    /// Removed from the study (gone, not dropped).
    removed: bool,
    /// The last frame sent on the current connection (deltas are from it).
    last: Option<PlayerFrame>,
    /// Object and state of every cell when last shown to them (0: never).
    recall: Vec<[u8; 2]>,
    queue: VecDeque<(AgentInput, u32)>,
}

struct Session {
    shared: Arc<Shared>,
    handle: Handle,
    setup: Setup,
    seats: [Option<Occupant>; N_AGENTS],
    trial: Option<Trial>,
    log: Option<LogFile>,
    spectators: Vec<Conn>,
    ended: Option<ServerMsg>,
    ended_at: Option<Instant>,
    empty_since: Option<Instant>,
    frame: PlayerFrame,
    /// The session cannot go on (its log cannot be written).
    broken: bool,
    console: Console,
    created: Instant,
    /// The study was told of the end.
    reported: bool,
}

pub async fn run(shared: Arc<Shared>, handle: Handle, setup: Setup, mut rx: mpsc::Receiver<Event>) {
    let mut s = Session {
        shared,
        handle,
        setup,
        seats: Default::default(),
        trial: None,
        log: None,
        spectators: Vec::new(),
        ended: None,
        ended_at: None,
        empty_since: Some(Instant::now()),
        frame: PlayerFrame::default(),
        broken: false,
        console: Console::default(),
        created: Instant::now(),
        reported: false,
    };
    s.reserve_seats();
    let mut ticker: Option<Interval> = None;
    let mut house = tokio::time::interval(Duration::from_millis(500));
    loop {
        tokio::select! {
            ev = rx.recv() => match ev {
                Some(ev) => s.handle(ev, &mut ticker),
                None => break,
            },
            due = next_tick(&mut ticker) => s.tick(due.into_std()),
            _ = house.tick() => {
                s.housekeeping();
                if s.join_due() {
                    s.start(&mut ticker);
                }
                if s.should_close() {
                    break;
                }
            }
        }
        // A mission ends on its last tick, or earlier when everyone has
        // left for good (housekeeping): either way no tick comes after.
        if s.ended.is_some() {
            ticker = None;
        }
        if s.broken {
            break;
        }
    }
    s.close();
}

async fn next_tick(t: &mut Option<Interval>) -> tokio::time::Instant {
    match t {
        Some(t) => t.tick().await,
        None => std::future::pending().await,
    }
}

fn text(msg: &ServerMsg) -> Message {
    Message::Text(msg.encode().into())
}

impl Session {
    fn now_ms(&self) -> i64 {
        crate::unix_ms()
    }

    /// Sends to one connection; a connection that cannot keep up is dropped
    /// (its writer ends when its outbox is gone).
    /// Messages a connection may have waiting before it counts as too far
    /// behind: [`crate::Config::behind`] of this team's frames.
    fn behind_limit(&self) -> usize {
        let per_second = frames_per_second(self.setup.speed) as f64;
        ((self.shared.config.behind.as_secs_f64() * per_second).ceil() as usize).max(1)
    }

    fn send(&self, conn: &Conn, msg: Message) -> bool {
        conn.tx.try_send(msg).is_ok()
    }

    fn handle(&mut self, ev: Event, ticker: &mut Option<Interval>) {
        match ev {
            Event::Join {
                conn,
                name,
                role,
                resume,
                reply,
            } => {
                let fresh = resume.is_none();
                let seat = match resume {
                    Some(token) => self.resume(&conn, &token),
                    None => self.join(&conn, &name, role),
                };
                if let Err((code, message)) = &seat {
                    self.shared.stats.refused();
                    let m = ServerMsg::Error {
                        code: *code,
                        message: message.clone(),
                    };
                    self.send(&conn, text(&m));
                }
                let _ = reply.send(seat.is_ok().then_some(self.setup.speed));
                if let Ok(seat) = seat {
                    if fresh {
                        self.console.net[usize::from(seat)] = Net::default();
                    }
                    self.welcomed(seat, ticker);
                }
            }
            Event::Msg { conn, msg } => self.message(conn, msg, ticker),
            Event::Gone { conn } => self.gone(conn, false),
            Event::Watch { conn } => self.watch(conn),
            Event::Unwatch { conn } => self.spectators.retain(|c| c.id != conn),
            Event::Admin { action, reply } => {
                let r = self.admin(action, ticker);
                self.publish();
                let _ = reply.send(r);
            }
            Event::Remove { pid } => self.remove(&pid),
        }
    }

    /// A study's participants hold their seats from the start, connected
    /// or not.
    fn reserve_seats(&mut self) {
        let Some(r) = &self.setup.reserve else { return };
        let cells = Catalog::shared()
            .plan(&self.setup.mission, &self.setup.grid.region)
            .map_or(0, |p| p.building.len());
        for (i, seat) in r.seats.iter().enumerate() {
            if let Some(seat) = seat {
                self.seats[i] = Some(Occupant {
                    name: clean_name(&seat.name),
                    pid: seat.pid.clone(),
                    token: seat.token.clone(),
                    conn: None,
                    away_since: None,
                    gone: false,
                    removed: false,
                    last: None,
                    recall: vec![[0, 0]; cells],
                    queue: VecDeque::new(),
                });
            }
        }
    }

    fn grace(&self) -> Duration {
        self.setup
            .reserve
            .as_ref()
            .map_or(self.shared.config.grace, |r| r.grace)
    }

    /// A study's session waited long enough for its people.
    fn join_due(&self) -> bool {
        self.lobby_open()
            && self
                .setup
                .reserve
                .as_ref()
                .is_some_and(|r| self.created.elapsed() >= r.join_timeout)
    }

    fn report(&self, r: Report) {
        if let Some(reserve) = &self.setup.reserve {
            let _ = reserve.report.send(r);
        }
    }

    /// The experimenter removed `pid`: an AI plays the seat for good.
    fn remove(&mut self, pid: &str) {
        let Some(i) = self
            .seats
            .iter()
            .position(|o| o.as_ref().is_some_and(|o| o.pid == pid))
        else {
            return;
        };
        let occ = self.seats[i].as_mut().expect("found");
        if let Some(c) = occ.conn.take() {
            let m = ServerMsg::Error {
                code: ErrorCode::Ended,
                message: "the experimenter has removed you from the study".into(),
            };
            let _ = c.tx.try_send(text(&m));
            c.kick();
        }
        occ.last = None;
        occ.queue.clear();
        occ.gone = true;
        occ.removed = true;
        self.leave_to_ai(i);
        self.broadcast_lobby();
    }

    /// Seat `i`'s person has left the running trial for good: a planning
    /// agent plays the seat from now on (both logged).
    fn leave_to_ai(&mut self, i: usize) {
        if let Some(trial) = self.trial.as_mut()
            && self.ended.is_none()
        {
            let now = crate::unix_ms();
            if trial.seats()[i].is_human() {
                let _ = trial.set_seat(i, self.setup.ai_seat(), SeatReason::Disconnected, now);
            }
            let _ = trial.seat_left(i, now);
            self.write_pending();
        }
    }

    fn lobby_open(&self) -> bool {
        self.trial.is_none() && self.ended.is_none()
    }

    fn join(
        &mut self,
        conn: &Conn,
        name: &str,
        role: Option<Role>,
    ) -> Result<u8, (ErrorCode, String)> {
        if self.ended.is_some() {
            return Err((ErrorCode::Ended, "this team's mission is over".into()));
        }
        if self.trial.is_some() {
            return Err((
                ErrorCode::TeamFull,
                "this team's mission has already started".into(),
            ));
        }
        if self.setup.reserve.is_some() {
            return Err((
                ErrorCode::BadResume,
                "this team's seats are reserved for a study; join from the study page".into(),
            ));
        }
        let free: Vec<usize> = (0..N_AGENTS).filter(|&i| self.seats[i].is_none()).collect();
        let seat = match role {
            Some(r) => {
                let i = self
                    .setup
                    .grid
                    .roles
                    .iter()
                    .position(|&x| x == r)
                    .unwrap_or(0);
                if !free.contains(&i) {
                    return Err((
                        ErrorCode::RoleTaken,
                        format!("the {} seat is taken", r.name()),
                    ));
                }
                i
            }
            None => *free.first().ok_or((
                ErrorCode::TeamFull,
                "this team is full (three people are in it)".to_string(),
            ))?,
        };
        let name = clean_name(name);
        let pid = self.unique_pid(&name);
        let cells = Catalog::shared()
            .plan(&self.setup.mission, &self.setup.grid.region)
            .map_or(0, |p| p.building.len());
        self.seats[seat] = Some(Occupant {
            name,
            pid,
            token: crate::new_token(),
            conn: Some(conn.clone()),
            away_since: None,
            gone: false,
            removed: false,
            last: None,
            recall: vec![[0, 0]; cells],
            queue: VecDeque::new(),
        });
        Ok(seat as u8)
    }

    fn unique_pid(&self, name: &str) -> String {
        let taken = |p: &str| {
            self.seats.iter().flatten().any(|o| o.pid == p)
                || self
                    .setup
                    .grid
                    .roles
                    .iter()
                    .enumerate()
                    .any(|(i, r)| format!("{}-{i}", r.name()) == p)
        };
        let mut pid = name.to_string();
        let mut k = 2;
        while taken(&pid) {
            pid = format!("{name} ({k})");
            k += 1;
        }
        pid
    }

    fn resume(&mut self, conn: &Conn, token: &str) -> Result<u8, (ErrorCode, String)> {
        let seat = self
            .seats
            .iter()
            .position(|o| o.as_ref().is_some_and(|o| o.token == token))
            .ok_or((
                ErrorCode::BadResume,
                "this resume token is not valid for this team".to_string(),
            ))?;
        let occ = self.seats[seat].as_mut().expect("found");
        if occ.gone {
            return Err((
                ErrorCode::BadResume,
                "you were away longer than the grace period; an AI teammate keeps your seat".into(),
            ));
        }
        if self.ended.is_some() {
            return Err((ErrorCode::Ended, "this team's mission is over".into()));
        }
        if occ.conn.is_some() {
            return Err((
                ErrorCode::RoleTaken,
                "your seat is open in another tab or window; close it first".into(),
            ));
        }
        occ.conn = Some(conn.clone());
        occ.away_since = None;
        occ.last = None;
        if let Some(trial) = self.trial.as_mut()
            && !trial.seats()[seat].is_human()
        {
            let now = crate::unix_ms();
            let to = Seat::human(occ.pid.clone());
            if let Err(e) = trial.set_seat(seat, to, SeatReason::Returned, now) {
                return Err((ErrorCode::Ended, e.to_string()));
            }
            self.write_pending();
        }
        Ok(seat as u8)
    }

    /// Tells a new (or returning) person where they are.
    fn welcomed(&mut self, seat: u8, ticker: &mut Option<Interval>) {
        let i = usize::from(seat);
        let occ = self.seats[i].as_ref().expect("a welcomed seat is held");
        let conn = occ.conn.clone().expect("a welcomed seat is connected");
        let welcome = ServerMsg::Welcome {
            protocol: PROTOCOL_VERSION,
            team: self.handle.team.clone(),
            seat,
            role: self.setup.grid.roles[i],
            resume: occ.token.clone(),
            mission: self.setup.mission.clone(),
            speed: self.setup.speed,
            quick_chat: quick_chat(),
            config: Some(Box::new(self.setup.grid.clone())),
        };
        self.send(&conn, text(&welcome));
        if self.trial.is_some() {
            let cells: Vec<(u32, [u8; 2])> = occ
                .recall
                .iter()
                .enumerate()
                .filter(|(_, r)| **r != [0, 0])
                .map(|(c, r)| (c as u32, *r))
                .collect();
            for chunk in cells.chunks(RECALL_CHUNK) {
                let m = ServerMsg::Recall {
                    cells: chunk.to_vec(),
                };
                self.send(&conn, text(&m));
            }
            self.send_frame(i);
        }
        self.empty_since = None;
        self.broadcast_lobby();
        // The third person starts the mission; a study's session starts
        // when all its participants are connected.
        let all_here = match &self.setup.reserve {
            Some(_) => self
                .seats
                .iter()
                .flatten()
                .all(|o| o.gone || o.conn.is_some()),
            None => self.seats.iter().all(|o| o.is_some()),
        };
        if self.lobby_open() && all_here {
            self.start(ticker);
        }
    }

    /// The seat connection `conn` holds.
    fn seat_of(&self, conn: u64) -> Option<usize> {
        self.seats.iter().position(|o| {
            o.as_ref()
                .is_some_and(|o| o.conn.as_ref().is_some_and(|c| c.id == conn))
        })
    }

    fn message(&mut self, conn: u64, msg: ClientMsg, ticker: &mut Option<Interval>) {
        // A connection that no longer holds a seat has nothing to say.
        let Some(i) = self.seat_of(conn) else {
            return;
        };
        let occ = self.seats[i].as_mut().expect("seat_of found it");
        let c = occ.conn.clone().expect("seat_of found it connected");
        let refuse = |s: &Session, code: ErrorCode, message: &str| {
            s.shared.stats.refused();
            let m = ServerMsg::Error {
                code,
                message: message.to_string(),
            };
            s.send(&c, text(&m));
        };
        match msg {
            ClientMsg::Role { .. } | ClientMsg::Start if self.setup.reserve.is_some() => {
                refuse(
                    self,
                    ErrorCode::BadMessage,
                    "a study's seats and start are set by the study",
                );
            }
            ClientMsg::Role { role } => {
                if !self.lobby_open() {
                    return refuse(
                        self,
                        ErrorCode::BadMessage,
                        "seats are fixed once the mission starts",
                    );
                }
                let Some(j) = self.setup.grid.roles.iter().position(|&r| r == role) else {
                    return refuse(self, ErrorCode::BadMessage, "this mission has no such role");
                };
                if j == i {
                    return;
                }
                if self.seats[j].is_some() {
                    return refuse(
                        self,
                        ErrorCode::RoleTaken,
                        &format!("the {} seat is taken", role.name()),
                    );
                }
                self.seats[j] = self.seats[i].take();
                self.console.net.swap(i, j);
                let m = ServerMsg::Welcome {
                    protocol: PROTOCOL_VERSION,
                    team: self.handle.team.clone(),
                    seat: j as u8,
                    role,
                    resume: self.seats[j].as_ref().expect("moved").token.clone(),
                    mission: self.setup.mission.clone(),
                    speed: self.setup.speed,
                    quick_chat: quick_chat(),
                    config: Some(Box::new(self.setup.grid.clone())),
                };
                self.send(&c, text(&m));
                self.broadcast_lobby();
            }
            ClientMsg::Start => {
                if self.lobby_open() {
                    self.start(ticker);
                }
            }
            ClientMsg::Input { tick, input } => {
                let Some(trial) = &self.trial else {
                    return refuse(self, ErrorCode::BadMessage, "the mission has not started");
                };
                if self.ended.is_some() {
                    return refuse(self, ErrorCode::Ended, "the mission is over");
                }
                if tick > trial.step_count() {
                    return refuse(
                        self,
                        ErrorCode::BadMessage,
                        &format!(
                            "input for step {tick}, but the mission is at step {}",
                            trial.step_count()
                        ),
                    );
                }
                if occ.queue.len() >= MAX_QUEUED {
                    return refuse(
                        self,
                        ErrorCode::Flooding,
                        "inputs arrive faster than the mission runs; dropped",
                    );
                }
                occ.queue.push_back((input, tick));
            }
            ClientMsg::Chat { text: line, to } => {
                let Some(trial) = self.trial.as_mut() else {
                    return refuse(
                        self,
                        ErrorCode::BadMessage,
                        "chat opens when the mission starts",
                    );
                };
                if self.ended.is_some() {
                    return refuse(self, ErrorCode::Ended, "the mission is over");
                }
                let roles = self.setup.grid.roles;
                let to: Vec<usize> = to
                    .iter()
                    .filter_map(|r| roles.iter().position(|x| x == r))
                    .collect();
                let now = crate::unix_ms();
                if let Err(e) = trial.chat(i, &to, &line, now) {
                    return refuse(self, ErrorCode::BadMessage, &e.to_string());
                }
                self.write_pending();
            }
            ClientMsg::Ping { nonce, client_ms } => {
                let tick = self.trial.as_ref().map_or(0, Trial::step_count);
                let m = ServerMsg::Pong {
                    nonce,
                    client_ms,
                    tick,
                };
                self.send(&c, text(&m));
            }
            ClientMsg::Leave => self.gone(conn, true),
            ClientMsg::Report {
                rtt_ms,
                behind,
                hidden,
            } => {
                let net = &mut self.console.net[i];
                if hidden && !net.hidden {
                    net.focus_losses += 1;
                }
                net.hidden = hidden;
                net.rtt_ms = rtt_ms.or(net.rtt_ms);
                net.behind = behind.or(net.behind);
            }
            ClientMsg::Hello { .. } | ClientMsg::Watch { .. } => {}
        }
    }

    /// Connection `conn` is gone (or its person left for good).
    fn gone(&mut self, conn: u64, left: bool) {
        let Some(i) = self.seat_of(conn) else {
            return;
        };
        let occ = self.seats[i].as_mut().expect("seat_of found it");
        occ.conn = None;
        occ.last = None;
        occ.queue.clear();
        occ.away_since = Some(Instant::now());
        let lobby = self.trial.is_none() && self.ended.is_none();
        if lobby && left && self.setup.reserve.is_none() {
            self.seats[i] = None;
        } else if let Some(trial) = self.trial.as_mut()
            && self.ended.is_none()
        {
            let now = crate::unix_ms();
            if trial.seats()[i].is_human() {
                let _ = trial.set_seat(i, self.setup.ai_seat(), SeatReason::Disconnected, now);
            }
            if left {
                occ.gone = true;
                let _ = trial.seat_left(i, now);
            }
            self.write_pending();
        }
        self.broadcast_lobby();
    }

    fn watch(&mut self, conn: Conn) {
        if let Some(log) = &self.log {
            match std::fs::read_to_string(log.path())
                .map_err(|e| e.to_string())
                .and_then(|t| usar_core::log::parse_log(&t).map_err(|e| e.to_string()))
            {
                Ok(lines) => {
                    for m in log_batches(&lines) {
                        self.send(&conn, m);
                    }
                }
                Err(e) => {
                    let m = ServerMsg::Error {
                        code: ErrorCode::UnknownSession,
                        message: format!("the session's log cannot be read: {e}"),
                    };
                    self.send(&conn, text(&m));
                    return;
                }
            }
        }
        if let Some(end) = &self.ended {
            self.send(&conn, text(end));
        }
        self.spectators.push(conn);
    }

    fn start(&mut self, ticker: &mut Option<Interval>) {
        let seats: [Seat; N_AGENTS] = std::array::from_fn(|i| match &self.seats[i] {
            Some(o) => Seat::human(o.pid.clone()),
            None => self.setup.ai_seat(),
        });
        let now = self.now_ms();
        let spec = LogSpec {
            trial_id: self.handle.id.clone(),
            source: "usar-server".to_string(),
            start_unix_ms: now,
        };
        let mut config =
            TrialConfig::new(self.setup.grid.clone(), self.setup.seed, seats).logged(spec);
        config.policy.clone_from(&self.setup.learned);
        let mut trial = match Trial::new(config) {
            Ok(t) => t,
            Err(e) => return self.fail(&format!("the trial cannot start: {e}")),
        };
        // The advisor's interventions reach their receivers' frames and the
        // log, and its held-back candidates the log only.
        let advisor = self.setup.advisor_in(&self.shared.config);
        if let Some(engine) = advisor.engine() {
            trial.add_advisor(Box::new(engine));
        }
        let log = match self.shared.store.create(&self.handle.id) {
            Ok(l) => l,
            Err(e) => return self.fail(&format!("the session log cannot be written: {e:#}")),
        };
        // People who dropped out in the lobby (or, in a study, have not
        // come) start with an AI in their seat; their grace period runs.
        for (i, o) in self.seats.iter_mut().enumerate() {
            if let Some(o) = o
                && o.conn.is_none()
            {
                let _ = trial.set_seat(i, self.setup.ai_seat(), SeatReason::Disconnected, now);
                o.away_since.get_or_insert_with(Instant::now);
            }
        }
        self.trial = Some(trial);
        self.log = Some(log);
        self.write_pending();
        self.shared.stats.session_started();
        if self.shared.config.verbose {
            println!(
                "session {} (team {}, {}) started: watch at /index.html?mode=watch&session={}",
                self.handle.id, self.handle.team, self.setup.mission, self.handle.id
            );
        }
        let period = Duration::from_micros(250_000 / u64::from(self.setup.speed));
        let mut t = tokio::time::interval_at(tokio::time::Instant::now() + period, period);
        t.set_missed_tick_behavior(MissedTickBehavior::Burst);
        *ticker = Some(t);
        for i in 0..N_AGENTS {
            self.send_frame(i);
        }
        self.broadcast_lobby();
    }

    /// Something the server itself cannot do: tell everyone, stop.
    fn fail(&mut self, why: &str) {
        eprintln!("session {}: {why}", self.handle.id);
        let m = ServerMsg::Error {
            code: ErrorCode::Ended,
            message: why.to_string(),
        };
        for c in self.conns() {
            self.send(&c, text(&m));
        }
        self.broken = true;
    }

    fn conns(&self) -> Vec<Conn> {
        self.seats
            .iter()
            .flatten()
            .filter_map(|o| o.conn.clone())
            .chain(self.spectators.iter().cloned())
            .collect()
    }

    /// Writes the lines the trial has made since the last write, and sends
    /// them to the spectators.
    fn write_pending(&mut self) {
        let Some(trial) = self.trial.as_mut() else {
            return;
        };
        let lines = trial.take_lines();
        self.write(&lines);
    }

    fn write(&mut self, lines: &[LogLine]) {
        if lines.is_empty() {
            return;
        }
        if let Some(log) = self.log.as_mut()
            && let Err(e) = log.append(lines)
        {
            let why = format!("the session log cannot be written: {e}");
            return self.fail(&why);
        }
        if !self.spectators.is_empty() {
            let batches = log_batches(lines);
            let limit = self.behind_limit();
            let mut slow = Vec::new();
            for c in &self.spectators {
                for m in &batches {
                    if c.queued() >= limit || !self.send(c, m.clone()) {
                        // The page reconnects and is sent the log again.
                        c.kick();
                        slow.push(c.id);
                        break;
                    }
                }
            }
            self.spectators.retain(|c| !slow.contains(&c.id));
        }
    }

    fn tick(&mut self, due: Instant) {
        let late = Instant::now().saturating_duration_since(due);
        self.shared.stats.tick(late);
        let late_ms = u32::try_from(late.as_millis()).unwrap_or(u32::MAX);
        self.console.lag_ms = self.console.lag_ms.max(late_ms);
        let Some(trial) = self.trial.as_mut().filter(|_| self.ended.is_none()) else {
            return;
        };
        let step = trial.step_count();
        let mut human = [None; N_AGENTS];
        let mut late = Vec::new();
        for (i, o) in self.seats.iter_mut().enumerate() {
            let Some(o) = o else { continue };
            if !trial.seats()[i].is_human() {
                o.queue.clear();
                continue;
            }
            if let Some((input, made_on)) = o.queue.pop_front() {
                human[i] = Some(input);
                if made_on < step {
                    late.push(LateInput {
                        agent: i as u8,
                        made_on,
                    });
                }
            }
        }
        let now = crate::unix_ms();
        let report = match trial.step_late(&human, &late, now) {
            Ok(r) => r,
            Err(e) => return self.fail(&format!("the trial stopped: {e}")),
        };
        self.write(&report.lines);
        for i in &report.interventions {
            if i.advisor != EXPERIMENTER {
                self.console.delivered += 1;
                self.console.keep(i);
            }
        }
        for i in &report.withheld {
            self.console.withheld += 1;
            self.console.keep(i);
        }
        for i in 0..N_AGENTS {
            self.send_frame(i);
        }
        if report.ended {
            self.end(StopReason::Completed);
        } else {
            self.update_status();
        }
    }

    /// Sends seat `i`'s person (if connected) their frame of this tick.
    fn send_frame(&mut self, i: usize) {
        let (Some(trial), Some(occ)) = (self.trial.as_mut(), self.seats[i].as_mut()) else {
            return;
        };
        let Some(conn) = occ.conn.clone() else {
            return;
        };
        if trial.frame_into(i, &mut self.frame).is_err() {
            return;
        }
        for (&c, e) in self.frame.obs.cells.iter().zip(&self.frame.obs.contents) {
            if let Some(r) = occ.recall.get_mut(c as usize) {
                *r = [e[OBJECT], e[STATE]];
            }
        }
        let msg = match &occ.last {
            Some(last) => ServerMsg::Delta {
                delta: Box::new(FrameDelta::between(last, &self.frame)),
            },
            None => ServerMsg::Frame {
                frame: Box::new(self.frame.clone()),
            },
        };
        let encoded = msg.encode();
        self.shared.stats.sent(0, true);
        match &mut occ.last {
            Some(last) => last.clone_from(&self.frame),
            None => occ.last = Some(self.frame.clone()),
        }
        let behind = conn.queued() >= self.behind_limit();
        if behind || conn.tx.try_send(Message::Text(encoded.into())).is_err() {
            // Too far behind: an AI plays the seat, and the connection is
            // closed, so the page reconnects and takes the seat back with
            // a whole frame.
            conn.kick();
            self.gone(conn.id, false);
        }
    }

    fn end(&mut self, reason: StopReason) {
        let Some(trial) = self.trial.as_mut() else {
            return;
        };
        if reason != StopReason::Completed {
            let now = crate::unix_ms();
            if let Ok(lines) = trial.stop(reason, now) {
                self.write(&lines);
            }
        }
        let Some(trial) = self.trial.as_ref() else {
            return;
        };
        let sim = trial.sim();
        let score = sim.score();
        let end = ServerMsg::Ended {
            score,
            evacuated: VictimCounts::evacuated(sim),
            reason,
        };
        for c in self.conns() {
            self.send(&c, text(&end));
        }
        self.ended = Some(end);
        self.ended_at = Some(Instant::now());
        self.report_end(reason == StopReason::Completed);
        if self.shared.config.verbose {
            println!(
                "session {} (team {}) ended: score {}",
                self.handle.id, self.handle.team, score
            );
        }
        self.update_status();
        self.broadcast_lobby();
    }

    /// Closes the log to disk and tells the study (once).
    fn report_end(&mut self, completed: bool) {
        if self.reported || self.setup.reserve.is_none() {
            return;
        }
        self.reported = true;
        let synced = self.log.as_ref().is_some_and(|l| l.sync().is_ok());
        let dropped = (0..N_AGENTS)
            .filter(|&i| self.seats[i].as_ref().is_some_and(|o| o.gone && !o.removed))
            .map(|i| i as u8)
            .collect();
        self.report(Report::Ended {
            session: self.handle.id.clone(),
            completed,
            dropped,
            synced,
        });
    }

    fn housekeeping(&mut self) {
        let grace = self.grace();
        let reserved = self.setup.reserve.is_some();
        let end_on_drop = self.setup.reserve.as_ref().is_some_and(|r| r.end_on_drop);
        let mut dropped = false;
        let running = self.trial.is_some() && self.ended.is_none();
        let mut changed = false;
        for i in 0..N_AGENTS {
            let Some(o) = self.seats[i].as_mut() else {
                continue;
            };
            let expired = !o.gone && o.away_since.is_some_and(|t| t.elapsed() >= grace);
            if !expired {
                continue;
            }
            changed = true;
            if running {
                o.gone = true;
                let trial = self.trial.as_mut().expect("running");
                let _ = trial.seat_left(i, crate::unix_ms());
                self.write_pending();
                dropped = true;
                if !end_on_drop {
                    self.report(Report::SeatGone {
                        session: self.handle.id.clone(),
                        seat: i as u8,
                    });
                }
            } else if self.lobby_open() && !reserved {
                self.seats[i] = None;
            }
        }
        // A study without AI fill ends the mission of a team whose
        // participant is gone.
        if running && dropped && end_on_drop {
            self.end(StopReason::Aborted);
        }
        // Everybody gone for good: nobody to play for.
        let running = running && self.ended.is_none();
        if running
            && self.seats.iter().flatten().count() > 0
            && self.seats.iter().flatten().all(|o| o.gone)
        {
            self.end(StopReason::Aborted);
        }
        if self.lobby_open() {
            let anyone = self.seats.iter().flatten().any(|o| o.conn.is_some());
            if anyone {
                self.empty_since = None;
            } else if self.empty_since.is_none() {
                self.empty_since = Some(Instant::now());
            }
        }
        if changed {
            self.broadcast_lobby();
        }
        self.update_status();
        self.publish();
    }

    fn should_close(&self) -> bool {
        let linger = self.shared.config.linger;
        self.ended_at.is_some_and(|t| t.elapsed() >= linger)
            || (self.lobby_open()
                && self.setup.reserve.is_none()
                && self.empty_since.is_some_and(|t| t.elapsed() >= EMPTY_LOBBY))
    }

    fn close(&mut self) {
        if self.ended.is_none()
            && let Some(trial) = self.trial.as_mut()
            && let Ok(lines) = trial.stop(StopReason::Aborted, crate::unix_ms())
        {
            self.write(&lines);
        }
        self.report_end(false);
        let mut reg = self.shared.registry.lock().expect("registry lock");
        if reg
            .teams
            .get(&self.handle.team)
            .is_some_and(|h| h.id == self.handle.id)
        {
            reg.teams.remove(&self.handle.team);
        }
        reg.ids.remove(&self.handle.id);
    }

    fn seat_infos(&self) -> Vec<SeatInfo> {
        (0..N_AGENTS)
            .map(|i| {
                let o = self.seats[i].as_ref();
                let ai = match &self.trial {
                    Some(t) => !t.seats()[i].is_human(),
                    None => o.is_none(),
                };
                SeatInfo {
                    role: self.setup.grid.roles[i],
                    name: o.map(|o| o.name.clone()),
                    ai,
                    connected: o.is_some_and(|o| o.conn.is_some()),
                    ready: o.is_some() && self.trial.is_some(),
                }
            })
            .collect()
    }

    fn broadcast_lobby(&self) {
        let m = text(&ServerMsg::Lobby {
            seats: self.seat_infos(),
        });
        for o in self.seats.iter().flatten() {
            if let Some(c) = &o.conn {
                self.send(c, m.clone());
            }
        }
    }

    fn update_status(&self) {
        let mut st = self.handle.status.lock().expect("status lock");
        st.state = match (&self.trial, &self.ended) {
            (_, Some(_)) => "ended",
            (Some(_), None) => "running",
            (None, None) => "lobby",
        };
        if let Some(t) = &self.trial {
            st.step = t.step_count();
            st.score = t.score();
        }
        st.people = self.seats.iter().flatten().count() as u32;
        st.connected = self
            .seats
            .iter()
            .flatten()
            .filter(|o| o.conn.is_some())
            .count() as u32;
    }
}

/// The experimenter's console (`crate::admin`): its actions and what it sees.
impl Session {
    fn admin(
        &mut self,
        action: AdminAction,
        ticker: &mut Option<Interval>,
    ) -> Result<String, String> {
        if let AdminAction::Remove { seat } = action {
            return self.remove_seat(seat);
        }
        if self.ended.is_some() {
            return Err("the mission is over".into());
        }
        if self.trial.is_none() {
            return Err("the mission has not started".into());
        }
        let everyone: Vec<usize> = (0..N_AGENTS).collect();
        match action {
            AdminAction::Pause if self.console.paused => {
                Err("the mission is paused already".into())
            }
            AdminAction::Pause => {
                self.by_hand("pause", "The experimenter paused the mission.", &everyone)?;
                self.console.paused = true;
                *ticker = None;
                Ok("paused".into())
            }
            AdminAction::Resume if !self.console.paused => Err("the mission is not paused".into()),
            AdminAction::Resume => {
                self.by_hand("resume", "The mission goes on.", &everyone)?;
                self.console.paused = false;
                let period = Duration::from_micros(250_000 / u64::from(self.setup.speed.max(1)));
                let mut t = tokio::time::interval_at(tokio::time::Instant::now() + period, period);
                t.set_missed_tick_behavior(MissedTickBehavior::Burst);
                *ticker = Some(t);
                Ok("resumed".into())
            }
            AdminAction::End => {
                self.end(StopReason::Aborted);
                Ok("ended".into())
            }
            AdminAction::Message { seat, text } => {
                self.check_seat(seat)?;
                let trial = self.trial.as_mut().expect("checked");
                trial
                    .announce(EXPERIMENTER, &[seat], &text, crate::unix_ms())
                    .map_err(|e| e.to_string())?;
                self.console.by_hand += 1;
                self.write_pending();
                Ok(format!("message sent to seat {seat}"))
            }
            AdminAction::Intervene { seats, text, kind } => {
                for &s in &seats {
                    self.check_seat(s)?;
                }
                self.by_hand(&kind, &text, &seats)?;
                Ok(format!("intervention sent to {} seat(s)", seats.len()))
            }
            AdminAction::Remove { .. } => unreachable!("handled above"),
        }
    }

    fn check_seat(&self, seat: usize) -> Result<(), String> {
        if seat < N_AGENTS {
            Ok(())
        } else {
            Err(format!(
                "there is no seat {seat} (seats are 0 to {})",
                N_AGENTS - 1
            ))
        }
    }

    /// Logs (and, with the next tick, delivers) an intervention from the
    /// experimenter to `seats`.
    fn by_hand(&mut self, kind: &str, content: &str, seats: &[usize]) -> Result<(), String> {
        let trial = self.trial.as_mut().ok_or("the mission has not started")?;
        self.console.by_hand += 1;
        let intervention = Intervention {
            id: format!("{EXPERIMENTER}-{}", self.console.by_hand),
            advisor: EXPERIMENTER.to_string(),
            content: content.to_string(),
            receivers: Vec::new(),
            kind: kind.to_string(),
            duration_ms: INTERVENTION_DURATION_MS,
            explanation: "sent by hand from the experimenter console".to_string(),
            withheld: None,
        };
        let data = trial
            .intervene(intervention, seats, crate::unix_ms())
            .map_err(|e| e.to_string())?;
        self.console.keep(&data);
        self.write_pending();
        Ok(())
    }

    /// The person in `seat` leaves for good: an AI plays the seat (logged)
    /// and their page is told and closed; in the lobby the seat is free.
    fn remove_seat(&mut self, seat: usize) -> Result<String, String> {
        self.check_seat(seat)?;
        let Some(occ) = self.seats[seat].as_mut() else {
            return Err(format!("nobody holds seat {seat}"));
        };
        if occ.gone {
            return Err(format!("seat {seat}'s person is gone already"));
        }
        if let Some(c) = occ.conn.take() {
            let m = ServerMsg::Error {
                code: ErrorCode::Ended,
                message: "the experimenter has ended your part in this session".into(),
            };
            let _ = c.tx.try_send(text(&m));
            let _ =
                c.tx.try_send(Message::Close(Some(axum::extract::ws::CloseFrame {
                    code: 1000,
                    reason: "removed by the experimenter".into(),
                })));
        }
        occ.last = None;
        occ.queue.clear();
        occ.gone = true;
        occ.away_since.get_or_insert_with(Instant::now);
        if self.lobby_open() {
            self.seats[seat] = None;
        } else {
            self.leave_to_ai(seat);
        }
        self.broadcast_lobby();
        self.update_status();
        Ok(format!("seat {seat} is played by an AI teammate"))
    }

    /// Refreshes what the console reads.
    fn publish(&mut self) {
        let human = |i: usize| match &self.trial {
            Some(t) => t.seats()[i].is_human(),
            None => self.seats[i].is_some(),
        };
        let players = (0..N_AGENTS)
            .map(|i| {
                let o = self.seats[i].as_ref();
                let net = self.console.net[i];
                PlayerStatus {
                    seat: i as u8,
                    role: self.setup.grid.roles[i].name(),
                    name: o.map(|o| o.name.clone()),
                    pid: o.map(|o| o.pid.clone()),
                    human: human(i),
                    connected: o.is_some_and(|o| o.conn.is_some()),
                    gone: o.is_some_and(|o| o.gone),
                    rtt_ms: net.rtt_ms,
                    behind: net.behind,
                    hidden: net.hidden && o.is_some_and(|o| o.conn.is_some()),
                    focus_losses: net.focus_losses,
                    queued: o
                        .and_then(|o| o.conn.as_ref())
                        .map_or(0, |c| c.queued() as u32),
                }
            })
            .collect();
        let d = Detail {
            paused: self.console.paused,
            speed: self.setup.speed,
            advisor: self.setup.advisor_in(&self.shared.config).mode.name(),
            tick_lag_ms: std::mem::take(&mut self.console.lag_ms),
            players,
            delivered: self.console.delivered,
            withheld: self.console.withheld,
            by_hand: self.console.by_hand,
            recent: self.console.recent.iter().cloned().collect(),
        };
        *self.handle.detail.lock().expect("detail lock") = d;
    }
}

/// Display names are shown to teammates and logged: printable, trimmed, short.
fn clean_name(name: &str) -> String {
    let s: String = name
        .chars()
        .filter(|c| !c.is_control())
        .take(MAX_NAME)
        .collect();
    let s = s.trim();
    if s.is_empty() {
        "Player".to_string()
    } else {
        s.to_string()
    }
}

/// Log lines as `Log` messages, each under the protocol's size limit.
fn log_batches(lines: &[LogLine]) -> Vec<Message> {
    let mut out = Vec::new();
    let mut batch: Vec<LogLine> = Vec::new();
    let mut size = 0;
    for l in lines {
        let n = l.to_line().len() + 1;
        if !batch.is_empty() && size + n > MAX_MESSAGE_BYTES / 2 {
            out.push(text(&ServerMsg::Log {
                lines: std::mem::take(&mut batch),
            }));
            size = 0;
        }
        size += n;
        batch.push(l.clone());
    }
    if !batch.is_empty() {
        out.push(text(&ServerMsg::Log { lines: batch }));
    }
    out
}

/// The quick-chat requests the planning agents understand.
fn quick_chat() -> Vec<QuickChatOption> {
    usar_core::agents::QUICK_CHAT
        .iter()
        .map(|b| QuickChatOption {
            command: b.command.to_string(),
            label: b.label.to_string(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Config, Registry, Stats, session_for, store::Store};
    use std::net::SocketAddr;
    use usar_core::log::{Data, PlayerKind, parse_log};

    /// A page that stops reading (a busy tab) is dropped once its frames
    /// have waited `Config::behind`: an AI takes the seat (logged) and the
    /// connection is kicked, so the page reconnects with its token. The
    /// connection here is the session's side of one nobody reads.
    #[tokio::test]
    async fn a_connection_too_far_behind_is_dropped_and_closed() {
        let dir = tempfile::tempdir().unwrap();
        let mut config = Config::new(SocketAddr::from(([127, 0, 0, 1], 0)), dir.path().into());
        config.behind = Duration::from_millis(250);
        let (store, _) = Store::open(&config.data, 0).unwrap();
        let shared = Arc::new(Shared {
            config,
            store,
            stats: Stats::default(),
            registry: Mutex::new(Registry::default()),
            studies: Default::default(),
        });
        let options = TeamOptions {
            mission: Some("saturn-a".into()),
            seed: Some(3),
            speed: Some(8),
            planning: Some(false),
            mission_steps: Some(2000),
            ..TeamOptions::default()
        };
        let handle = session_for(&shared, "SLOW", Some(&options)).unwrap();
        // Room for far more than 250 ms of frames at speed 8 (eight).
        let (tx, _unread) = mpsc::channel(64);
        let (kick, mut kicked) = watch::channel(false);
        let conn = Conn {
            id: 1,
            tx,
            kick: Arc::new(kick),
        };
        let (reply, joined) = oneshot::channel();
        let join = Event::Join {
            conn,
            name: "medic".into(),
            role: Some(Role::Medic),
            resume: None,
            reply,
        };
        handle.tx.send(join).await.unwrap();
        assert_eq!(joined.await.unwrap(), Some(8));
        let start = Event::Msg {
            conn: 1,
            msg: ClientMsg::Start,
        };
        handle.tx.send(start).await.unwrap();
        tokio::time::timeout(Duration::from_secs(20), kicked.changed())
            .await
            .expect("a connection nobody reads is never closed")
            .unwrap();
        assert!(*kicked.borrow());
        let path = shared.store.path_of(&handle.id);
        let logged = |m: &LogLine| {
            matches!(&m.data, Data::Seat(s)
                if s.agent == 0 && s.played_by == PlayerKind::Ai && s.reason == SeatReason::Disconnected)
        };
        let t0 = Instant::now();
        loop {
            let text = std::fs::read_to_string(&path).unwrap_or_default();
            let whole = text.rfind('\n').map_or("", |i| &text[..=i]);
            if parse_log(whole).unwrap().iter().any(logged) {
                break;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "the log does not say an AI took the seat"
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }
}
