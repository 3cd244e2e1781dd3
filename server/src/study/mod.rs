//! Studies (`usar serve --study FILE.toml`; docs/studies.md): a participant
//! arrives with a study link, goes through screening, consent, the browser
//! check, instructions and quiz, a solo practice and the lobby; the first
//! compatible arrivals form a team, which plays the study's missions in
//! sessions the study creates; a survey and a completion code end it.
//!
//! What it keeps true:
//! - The database holds the study's state (participants' phases, teams,
//!   sessions, outcomes, survey answers) and survives a restart: missions a
//!   stop interrupted are marked so at start and their participants get the
//!   `interrupted` code; people in the lobby stay there.
//! - A participant has at most one outcome, so at most one code (the
//!   `outcomes` key); nobody is in two teams (`members` key).
//! - Teams form, and conditions are assigned, in one transaction under the
//!   study's lock ([`db::Db`]), so a burst of arrivals never overbooks a
//!   condition: each new team takes the condition with fewest teams.
//! - A completion code is shown only once the session logs are closed and
//!   on disk (the session's `fsync` before it reports its end) and the
//!   survey is committed.
//! - Participants are known by a keyed pseudonym (HMAC-SHA256 of their
//!   platform id with `DATA/study-key`); the pseudonym → id mapping is
//!   appended to `DATA/studies/NAME/pseudonyms.jsonl` only.
//!
//! The experimenter's console reads [`Studies::overview`],
//! [`Studies::sessions_of`], [`Studies::manifest`] and calls
//! [`Studies::remove`].

pub mod config;
mod db;
mod http;

use crate::Shared;
use crate::session::{Event, Report, Reserve, ReservedSeat, Setup};
use anyhow::{Context, Result, bail};
pub use config::{Outcome, RolePolicy, StudyConfig};
pub(crate) use http::routes;
use serde::Serialize;
use serde_json::{Value, json};
use sqlx::AnyConnection;
use sqlx::Row;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock, Weak};
use std::time::Duration;
use tokio::sync::mpsc;
use usar_core::grid::{GridConfig, N_AGENTS};
use usar_core::protocol::{TeamOptions, Teammates};
use usar_core::role::Role;

pub use db::sqlite_url;

/// The studies of a server: empty until [`Studies::open`] (and without
/// `--study`).
#[derive(Debug, Default)]
pub(crate) struct Studies {
    inner: OnceLock<Arc<Inner>>,
}

struct Inner {
    db: db::Db,
    studies: BTreeMap<String, StudyConfig>,
    key: [u8; 32],
    data: PathBuf,
    shared: Weak<Shared>,
    report: mpsc::UnboundedSender<Report>,
    /// This instance's name in the `teams` table (its sessions are its own).
    instance: String,
}

impl std::fmt::Debug for Inner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Studies")
            .field("db", &self.db.kind)
            .field("studies", &self.studies.keys().collect::<Vec<_>>())
            .finish_non_exhaustive()
    }
}

/// Counts of one study, and of each condition (over the teams formed in it).
#[derive(Clone, Debug, Default, Serialize, PartialEq, Eq)]
pub struct StudyOverview {
    pub study: String,
    pub title: String,
    /// Participants who arrived (every phase).
    pub arrived: u64,
    /// In a phase before the lobby (screening … practice).
    pub before_lobby: u64,
    pub lobby: u64,
    pub mission: u64,
    pub survey: u64,
    /// Participants done with the `completed` outcome.
    pub completed: u64,
    /// Participants away past the grace period, and teammates of a dropped
    /// participant whose mission ended (`dropped` + `teammate_dropped`).
    pub dropped: u64,
    /// Every outcome by name (`completed`, `no_team`, …).
    pub outcomes: BTreeMap<String, u64>,
    pub teams: u64,
    pub conditions: Vec<ConditionOverview>,
}

#[derive(Clone, Debug, Default, Serialize, PartialEq, Eq)]
pub struct ConditionOverview {
    pub condition: String,
    /// `on`, `rules` or `off`.
    pub advisor: String,
    /// Who plays the AI seats: `agents` or `learned`.
    pub teammates: String,
    pub teams: u64,
    /// Participants in teams of this condition.
    pub arrived: u64,
    /// Always 0: a condition is assigned when the team forms, after the
    /// lobby (kept so that every count has a column).
    pub lobby: u64,
    pub mission: u64,
    pub survey: u64,
    pub completed: u64,
    pub dropped: u64,
    pub outcomes: BTreeMap<String, u64>,
}

/// One mission session of a study.
#[derive(Clone, Debug, Serialize, PartialEq, Eq)]
pub struct StudySession {
    /// The session id (as `/api/sessions` and the watch view know it).
    pub session: String,
    pub team: String,
    /// The team code the participants joined with.
    pub code: String,
    pub condition: String,
    pub mission: String,
    /// 0-based, of `of`.
    pub index: u64,
    pub of: u64,
    /// Participant pseudonyms by seat (`None`: an AI teammate's seat).
    pub seats: Vec<Option<String>>,
    /// `running`, `completed`, `ended` or `interrupted`.
    pub state: String,
    pub created_ms: i64,
    pub ended_ms: Option<i64>,
    pub log_path: String,
    /// This instance runs it now.
    pub live: bool,
}

/// A row of a study's manifest: one participant in one session.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ManifestRow {
    pub session: String,
    pub team: String,
    pub condition: String,
    pub mission: String,
    pub index: u64,
    pub seat: u64,
    pub pseudonym: String,
    /// The participant's outcome (`None` while they are still playing).
    pub outcome: Option<String>,
    pub code: Option<String>,
    /// The session's state (`completed`, …).
    pub session_state: String,
    pub log_path: String,
    /// The log file's name under `DATA/sessions/`.
    pub log_file: String,
    pub survey: Option<Value>,
}

/// What [`Studies::remove`] did.
#[derive(Clone, Debug, Serialize, PartialEq, Eq)]
pub struct Removed {
    pub pseudonym: String,
    pub outcome: String,
    pub code: Option<String>,
    /// The live session whose seat an AI now plays.
    pub session: Option<String>,
}

/// Why a study call failed.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error("no study is named `{0}`")]
    UnknownStudy(String),
    #[error("{0}")]
    NotFound(String),
    #[error("{0}")]
    Conflict(String),
    #[error("{0}")]
    Bad(String),
    #[error("the study database: {0}")]
    Db(#[from] sqlx::Error),
    #[error("{0}")]
    Other(String),
}

/// A participant's row.
#[derive(Clone, Debug)]
struct Participant {
    pseudonym: String,
    token: String,
    phase: String,
    quiz_attempts: i64,
    lobby_ms: Option<i64>,
    role_pick: Option<String>,
}

const PARTICIPANT_COLS: &str = "pseudonym, token, phase, quiz_attempts, lobby_ms, role_pick";

fn participant(r: &sqlx::any::AnyRow) -> sqlx::Result<Participant> {
    Ok(Participant {
        pseudonym: r.try_get("pseudonym")?,
        token: r.try_get("token")?,
        phase: r.try_get("phase")?,
        quiz_attempts: r.try_get("quiz_attempts")?,
        lobby_ms: r.try_get("lobby_ms")?,
        role_pick: r.try_get("role_pick")?,
    })
}

pub(crate) const PHASES: [&str; 10] = [
    "screening",
    "consent",
    "check",
    "instructions",
    "quiz",
    "practice",
    "lobby",
    "mission",
    "survey",
    "done",
];

/// The phases a participant of `c` goes through before the lobby, in order.
fn phases_before_lobby(c: &StudyConfig) -> Vec<&'static str> {
    let mut v = Vec::new();
    if !c.screening.is_empty() {
        v.push("screening");
    }
    v.extend(["consent", "check", "instructions"]);
    if c.quiz.is_some() {
        v.push("quiz");
    }
    if c.practice.is_some() {
        v.push("practice");
    }
    v.push("lobby");
    v
}

fn next_phase(c: &StudyConfig, phase: &str) -> &'static str {
    let v = phases_before_lobby(c);
    let i = v.iter().position(|p| *p == phase).map_or(0, |i| i + 1);
    v.get(i).copied().unwrap_or("lobby")
}

fn roles() -> [Role; N_AGENTS] {
    GridConfig::default().roles
}

impl Studies {
    fn inner(&self) -> Option<&Arc<Inner>> {
        self.inner.get()
    }

    /// Whether any study is served.
    pub fn enabled(&self) -> bool {
        self.inner().is_some()
    }

    /// The names of the studies served.
    pub fn names(&self) -> Vec<String> {
        self.inner()
            .map(|i| i.studies.keys().cloned().collect())
            .unwrap_or_default()
    }

    /// The study called `name`.
    pub fn config(&self, name: &str) -> Option<&StudyConfig> {
        self.inner().and_then(|i| i.studies.get(name))
    }

    fn get(&self, name: &str) -> Result<(&Arc<Inner>, &StudyConfig), StudyError> {
        let inner = self
            .inner()
            .ok_or_else(|| StudyError::UnknownStudy(name.to_string()))?;
        let c = inner
            .studies
            .get(name)
            .ok_or_else(|| StudyError::UnknownStudy(name.to_string()))?;
        Ok((inner, c))
    }

    /// Opens the database of `shared.config.studies`, marks the missions an
    /// earlier run left in flight as interrupted, and starts the studies'
    /// task (lobby timeouts, sessions' ends). Nothing without studies.
    pub async fn open(&self, shared: &Arc<Shared>) -> Result<()> {
        let config = &shared.config;
        if config.studies.is_empty() {
            return Ok(());
        }
        let mut studies = BTreeMap::new();
        for s in &config.studies {
            if studies.insert(s.name.clone(), s.clone()).is_some() {
                bail!("two studies are named `{}`", s.name);
            }
            let teammate = config.teammate.as_ref().map(|t| (t.name.as_str(), &t.grid));
            s.check_teammate(teammate)
                .with_context(|| format!("study `{}`", s.name))?;
            for c in &s.conditions {
                if config.advisor_for(c.advisor).is_none() {
                    bail!(
                        "study `{}`, condition `{}`: the advisor `{}` needs its models (usar serve loads them)",
                        s.name,
                        c.name,
                        c.advisor.name()
                    );
                }
            }
        }
        let data = config.data.clone();
        for name in studies.keys() {
            let dir = data.join("studies").join(name);
            std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let key = load_key(&data.join("study-key"))?;
        let url = match &config.db {
            Some(u) => u.clone(),
            None => sqlite_url(&data.join("study.db")),
        };
        let db = db::Db::open(&url).await?;
        let (tx, rx) = mpsc::unbounded_channel();
        let inner = Arc::new(Inner {
            db,
            studies,
            key,
            data,
            shared: Arc::downgrade(shared),
            report: tx,
            instance: config
                .instance
                .clone()
                .unwrap_or_else(|| "default".to_string()),
        });
        let n = inner.recover().await?;
        if n > 0 && config.verbose {
            println!("studies: {n} mission(s) in flight at the last stop marked interrupted");
        }
        self.inner
            .set(inner.clone())
            .map_err(|_| anyhow::anyhow!("the studies are opened once"))?;
        tokio::spawn(inner.run(rx));
        Ok(())
    }

    /// Counts per study and per condition.
    pub async fn overview(&self) -> Vec<StudyOverview> {
        let mut out = Vec::new();
        for name in self.names() {
            match self.overview_of(&name).await {
                Ok(o) => out.push(o),
                Err(e) => eprintln!("study {name}: overview: {e}"),
            }
        }
        out
    }

    async fn overview_of(&self, name: &str) -> Result<StudyOverview, StudyError> {
        let (inner, c) = self.get(name)?;
        let pool = &inner.db.pool;
        let mut o = StudyOverview {
            study: name.to_string(),
            title: c.title.clone(),
            ..StudyOverview::default()
        };
        let rows = sqlx::query(
            "SELECT phase, COUNT(*) AS n FROM participants WHERE study = $1 GROUP BY phase",
        )
        .bind(name)
        .fetch_all(pool)
        .await?;
        for r in rows {
            let phase: String = r.try_get("phase")?;
            let n = r.try_get::<i64, _>("n")? as u64;
            o.arrived += n;
            match phase.as_str() {
                "lobby" => o.lobby += n,
                "mission" => o.mission += n,
                "survey" => o.survey += n,
                "done" => {}
                _ => o.before_lobby += n,
            }
        }
        let rows = sqlx::query(
            "SELECT outcome, COUNT(*) AS n FROM outcomes WHERE study = $1 GROUP BY outcome",
        )
        .bind(name)
        .fetch_all(pool)
        .await?;
        for r in rows {
            o.outcomes
                .insert(r.try_get("outcome")?, r.try_get::<i64, _>("n")? as u64);
        }
        o.completed = o.outcomes.get("completed").copied().unwrap_or(0);
        o.dropped = o.outcomes.get("dropped").copied().unwrap_or(0)
            + o.outcomes.get("teammate_dropped").copied().unwrap_or(0);
        let mut conds: BTreeMap<String, ConditionOverview> = c
            .conditions
            .iter()
            .map(|k| {
                (
                    k.name.clone(),
                    ConditionOverview {
                        condition: k.name.clone(),
                        advisor: k.advisor.name().to_string(),
                        teammates: k.teammates.name().to_string(),
                        ..ConditionOverview::default()
                    },
                )
            })
            .collect();
        let rows = sqlx::query(
            "SELECT condition, COUNT(*) AS n FROM teams WHERE study = $1 GROUP BY condition",
        )
        .bind(name)
        .fetch_all(pool)
        .await?;
        for r in rows {
            let k: String = r.try_get("condition")?;
            let n = r.try_get::<i64, _>("n")? as u64;
            o.teams += n;
            conds.entry(k.clone()).or_default().teams = n;
        }
        let rows = sqlx::query(
            "SELECT t.condition AS condition, p.phase AS phase, COUNT(*) AS n \
             FROM members m JOIN teams t ON t.id = m.team \
             JOIN participants p ON p.study = m.study AND p.pseudonym = m.pseudonym \
             WHERE m.study = $1 GROUP BY t.condition, p.phase",
        )
        .bind(name)
        .fetch_all(pool)
        .await?;
        for r in rows {
            let k: String = r.try_get("condition")?;
            let phase: String = r.try_get("phase")?;
            let n = r.try_get::<i64, _>("n")? as u64;
            let e = conds.entry(k).or_default();
            e.arrived += n;
            match phase.as_str() {
                "mission" => e.mission += n,
                "survey" => e.survey += n,
                _ => {}
            }
        }
        let rows = sqlx::query(
            "SELECT t.condition AS condition, x.outcome AS outcome, COUNT(*) AS n \
             FROM members m JOIN teams t ON t.id = m.team \
             JOIN outcomes x ON x.study = m.study AND x.pseudonym = m.pseudonym \
             WHERE m.study = $1 GROUP BY t.condition, x.outcome",
        )
        .bind(name)
        .fetch_all(pool)
        .await?;
        for r in rows {
            let k: String = r.try_get("condition")?;
            let outcome: String = r.try_get("outcome")?;
            let n = r.try_get::<i64, _>("n")? as u64;
            let e = conds.entry(k).or_default();
            match outcome.as_str() {
                "completed" => e.completed += n,
                "dropped" | "teammate_dropped" => e.dropped += n,
                _ => {}
            }
            e.outcomes.insert(outcome, n);
        }
        let mut listed: Vec<ConditionOverview> = c
            .conditions
            .iter()
            .filter_map(|k| conds.remove(&k.name))
            .collect();
        listed.extend(conds.into_values());
        o.conditions = listed;
        Ok(o)
    }

    /// The study's sessions, oldest first (an unknown study has none).
    pub async fn sessions_of(&self, study: &str) -> Vec<StudySession> {
        match self.sessions_inner(study).await {
            Ok(v) => v,
            Err(e) => {
                eprintln!("study {study}: sessions: {e}");
                Vec::new()
            }
        }
    }

    async fn sessions_inner(&self, study: &str) -> Result<Vec<StudySession>, StudyError> {
        let (inner, c) = self.get(study)?;
        let pool = &inner.db.pool;
        let seats = inner.seats_by_team(study).await?;
        let live: std::collections::BTreeSet<String> = inner
            .shared
            .upgrade()
            .map(|s| {
                s.registry
                    .lock()
                    .expect("registry lock")
                    .ids
                    .keys()
                    .cloned()
                    .collect()
            })
            .unwrap_or_default();
        let rows = sqlx::query(
            "SELECT s.id AS id, s.team AS team, s.code AS code, s.idx AS idx, s.mission AS mission, \
             s.state AS state, s.created_ms AS created_ms, s.ended_ms AS ended_ms, \
             s.log_path AS log_path, t.condition AS condition \
             FROM sessions s JOIN teams t ON t.id = s.team WHERE t.study = $1 \
             ORDER BY s.created_ms, s.id",
        )
        .bind(study)
        .fetch_all(pool)
        .await?;
        let mut out = Vec::new();
        for r in rows {
            let id: String = r.try_get("id")?;
            let team: String = r.try_get("team")?;
            out.push(StudySession {
                live: live.contains(&id),
                session: id,
                seats: seats.get(&team).cloned().unwrap_or_else(|| vec![None; 3]),
                team,
                code: r.try_get("code")?,
                condition: r.try_get("condition")?,
                mission: r.try_get("mission")?,
                index: r.try_get::<i64, _>("idx")? as u64,
                of: c.missions_per_team() as u64,
                state: r.try_get("state")?,
                created_ms: r.try_get("created_ms")?,
                ended_ms: r.try_get("ended_ms")?,
                log_path: r.try_get("log_path")?,
            });
        }
        Ok(out)
    }

    /// One row per participant per session: condition, outcome, log file,
    /// survey answers.
    pub async fn manifest(&self, study: &str) -> Vec<ManifestRow> {
        match self.manifest_inner(study).await {
            Ok(v) => v,
            Err(e) => {
                eprintln!("study {study}: manifest: {e}");
                Vec::new()
            }
        }
    }

    async fn manifest_inner(&self, study: &str) -> Result<Vec<ManifestRow>, StudyError> {
        let (inner, _) = self.get(study)?;
        let pool = &inner.db.pool;
        let mut surveys = BTreeMap::new();
        for r in sqlx::query("SELECT pseudonym, answers FROM survey_answers WHERE study = $1")
            .bind(study)
            .fetch_all(pool)
            .await?
        {
            let p: String = r.try_get("pseudonym")?;
            let a: String = r.try_get("answers")?;
            surveys.insert(
                p,
                serde_json::from_str::<Value>(&a).unwrap_or(Value::String(a)),
            );
        }
        let rows = sqlx::query(
            "SELECT s.id AS id, s.team AS team, t.condition AS condition, s.mission AS mission, \
             s.idx AS idx, m.seat AS seat, m.pseudonym AS pseudonym, x.outcome AS outcome, \
             x.code AS code, s.state AS state, s.log_path AS log_path \
             FROM sessions s JOIN teams t ON t.id = s.team \
             JOIN members m ON m.team = s.team \
             LEFT JOIN outcomes x ON x.study = m.study AND x.pseudonym = m.pseudonym \
             WHERE t.study = $1 ORDER BY s.created_ms, s.id, m.seat",
        )
        .bind(study)
        .fetch_all(pool)
        .await?;
        let mut out = Vec::new();
        for r in rows {
            let pseudonym: String = r.try_get("pseudonym")?;
            let log_path: String = r.try_get("log_path")?;
            out.push(ManifestRow {
                session: r.try_get("id")?,
                team: r.try_get("team")?,
                condition: r.try_get("condition")?,
                mission: r.try_get("mission")?,
                index: r.try_get::<i64, _>("idx")? as u64,
                seat: r.try_get::<i64, _>("seat")? as u64,
                outcome: r.try_get("outcome")?,
                code: r.try_get("code")?,
                session_state: r.try_get("state")?,
                log_file: Path::new(&log_path)
                    .file_name()
                    .map(|f| f.to_string_lossy().into_owned())
                    .unwrap_or_default(),
                log_path,
                survey: surveys.get(&pseudonym).cloned(),
                pseudonym,
            });
        }
        Ok(out)
    }

    /// Ends `pseudonym`'s part in `study` with the `removed` outcome (and
    /// its code); an AI takes their seat in a live session for good.
    pub async fn remove(&self, study: &str, pseudonym: &str) -> Result<Removed, StudyError> {
        let (inner, c) = self.get(study)?;
        let db = &inner.db;
        let _g = db.lock.lock().await;
        let mut tx = db.pool.begin().await?;
        db.lock_study(&mut tx, study).await?;
        let exists =
            sqlx::query("SELECT phase FROM participants WHERE study = $1 AND pseudonym = $2")
                .bind(study)
                .bind(pseudonym)
                .fetch_optional(&mut *tx)
                .await?;
        if exists.is_none() {
            return Err(StudyError::NotFound(format!(
                "no participant `{pseudonym}` in study `{study}`"
            )));
        }
        if let Some(r) =
            sqlx::query("SELECT outcome FROM outcomes WHERE study = $1 AND pseudonym = $2")
                .bind(study)
                .bind(pseudonym)
                .fetch_optional(&mut *tx)
                .await?
        {
            let o: String = r.try_get("outcome")?;
            return Err(StudyError::Conflict(format!(
                "participant `{pseudonym}` is done already (outcome {o})"
            )));
        }
        let session = sqlx::query(
            "SELECT s.id AS id FROM members m JOIN teams t ON t.id = m.team \
             JOIN sessions s ON s.team = t.id AND s.idx = t.current \
             WHERE m.study = $1 AND m.pseudonym = $2 AND s.state = 'running'",
        )
        .bind(study)
        .bind(pseudonym)
        .fetch_optional(&mut *tx)
        .await?
        .map(|r| r.try_get::<String, _>("id"))
        .transpose()?;
        finish(&mut tx, c, pseudonym, Outcome::Removed).await?;
        tx.commit().await?;
        if let Some(id) = &session
            && let Some(shared) = inner.shared.upgrade()
            && let Some(h) = shared.session(id)
        {
            let _ =
                h.tx.send(Event::Remove {
                    pid: pseudonym.to_string(),
                })
                .await;
        }
        Ok(Removed {
            pseudonym: pseudonym.to_string(),
            outcome: Outcome::Removed.name().to_string(),
            code: c.codes.of(Outcome::Removed).map(str::to_string),
            session,
        })
    }
}

/// Records `outcome` for `pseudonym` (unless they have one: the first
/// outcome stands, so nobody gets two codes) and ends their part.
async fn finish(
    tx: &mut AnyConnection,
    c: &StudyConfig,
    pseudonym: &str,
    outcome: Outcome,
) -> sqlx::Result<()> {
    let now = crate::unix_ms();
    sqlx::query(
        "INSERT INTO outcomes (study, pseudonym, outcome, code, at_ms) VALUES ($1, $2, $3, $4, $5) \
         ON CONFLICT (study, pseudonym) DO NOTHING",
    )
    .bind(&c.name)
    .bind(pseudonym)
    .bind(outcome.name())
    .bind(c.codes.of(outcome).map(str::to_string))
    .bind(now)
    .execute(&mut *tx)
    .await?;
    sqlx::query(
        "UPDATE participants SET phase = 'done', updated_ms = $3 WHERE study = $1 AND pseudonym = $2",
    )
    .bind(&c.name)
    .bind(pseudonym)
    .bind(now)
    .execute(&mut *tx)
    .await?;
    Ok(())
}

/// The study key (32 random bytes, hex), made once with mode 0600.
fn load_key(path: &Path) -> Result<[u8; 32]> {
    let parse = |text: &str| -> Option<[u8; 32]> {
        let t = text.trim();
        if t.len() != 64 {
            return None;
        }
        let mut k = [0u8; 32];
        for (i, b) in k.iter_mut().enumerate() {
            *b = u8::from_str_radix(&t[2 * i..2 * i + 2], 16).ok()?;
        }
        Some(k)
    };
    match std::fs::read_to_string(path) {
        Ok(t) => parse(&t).with_context(|| format!("{} is not a study key", path.display())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            let mut k = [0u8; 32];
            getrandom::fill(&mut k).expect("the operating system's random source");
            let hex: String = k.iter().map(|b| format!("{b:02x}")).collect();
            let mut o = std::fs::OpenOptions::new();
            o.write(true).create_new(true);
            #[cfg(unix)]
            std::os::unix::fs::OpenOptionsExt::mode(&mut o, 0o600);
            let mut f = o
                .open(path)
                .with_context(|| format!("creating {}", path.display()))?;
            f.write_all(format!("{hex}\n").as_bytes())?;
            f.sync_all()?;
            Ok(k)
        }
        Err(e) => Err(e).with_context(|| format!("reading {}", path.display())),
    }
}

impl Inner {
    fn pseudonym(&self, pid: &str) -> String {
        use hmac::{Hmac, Mac};
        let mut m = <Hmac<sha2::Sha256> as Mac>::new_from_slice(&self.key).expect("any key size");
        m.update(pid.as_bytes());
        let out = m.finalize().into_bytes();
        out[..16].iter().map(|b| format!("{b:02x}")).collect()
    }

    /// Appends `pseudonym → pid` to the study's mapping file (0600).
    fn record_mapping(
        &self,
        study: &str,
        pseudonym: &str,
        pid: &str,
        study_id: Option<&str>,
        session_id: Option<&str>,
    ) -> std::io::Result<()> {
        let path = self
            .data
            .join("studies")
            .join(study)
            .join("pseudonyms.jsonl");
        let mut o = std::fs::OpenOptions::new();
        o.append(true).create(true);
        #[cfg(unix)]
        std::os::unix::fs::OpenOptionsExt::mode(&mut o, 0o600);
        let mut f = o.open(path)?;
        let line = json!({
            "pseudonym": pseudonym,
            "prolific_pid": pid,
            "study_id": study_id,
            "session_id": session_id,
            "at_ms": crate::unix_ms(),
        });
        f.write_all(format!("{line}\n").as_bytes())?;
        f.sync_data()
    }

    async fn seats_by_team(
        &self,
        study: &str,
    ) -> Result<BTreeMap<String, Vec<Option<String>>>, StudyError> {
        let mut seats: BTreeMap<String, Vec<Option<String>>> = BTreeMap::new();
        for r in sqlx::query("SELECT team, seat, pseudonym FROM members WHERE study = $1")
            .bind(study)
            .fetch_all(&self.db.pool)
            .await?
        {
            let team: String = r.try_get("team")?;
            let seat = r.try_get::<i64, _>("seat")? as usize;
            let v = seats.entry(team).or_insert_with(|| vec![None; N_AGENTS]);
            if seat < v.len() {
                v[seat] = Some(r.try_get("pseudonym")?);
            }
        }
        Ok(seats)
    }

    /// At start: this instance's sessions still running in the database
    /// were cut short by the stop: marked interrupted, their participants
    /// given the `interrupted` outcome. Returns how many.
    async fn recover(&self) -> Result<usize> {
        let db = &self.db;
        let _g = db.lock.lock().await;
        let mut n = 0;
        for (name, c) in &self.studies {
            let mut tx = db.pool.begin().await?;
            db.lock_study(&mut tx, name).await?;
            let rows = sqlx::query(
                "SELECT s.id AS id, s.team AS team FROM sessions s JOIN teams t ON t.id = s.team \
                 WHERE t.study = $1 AND t.instance = $2 AND s.state = 'running'",
            )
            .bind(name)
            .bind(&self.instance)
            .fetch_all(&mut *tx)
            .await?;
            let now = crate::unix_ms();
            for r in rows {
                let id: String = r.try_get("id")?;
                let team: String = r.try_get("team")?;
                sqlx::query(
                    "UPDATE sessions SET state = 'interrupted', ended_ms = $2 WHERE id = $1",
                )
                .bind(&id)
                .bind(now)
                .execute(&mut *tx)
                .await?;
                sqlx::query("UPDATE teams SET state = 'interrupted' WHERE id = $1")
                    .bind(&team)
                    .execute(&mut *tx)
                    .await?;
                for p in members_in_phase(&mut tx, &team, "mission").await? {
                    finish(&mut tx, c, &p.1, Outcome::Interrupted).await?;
                }
                n += 1;
            }
            tx.commit().await?;
        }
        Ok(n)
    }

    /// The studies' task: lobby timeouts and formation, sessions' reports.
    async fn run(self: Arc<Self>, mut rx: mpsc::UnboundedReceiver<Report>) {
        let mut tick = tokio::time::interval(Duration::from_millis(500));
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            tokio::select! {
                r = rx.recv() => match r {
                    Some(r) => {
                        if let Err(e) = self.on_report(&r).await {
                            eprintln!("studies: handling {r:?}: {e:#}");
                        }
                    }
                    None => break,
                },
                _ = tick.tick() => {
                    if self.shared.strong_count() == 0 {
                        break;
                    }
                    for name in self.studies.keys() {
                        if let Err(e) = self.form(name).await {
                            eprintln!("study {name}: forming teams: {e:#}");
                        }
                    }
                }
            }
        }
    }

    /// Forms every team the lobby allows now: the first `people`
    /// compatible arrivals; after the lobby timeout, the oldest with AI
    /// teammates (`ai_fill`) or the `no_team` outcome.
    async fn form(&self, name: &str) -> Result<()> {
        let c = &self.studies[name];
        loop {
            let db = &self.db;
            let guard = db.lock.lock().await;
            let mut tx = db.pool.begin().await?;
            db.lock_study(&mut tx, name).await?;
            let rows = sqlx::query(&format!(
                "SELECT {PARTICIPANT_COLS} FROM participants WHERE study = $1 AND phase = 'lobby' \
                 ORDER BY lobby_ms, pseudonym"
            ))
            .bind(name)
            .fetch_all(&mut *tx)
            .await?;
            let waiting: Vec<Participant> =
                rows.iter().map(participant).collect::<Result<_, _>>()?;
            if waiting.is_empty() {
                return Ok(());
            }
            let now = crate::unix_ms();
            let mut group = pick(&waiting, c.people, c.roles);
            if group.len() < c.people {
                let timeout = i64::try_from(c.lobby_timeout_s).unwrap_or(i64::MAX / 2) * 1000;
                let late: Vec<&Participant> = waiting
                    .iter()
                    .filter(|p| now - p.lobby_ms.unwrap_or(now) >= timeout)
                    .collect();
                if late.is_empty() {
                    return Ok(());
                }
                if !c.ai_fill {
                    for p in late {
                        finish(&mut tx, c, &p.pseudonym, Outcome::NoTeam).await?;
                    }
                    tx.commit().await?;
                    return Ok(());
                }
                // The oldest waiting leads; whoever fits joins them.
                group = pick(&waiting, c.people, c.roles);
                if group.is_empty() {
                    group = vec![0];
                }
            }
            let formed = self.create_team(&mut tx, c, &waiting, &group, now).await?;
            tx.commit().await?;
            drop(guard);
            self.spawn(c, &formed);
        }
    }

    /// Inside the formation transaction: the team, its seats, its first
    /// session; the members move to the mission.
    async fn create_team(
        &self,
        tx: &mut AnyConnection,
        c: &StudyConfig,
        waiting: &[Participant],
        group: &[usize],
        now: i64,
    ) -> Result<NewSession> {
        // The condition with fewest teams (the first of them in the file).
        let mut counts: BTreeMap<String, i64> = BTreeMap::new();
        for r in sqlx::query(
            "SELECT condition, COUNT(*) AS n FROM teams WHERE study = $1 GROUP BY condition",
        )
        .bind(&c.name)
        .fetch_all(&mut *tx)
        .await?
        {
            counts.insert(r.try_get("condition")?, r.try_get("n")?);
        }
        let condition = c
            .conditions
            .iter()
            .min_by_key(|k| counts.get(&k.name).copied().unwrap_or(0))
            .expect("a study has conditions");
        // The mission order with fewest teams in this condition.
        let mut orders: BTreeMap<i64, i64> = BTreeMap::new();
        for r in sqlx::query(
            "SELECT mission_order, COUNT(*) AS n FROM teams WHERE study = $1 AND condition = $2 \
             GROUP BY mission_order",
        )
        .bind(&c.name)
        .bind(&condition.name)
        .fetch_all(&mut *tx)
        .await?
        {
            orders.insert(r.try_get("mission_order")?, r.try_get("n")?);
        }
        let order = (0..c.missions.len())
            .min_by_key(|&i| orders.get(&(i as i64)).copied().unwrap_or(0))
            .unwrap_or(0);
        let missions = &c.missions[order];
        let seats = assign_seats(waiting, group, c.roles);
        let team = format!("t{}", &crate::new_token()[..20]);
        sqlx::query(
            "INSERT INTO teams (id, study, condition, mission_order, missions, formed_ms, current, state, instance) \
             VALUES ($1, $2, $3, $4, $5, $6, 0, 'playing', $7)",
        )
        .bind(&team)
        .bind(&c.name)
        .bind(&condition.name)
        .bind(order as i64)
        .bind(serde_json::to_string(missions).expect("strings"))
        .bind(now)
        .bind(&self.instance)
        .execute(&mut *tx)
        .await?;
        let mut reserved: [Option<ReservedSeat>; N_AGENTS] = Default::default();
        for (seat, who) in seats.iter().enumerate() {
            let Some(i) = who else { continue };
            let p = &waiting[*i];
            let resume = crate::new_token();
            sqlx::query(
                "INSERT INTO members (team, seat, study, pseudonym, resume) VALUES ($1, $2, $3, $4, $5)",
            )
            .bind(&team)
            .bind(seat as i64)
            .bind(&c.name)
            .bind(&p.pseudonym)
            .bind(&resume)
            .execute(&mut *tx)
            .await?;
            let moved = sqlx::query(
                "UPDATE participants SET phase = 'mission', updated_ms = $3 \
                 WHERE study = $1 AND pseudonym = $2 AND phase = 'lobby'",
            )
            .bind(&c.name)
            .bind(&p.pseudonym)
            .bind(now)
            .execute(&mut *tx)
            .await?;
            if moved.rows_affected() != 1 {
                bail!("a participant left the lobby while their team formed");
            }
            reserved[seat] = Some(ReservedSeat {
                name: format!("Participant {}", seat + 1),
                pid: p.pseudonym.clone(),
                token: resume,
            });
        }
        let s = self.insert_session(tx, &team, 0, &missions[0], now).await?;
        fn shown(s: &Option<ReservedSeat>) -> &str {
            s.as_ref().map_or("AI", |s| s.pid.as_str())
        }
        println!(
            "study {}: team {team} formed ({}), condition {}, missions {}; seats {}",
            c.name,
            reserved.iter().filter(|s| s.is_some()).count(),
            condition.name,
            missions.join(" then "),
            reserved.iter().map(shown).collect::<Vec<_>>().join(", ")
        );
        Ok(NewSession {
            condition: condition.name.clone(),
            seats: reserved,
            ..s
        })
    }

    async fn insert_session(
        &self,
        tx: &mut AnyConnection,
        team: &str,
        idx: usize,
        mission: &str,
        now: i64,
    ) -> Result<NewSession> {
        let shared = self
            .shared
            .upgrade()
            .context("the server is shutting down")?;
        let id = crate::new_session_id(&shared.config);
        let code = format!("s{}", &crate::new_token()[..24]);
        let log_path = shared.store.path_of(&id);
        sqlx::query(
            "INSERT INTO sessions (id, team, idx, code, mission, state, created_ms, log_path) \
             VALUES ($1, $2, $3, $4, $5, 'running', $6, $7)",
        )
        .bind(&id)
        .bind(team)
        .bind(idx as i64)
        .bind(&code)
        .bind(mission)
        .bind(now)
        .bind(log_path.to_string_lossy().into_owned())
        .execute(&mut *tx)
        .await?;
        Ok(NewSession {
            id,
            code,
            mission: mission.to_string(),
            condition: String::new(),
            seats: Default::default(),
        })
    }

    /// Starts a session the database already holds (after its commit).
    fn spawn(&self, c: &StudyConfig, s: &NewSession) {
        let Some(shared) = self.shared.upgrade() else {
            return;
        };
        let condition = c.condition(&s.condition);
        let learned = condition.is_some_and(|k| k.teammates == Teammates::Learned);
        // Learned teammates play their model's environment, which the study
        // was checked to name (`StudyConfig::check_teammate`).
        let options = if learned {
            TeamOptions {
                speed: Some(c.speed),
                teammates: Some(Teammates::Learned),
                ..TeamOptions::default()
            }
        } else {
            TeamOptions {
                mission: Some(s.mission.clone()),
                speed: Some(c.speed),
                planning: Some(c.planning),
                mission_steps: c.mission_steps,
                ..TeamOptions::default()
            }
        };
        let max_speed = c.speed.max(shared.config.max_speed);
        let mut setup =
            match Setup::with_max_speed(Some(&options), max_speed, shared.config.teammate.as_ref())
            {
                Ok(s) => s,
                Err(e) => {
                    // Checked when the study was read; cannot happen.
                    eprintln!("study {}: session {}: {e}", c.name, s.id);
                    return;
                }
            };
        setup.advisor = condition.and_then(|k| shared.config.advisor_for(k.advisor));
        setup.reserve = Some(Reserve {
            seats: s.seats.clone(),
            join_timeout: Duration::from_secs(c.join_timeout_s),
            grace: Duration::from_secs(c.grace_s),
            end_on_drop: !c.ai_fill,
            report: self.report.clone(),
        });
        let mut reg = shared.registry.lock().expect("registry lock");
        crate::spawn_session(&shared, &mut reg, &s.code, s.id.clone(), setup);
    }

    /// A session of a study told its study something.
    async fn on_report(&self, r: &Report) -> Result<()> {
        let session = match r {
            Report::SeatGone { session, .. } | Report::Ended { session, .. } => session,
        };
        let db = &self.db;
        let guard = db.lock.lock().await;
        let mut tx = db.pool.begin().await?;
        let Some(row) = sqlx::query(
            "SELECT s.team AS team, s.idx AS idx, s.state AS state, t.study AS study, \
             t.missions AS missions, t.condition AS condition \
             FROM sessions s JOIN teams t ON t.id = s.team WHERE s.id = $1",
        )
        .bind(session)
        .fetch_optional(&mut *tx)
        .await?
        else {
            return Ok(());
        };
        let study: String = row.try_get("study")?;
        let Some(c) = self.studies.get(&study) else {
            return Ok(());
        };
        db.lock_study(&mut tx, &study).await?;
        let team: String = row.try_get("team")?;
        let idx = row.try_get::<i64, _>("idx")? as usize;
        let state: String = row.try_get("state")?;
        let missions: Vec<String> =
            serde_json::from_str(&row.try_get::<String, _>("missions")?).unwrap_or_default();
        let condition: String = row.try_get("condition")?;
        if state != "running" {
            return Ok(());
        }
        let playing = members_in_phase(&mut tx, &team, "mission").await?;
        let now = crate::unix_ms();
        let mut next = None;
        match r {
            Report::SeatGone { seat, .. } => {
                for (s, p, _) in &playing {
                    if *s == usize::from(*seat) {
                        finish(&mut tx, c, p, Outcome::Dropped).await?;
                    }
                }
            }
            Report::Ended {
                completed,
                dropped,
                synced,
                ..
            } => {
                let mut left = Vec::new();
                for (s, p, resume) in &playing {
                    if dropped.contains(&(*s as u8)) {
                        finish(&mut tx, c, p, Outcome::Dropped).await?;
                    } else {
                        left.push((*s, p.clone(), resume.clone()));
                    }
                }
                if *completed && *synced {
                    sqlx::query(
                        "UPDATE sessions SET state = 'completed', ended_ms = $2, log_synced = 1 WHERE id = $1",
                    )
                    .bind(session)
                    .bind(now)
                    .execute(&mut *tx)
                    .await?;
                    if left.is_empty() {
                        set_team_state(&mut tx, &team, "done").await?;
                    } else if idx + 1 < missions.len() {
                        let mut s = self
                            .insert_session(&mut tx, &team, idx + 1, &missions[idx + 1], now)
                            .await?;
                        sqlx::query("UPDATE teams SET current = $2 WHERE id = $1")
                            .bind(&team)
                            .bind((idx + 1) as i64)
                            .execute(&mut *tx)
                            .await?;
                        for (seat, p, resume) in &left {
                            s.seats[*seat] = Some(ReservedSeat {
                                name: format!("Participant {}", seat + 1),
                                pid: p.clone(),
                                token: resume.clone(),
                            });
                        }
                        s.condition = condition;
                        next = Some(s);
                    } else if !c.survey.is_empty() {
                        for (_, p, _) in &left {
                            sqlx::query(
                                "UPDATE participants SET phase = 'survey', updated_ms = $3 \
                                 WHERE study = $1 AND pseudonym = $2 AND phase = 'mission'",
                            )
                            .bind(&study)
                            .bind(p)
                            .bind(now)
                            .execute(&mut *tx)
                            .await?;
                        }
                        set_team_state(&mut tx, &team, "survey").await?;
                    } else {
                        for (_, p, _) in &left {
                            finish(&mut tx, c, p, Outcome::Completed).await?;
                        }
                        set_team_state(&mut tx, &team, "done").await?;
                    }
                } else {
                    sqlx::query(
                        "UPDATE sessions SET state = 'ended', ended_ms = $2, log_synced = $3 WHERE id = $1",
                    )
                    .bind(session)
                    .bind(now)
                    .bind(i64::from(*synced))
                    .execute(&mut *tx)
                    .await?;
                    let outcome = if dropped.is_empty() {
                        Outcome::Interrupted
                    } else {
                        Outcome::TeammateDropped
                    };
                    for (_, p, _) in &left {
                        finish(&mut tx, c, p, outcome).await?;
                    }
                    set_team_state(&mut tx, &team, "ended").await?;
                }
            }
        }
        tx.commit().await?;
        drop(guard);
        if let Some(s) = next {
            self.spawn(c, &s);
        }
        Ok(())
    }
}

async fn set_team_state(tx: &mut AnyConnection, team: &str, state: &str) -> sqlx::Result<()> {
    sqlx::query("UPDATE teams SET state = $2 WHERE id = $1")
        .bind(team)
        .bind(state)
        .execute(&mut *tx)
        .await?;
    Ok(())
}

/// Members of `team` in `phase`: (seat, pseudonym, resume token).
async fn members_in_phase(
    tx: &mut AnyConnection,
    team: &str,
    phase: &str,
) -> sqlx::Result<Vec<(usize, String, String)>> {
    let rows = sqlx::query(
        "SELECT m.seat AS seat, m.pseudonym AS pseudonym, m.resume AS resume FROM members m \
         JOIN participants p ON p.study = m.study AND p.pseudonym = m.pseudonym \
         WHERE m.team = $1 AND p.phase = $2 ORDER BY m.seat",
    )
    .bind(team)
    .bind(phase)
    .fetch_all(&mut *tx)
    .await?;
    rows.iter()
        .map(|r| {
            Ok((
                r.try_get::<i64, _>("seat")? as usize,
                r.try_get("pseudonym")?,
                r.try_get("resume")?,
            ))
        })
        .collect()
}

/// A session to start once its transaction is committed.
#[derive(Clone, Debug)]
struct NewSession {
    id: String,
    code: String,
    mission: String,
    condition: String,
    seats: [Option<ReservedSeat>; N_AGENTS],
}

/// The first `people` compatible participants of `waiting` (indices, in
/// order of arrival in the lobby): with lobby role picks, no two picks of
/// the same role.
fn pick(waiting: &[Participant], people: usize, policy: RolePolicy) -> Vec<usize> {
    let mut taken: Vec<&str> = Vec::new();
    let mut out = Vec::new();
    for (i, p) in waiting.iter().enumerate() {
        if out.len() == people {
            break;
        }
        if policy == RolePolicy::Lobby
            && let Some(r) = &p.role_pick
        {
            if taken.contains(&r.as_str()) {
                continue;
            }
            taken.push(r);
        }
        out.push(i);
    }
    out
}

/// Which member of `group` takes each seat (`None`: an AI teammate).
fn assign_seats(
    waiting: &[Participant],
    group: &[usize],
    policy: RolePolicy,
) -> [Option<usize>; N_AGENTS] {
    let mut seats = [None; N_AGENTS];
    let mut order: Vec<usize> = (0..N_AGENTS).collect();
    if policy == RolePolicy::Random {
        // Fisher–Yates with the operating system's randomness.
        for i in (1..order.len()).rev() {
            let mut b = [0u8; 4];
            getrandom::fill(&mut b).expect("the operating system's random source");
            let j = (u32::from_le_bytes(b) as usize) % (i + 1);
            order.swap(i, j);
        }
    }
    let roles = roles();
    let mut rest = Vec::new();
    for &i in group {
        let picked = (policy == RolePolicy::Lobby)
            .then(|| waiting[i].role_pick.as_deref())
            .flatten()
            .and_then(|r| roles.iter().position(|x| x.name() == r))
            .filter(|&s| seats[s].is_none());
        match picked {
            Some(s) => seats[s] = Some(i),
            None => rest.push(i),
        }
    }
    let free: Vec<usize> = order.into_iter().filter(|&s| seats[s].is_none()).collect();
    for (i, s) in rest.into_iter().zip(free) {
        seats[s] = Some(i);
    }
    seats
}
