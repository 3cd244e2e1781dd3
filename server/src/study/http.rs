//! The participant's HTTP side of a study (JSON; docs/studies.md):
//! `GET /study/NAME` (the page), `GET /api/study/NAME/config`,
//! `POST /api/study/NAME/arrive`, `GET /api/study/NAME/state?token=T`,
//! `POST /api/study/NAME/step`.
//!
//! Bodies are read as JSON by hand so that every refusal is a 4xx with a
//! message naming the field; the server goes on serving.

use super::config::{Outcome, RolePolicy, StudyConfig, SurveyKind};
use super::{
    Inner, PARTICIPANT_COLS, Participant, StudyError, finish, next_phase, participant, roles,
};
use crate::Shared;
use axum::Router;
use axum::body::Bytes;
use axum::extract::{Path, Query, State};
use axum::http::StatusCode;
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use serde_json::{Map, Value, json};
use sqlx::Row;
use std::collections::BTreeMap;
use std::sync::Arc;

/// The longest text answer kept, in characters.
const MAX_TEXT: usize = 2000;
/// The longest platform id accepted.
const MAX_PID: usize = 64;

pub(crate) fn routes() -> Router<Arc<Shared>> {
    Router::new()
        .route("/study/{name}", get(page))
        .route("/api/study/{name}/config", get(config))
        .route("/api/study/{name}/arrive", post(arrive))
        .route("/api/study/{name}/state", get(state))
        .route("/api/study/{name}/step", post(step))
}

/// What a call answers when it fails.
enum ApiError {
    Bad(String),
    NotFound(String),
    /// The participant is not in the phase named: their state.
    Conflict(Value),
    Internal(String),
}

impl From<StudyError> for ApiError {
    fn from(e: StudyError) -> Self {
        match e {
            StudyError::UnknownStudy(_) | StudyError::NotFound(_) => {
                ApiError::NotFound(e.to_string())
            }
            StudyError::Bad(m) => ApiError::Bad(m),
            StudyError::Conflict(m) => ApiError::Conflict(json!({ "error": m })),
            StudyError::Db(e) => {
                eprintln!("studies: database: {e}");
                ApiError::Internal("the study database failed; try again".into())
            }
            StudyError::Other(m) => ApiError::Internal(m),
        }
    }
}

impl From<sqlx::Error> for ApiError {
    fn from(e: sqlx::Error) -> Self {
        StudyError::Db(e).into()
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let (status, body) = match self {
            ApiError::Bad(m) => (StatusCode::BAD_REQUEST, json!({ "error": m })),
            ApiError::NotFound(m) => (StatusCode::NOT_FOUND, json!({ "error": m })),
            ApiError::Conflict(v) => (StatusCode::CONFLICT, v),
            ApiError::Internal(m) => (StatusCode::INTERNAL_SERVER_ERROR, json!({ "error": m })),
        };
        (status, axum::Json(body)).into_response()
    }
}

type ApiResult = Result<axum::Json<Value>, ApiError>;

fn study<'a>(
    shared: &'a Shared,
    name: &str,
) -> Result<(&'a Arc<Inner>, &'a StudyConfig), ApiError> {
    shared.studies.get(name).map_err(ApiError::from)
}

/// The participant's page; it reads its own query.
async fn page(State(shared): State<Arc<Shared>>, Path(name): Path<String>) -> Response {
    if shared.studies.config(&name).is_none() {
        return (
            StatusCode::NOT_FOUND,
            format!(
                "There is no study called \"{}\" here. Check the link you were given.",
                clip(&name)
            ),
        )
            .into_response();
    }
    let Some(dir) = &shared.config.static_dir else {
        return (StatusCode::NOT_FOUND, "this server serves no pages").into_response();
    };
    let path = dir.join("static").join("study").join("index.html");
    match tokio::fs::read_to_string(&path).await {
        Ok(html) => Html(html).into_response(),
        Err(e) => (
            StatusCode::INTERNAL_SERVER_ERROR,
            format!("the study page cannot be read ({}): {e}", path.display()),
        )
            .into_response(),
    }
}

/// The public parts of the study: no answers, no codes.
async fn config(State(shared): State<Arc<Shared>>, Path(name): Path<String>) -> ApiResult {
    let (_, c) = study(&shared, &name)?;
    Ok(axum::Json(public_config(c)))
}

pub(crate) fn public_config(c: &StudyConfig) -> Value {
    let screening: Vec<Value> = c
        .screening
        .iter()
        .map(|s| json!({ "id": s.id, "text": s.text, "options": s.options }))
        .collect();
    let quiz: Vec<Value> = c
        .quiz
        .iter()
        .flat_map(|q| &q.questions)
        .map(|q| json!({ "id": q.id, "text": q.text, "options": q.options }))
        .collect();
    json!({
        "name": c.name,
        "title": c.title,
        "texts": c.texts,
        "screening": screening,
        "quiz": quiz,
        "quiz_pass": c.quiz.as_ref().map(|q| q.pass),
        "quiz_attempts": c.quiz.as_ref().map(|q| q.attempts),
        "survey": c.survey,
        "practice": c.practice,
        "missions": c.missions_per_team(),
        "lobby_timeout_s": c.lobby_timeout_s,
        "people": c.people,
        "roles": c.roles,
        "role_names": roles().iter().map(|r| r.name()).collect::<Vec<_>>(),
        "speed": c.speed,
        "mission_steps": c.mission_steps,
        "grace_s": c.grace_s,
        "check": { "require_graphics": c.check.require_graphics, "max_latency_ms": c.check.max_latency_ms },
        "phases": super::PHASES,
    })
}

fn body_object(body: &[u8]) -> Result<Map<String, Value>, ApiError> {
    match serde_json::from_slice::<Value>(body) {
        Ok(Value::Object(m)) => Ok(m),
        Ok(_) => Err(ApiError::Bad("the body is a JSON object".into())),
        Err(e) => Err(ApiError::Bad(format!("the body is not JSON: {e}"))),
    }
}

fn opt_string(m: &Map<String, Value>, field: &str, max: usize) -> Result<Option<String>, ApiError> {
    match m.get(field) {
        None | Some(Value::Null) => Ok(None),
        Some(Value::String(s)) if s.chars().count() <= max => Ok(Some(s.clone())),
        Some(Value::String(_)) => Err(ApiError::Bad(format!(
            "{field} is at most {max} characters"
        ))),
        Some(_) => Err(ApiError::Bad(format!("{field} is a string"))),
    }
}

/// `{pid, study_id?, session_id?}` → the participant's state and token.
async fn arrive(
    State(shared): State<Arc<Shared>>,
    Path(name): Path<String>,
    body: Bytes,
) -> ApiResult {
    let (inner, c) = study(&shared, &name)?;
    let m = body_object(&body)?;
    let pid = opt_string(&m, "pid", MAX_PID)?.unwrap_or_default();
    let valid = !pid.is_empty()
        && pid
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
    if !valid {
        return Err(ApiError::Bad(format!(
            "pid (the PROLIFIC_PID of the study link) is 1 to {MAX_PID} letters, digits, '-' or '_'"
        )));
    }
    let study_id = opt_string(&m, "study_id", MAX_PID)?;
    let session_id = opt_string(&m, "session_id", MAX_PID)?;
    let pseudonym = inner.pseudonym(&pid);
    let pool = &inner.db.pool;
    let find = || async {
        sqlx::query(&format!(
            "SELECT {PARTICIPANT_COLS} FROM participants WHERE study = $1 AND pseudonym = $2"
        ))
        .bind(&name)
        .bind(&pseudonym)
        .fetch_optional(pool)
        .await
    };
    let p = match find().await? {
        Some(r) => participant(&r)?,
        None => {
            // The mapping first: a participant in the database can always
            // be paid.
            inner
                .record_mapping(
                    &name,
                    &pseudonym,
                    &pid,
                    study_id.as_deref(),
                    session_id.as_deref(),
                )
                .map_err(|e| {
                    ApiError::Internal(format!("the pseudonym file cannot be written: {e}"))
                })?;
            let now = crate::unix_ms();
            let first = super::phases_before_lobby(c)[0];
            sqlx::query(
                "INSERT INTO participants (study, pseudonym, token, phase, arrived_ms, updated_ms) \
                 VALUES ($1, $2, $3, $4, $5, $5) ON CONFLICT (study, pseudonym) DO NOTHING",
            )
            .bind(&name)
            .bind(&pseudonym)
            .bind(crate::new_token())
            .bind(first)
            .bind(now)
            .execute(pool)
            .await?;
            if shared.config.verbose {
                println!("study {name}: participant {pseudonym} arrived");
            }
            participant(
                &find()
                    .await?
                    .ok_or_else(|| ApiError::Internal("arrival lost".into()))?,
            )?
        }
    };
    let mut s = inner.state(c, &p).await?;
    s["token"] = Value::String(p.token.clone());
    Ok(axum::Json(s))
}

async fn by_token(inner: &Inner, study: &str, token: &str) -> Result<Participant, ApiError> {
    if token.is_empty() || token.len() > 64 {
        return Err(ApiError::Bad("token (from arrive) is missing".into()));
    }
    let r = sqlx::query(&format!(
        "SELECT {PARTICIPANT_COLS} FROM participants WHERE study = $1 AND token = $2"
    ))
    .bind(study)
    .bind(token)
    .fetch_optional(&inner.db.pool)
    .await?
    .ok_or_else(|| {
        ApiError::NotFound("this token is not known in this study; arrive again".into())
    })?;
    Ok(participant(&r)?)
}

async fn state(
    State(shared): State<Arc<Shared>>,
    Path(name): Path<String>,
    Query(q): Query<BTreeMap<String, String>>,
) -> ApiResult {
    let (inner, c) = study(&shared, &name)?;
    let token = q.get("token").map(String::as_str).unwrap_or("");
    let p = by_token(inner, &name, token).await?;
    Ok(axum::Json(inner.state(c, &p).await?))
}

/// `{token, phase, answers?}`: advances the phase named.
async fn step(
    State(shared): State<Arc<Shared>>,
    Path(name): Path<String>,
    body: Bytes,
) -> ApiResult {
    let (inner, c) = study(&shared, &name)?;
    let m = body_object(&body)?;
    let token = opt_string(&m, "token", 64)?.unwrap_or_default();
    let phase = opt_string(&m, "phase", 32)?
        .ok_or_else(|| ApiError::Bad("phase (the phase to complete) is missing".into()))?;
    if !super::PHASES.contains(&phase.as_str()) {
        return Err(ApiError::Bad(format!(
            "phase is one of {}, not `{}`",
            super::PHASES.join(", "),
            clip(&phase)
        )));
    }
    let answers = match m.get("answers") {
        None | Some(Value::Null) => Map::new(),
        Some(Value::Object(a)) => a.clone(),
        Some(_) => return Err(ApiError::Bad("answers is an object (id → answer)".into())),
    };
    let p = by_token(inner, &name, &token).await?;
    if p.phase != phase {
        let mut s = inner.state(c, &p).await?;
        s["error"] = Value::String(format!("you are in phase {}, not {phase}", p.phase));
        return Err(ApiError::Conflict(s));
    }
    let mut extra = Map::new();
    inner.advance(c, &p, &answers, &mut extra).await?;
    let p = by_token(inner, &name, &token).await?;
    let mut s = inner.state(c, &p).await?;
    if let Value::Object(o) = &mut s {
        o.extend(extra);
    }
    Ok(axum::Json(s))
}

fn clip(s: &str) -> String {
    s.chars().take(40).collect()
}

fn answer_str<'a>(a: &'a Map<String, Value>, field: &str) -> Result<&'a str, ApiError> {
    match a.get(field) {
        Some(Value::String(s)) => Ok(s),
        Some(_) => Err(ApiError::Bad(format!("answers.{field} is a string"))),
        None => Err(ApiError::Bad(format!("answers.{field} is missing"))),
    }
}

fn no_unknown(a: &Map<String, Value>, known: &[&str]) -> Result<(), ApiError> {
    match a.keys().find(|k| !known.contains(&k.as_str())) {
        Some(k) => Err(ApiError::Bad(format!(
            "answers.{} is not a question here",
            clip(k)
        ))),
        None => Ok(()),
    }
}

impl Inner {
    /// The participant's state, as `state` answers it.
    async fn state(&self, c: &StudyConfig, p: &Participant) -> Result<Value, ApiError> {
        let now = crate::unix_ms();
        let mut s = json!({ "phase": p.phase, "study": c.name, "now_ms": now });
        let pool = &self.db.pool;
        match p.phase.as_str() {
            "quiz" => {
                let attempts = c.quiz.as_ref().map_or(0, |q| i64::from(q.attempts));
                s["attempts_left"] = json!((attempts - p.quiz_attempts).max(0));
            }
            "lobby" => {
                let n: i64 = sqlx::query(
                    "SELECT COUNT(*) AS n FROM participants WHERE study = $1 AND phase = 'lobby'",
                )
                .bind(&c.name)
                .fetch_one(pool)
                .await?
                .try_get("n")?;
                let timeout = i64::try_from(c.lobby_timeout_s).unwrap_or(i64::MAX / 4) * 1000;
                s["waiting"] = json!(n);
                s["needed"] = json!((c.people as i64 - n).max(0));
                s["people"] = json!(c.people);
                s["deadline_ms"] = json!(p.lobby_ms.unwrap_or(now) + timeout);
                s["role_pick"] = json!(p.role_pick);
            }
            "mission" => {
                let r = sqlx::query(
                    "SELECT m.seat AS seat, m.resume AS resume, t.current AS current, \
                     t.missions AS missions, s.code AS code, s.mission AS mission, s.id AS id \
                     FROM members m JOIN teams t ON t.id = m.team \
                     JOIN sessions s ON s.team = t.id AND s.idx = t.current \
                     WHERE m.study = $1 AND m.pseudonym = $2",
                )
                .bind(&c.name)
                .bind(&p.pseudonym)
                .fetch_optional(pool)
                .await?
                .ok_or_else(|| ApiError::Internal("the team's session is missing".into()))?;
                let seat = r.try_get::<i64, _>("seat")? as usize;
                let missions: Vec<String> =
                    serde_json::from_str(&r.try_get::<String, _>("missions")?).unwrap_or_default();
                s["team"] = json!(r.try_get::<String, _>("code")?);
                s["role"] = json!(roles().get(seat).map(|r| r.name()));
                s["seat"] = json!(seat);
                s["resume"] = json!(r.try_get::<String, _>("resume")?);
                s["mission"] = json!(r.try_get::<String, _>("mission")?);
                s["speed"] = json!(c.speed);
                s["mission_steps"] = json!(c.mission_steps);
                s["index"] = json!(r.try_get::<i64, _>("current")?);
                s["of"] = json!(missions.len());
            }
            "done" => {
                let r = sqlx::query(
                    "SELECT outcome, code FROM outcomes WHERE study = $1 AND pseudonym = $2",
                )
                .bind(&c.name)
                .bind(&p.pseudonym)
                .fetch_optional(pool)
                .await?;
                let (outcome, code) = match r {
                    Some(r) => (
                        r.try_get::<String, _>("outcome")?,
                        r.try_get::<Option<String>, _>("code")?,
                    ),
                    None => ("interrupted".to_string(), None),
                };
                let message = Outcome::parse(&outcome).map_or("", Outcome::message);
                s["outcome"] = json!(outcome);
                s["code"] = json!(code);
                s["message"] = json!(message);
            }
            _ => {}
        }
        Ok(s)
    }

    /// Moves `p` out of phase `p.phase` (`from`) to `to` (`None`: stays),
    /// unless someone else moved them first (409).
    async fn move_to(&self, c: &StudyConfig, p: &Participant, to: &str) -> Result<(), ApiError> {
        let now = crate::unix_ms();
        let r = sqlx::query(
            "UPDATE participants SET phase = $3, updated_ms = $4, \
             lobby_ms = CASE WHEN $3 = 'lobby' THEN $4 ELSE lobby_ms END \
             WHERE study = $1 AND pseudonym = $2 AND phase = $5",
        )
        .bind(&c.name)
        .bind(&p.pseudonym)
        .bind(to)
        .bind(now)
        .bind(&p.phase)
        .execute(&self.db.pool)
        .await?;
        if r.rows_affected() == 0 {
            return Err(ApiError::Conflict(json!({
                "error": "your state changed meanwhile; ask for it again"
            })));
        }
        Ok(())
    }

    /// Ends `p`'s part with `outcome` (once).
    async fn end_with(
        &self,
        c: &StudyConfig,
        p: &Participant,
        outcome: Outcome,
    ) -> Result<(), ApiError> {
        let _g = self.db.lock.lock().await;
        let mut tx = self.db.pool.begin().await?;
        finish(&mut tx, c, &p.pseudonym, outcome).await?;
        tx.commit().await?;
        Ok(())
    }

    async fn advance(
        &self,
        c: &StudyConfig,
        p: &Participant,
        a: &Map<String, Value>,
        extra: &mut Map<String, Value>,
    ) -> Result<(), ApiError> {
        let next = next_phase(c, &p.phase);
        match p.phase.as_str() {
            "screening" => {
                let ids: Vec<&str> = c.screening.iter().map(|s| s.id.as_str()).collect();
                no_unknown(a, &ids)?;
                let mut eligible = true;
                for s in &c.screening {
                    let v = answer_str(a, &s.id)?;
                    if !s.options.iter().any(|o| o == v) {
                        return Err(ApiError::Bad(format!(
                            "answers.{} is one of the options, not `{}`",
                            s.id,
                            clip(v)
                        )));
                    }
                    eligible &= s.accept.iter().any(|o| o == v);
                }
                // The answers themselves are not kept: only the outcome.
                if eligible {
                    self.move_to(c, p, next).await
                } else {
                    self.end_with(c, p, Outcome::Ineligible).await
                }
            }
            "consent" => {
                no_unknown(a, &["agree"])?;
                match a.get("agree") {
                    Some(Value::Bool(true)) => self.move_to(c, p, next).await,
                    Some(Value::Bool(false)) => self.end_with(c, p, Outcome::Declined).await,
                    _ => Err(ApiError::Bad("answers.agree is true or false".into())),
                }
            }
            "check" => {
                no_unknown(a, &["webgl2", "webgpu", "latency_ms"])?;
                let flag = |k: &str| match a.get(k) {
                    Some(Value::Bool(b)) => Ok(*b),
                    _ => Err(ApiError::Bad(format!("answers.{k} is true or false"))),
                };
                let webgl2 = flag("webgl2")?;
                let webgpu = flag("webgpu")?;
                let latency = match a.get("latency_ms") {
                    Some(Value::Number(n)) => n.as_f64().filter(|x| x.is_finite() && *x >= 0.0),
                    _ => None,
                }
                .ok_or_else(|| {
                    ApiError::Bad(
                        "answers.latency_ms is a number of milliseconds, 0 or more".into(),
                    )
                })?;
                let device = json!({ "webgl2": webgl2, "webgpu": webgpu, "latency_ms": latency });
                sqlx::query(
                    "UPDATE participants SET device = $3 WHERE study = $1 AND pseudonym = $2",
                )
                .bind(&c.name)
                .bind(&p.pseudonym)
                .bind(device.to_string())
                .execute(&self.db.pool)
                .await?;
                let graphics = webgl2 || webgpu || !c.check.require_graphics;
                let fast = c.check.max_latency_ms.is_none_or(|m| latency <= m);
                extra.insert("check_passed".into(), json!(graphics && fast));
                if graphics && fast {
                    self.move_to(c, p, next).await
                } else {
                    self.end_with(c, p, Outcome::Ineligible).await
                }
            }
            "instructions" | "practice" => {
                no_unknown(a, &[])?;
                self.move_to(c, p, next).await?;
                if next == "lobby" {
                    self.form_soon(c).await;
                }
                Ok(())
            }
            "quiz" => {
                let q = c
                    .quiz
                    .as_ref()
                    .ok_or_else(|| ApiError::Internal("no quiz".into()))?;
                let ids: Vec<&str> = q.questions.iter().map(|x| x.id.as_str()).collect();
                no_unknown(a, &ids)?;
                let mut correct = 0;
                let mut wrong = Vec::new();
                for x in &q.questions {
                    let v = answer_str(a, &x.id)?;
                    if !x.options.iter().any(|o| o == v) {
                        return Err(ApiError::Bad(format!(
                            "answers.{} is one of the options, not `{}`",
                            x.id,
                            clip(v)
                        )));
                    }
                    if v == x.answer {
                        correct += 1;
                    } else {
                        wrong.push(x.id.clone());
                    }
                }
                let passed = correct >= q.pass;
                extra.insert("passed".into(), json!(passed));
                extra.insert("correct".into(), json!(correct));
                extra.insert("wrong".into(), json!(wrong));
                if passed {
                    return self.move_to(c, p, next).await;
                }
                let r = sqlx::query(
                    "UPDATE participants SET quiz_attempts = quiz_attempts + 1 \
                     WHERE study = $1 AND pseudonym = $2 AND phase = 'quiz' AND quiz_attempts = $3",
                )
                .bind(&c.name)
                .bind(&p.pseudonym)
                .bind(p.quiz_attempts)
                .execute(&self.db.pool)
                .await?;
                if r.rows_affected() == 0 {
                    return Err(ApiError::Conflict(json!({
                        "error": "your state changed meanwhile; ask for it again"
                    })));
                }
                if p.quiz_attempts + 1 >= i64::from(q.attempts) {
                    self.end_with(c, p, Outcome::FailedQuiz).await?;
                }
                Ok(())
            }
            "lobby" => {
                no_unknown(a, &["role"])?;
                if a.is_empty() {
                    return Ok(());
                }
                if c.roles != RolePolicy::Lobby {
                    return Err(ApiError::Bad(
                        "answers.role: roles are not chosen in this study's lobby".into(),
                    ));
                }
                let role = answer_str(a, "role")?;
                if !roles().iter().any(|r| r.name() == role) {
                    return Err(ApiError::Bad(format!(
                        "answers.role is one of {}",
                        roles()
                            .iter()
                            .map(|r| r.name())
                            .collect::<Vec<_>>()
                            .join(", ")
                    )));
                }
                sqlx::query(
                    "UPDATE participants SET role_pick = $3 WHERE study = $1 AND pseudonym = $2 AND phase = 'lobby'",
                )
                .bind(&c.name)
                .bind(&p.pseudonym)
                .bind(role)
                .execute(&self.db.pool)
                .await?;
                self.form_soon(c).await;
                Ok(())
            }
            "survey" => self.survey(c, p, a).await,
            "mission" => Err(ApiError::Conflict(json!({
                "phase": "mission",
                "error": "the mission phase ends when the team's session ends"
            }))),
            _ => Err(ApiError::Conflict(json!({
                "phase": p.phase,
                "error": "nothing follows this phase"
            }))),
        }
    }

    /// Forms teams now rather than at the next tick of the studies' task.
    async fn form_soon(&self, c: &StudyConfig) {
        if let Err(e) = self.form(&c.name).await {
            eprintln!("study {}: forming teams: {e:#}", c.name);
        }
    }

    /// Checks and commits the survey with the `completed` outcome, in one
    /// transaction: the code is shown only once both are on disk.
    async fn survey(
        &self,
        c: &StudyConfig,
        p: &Participant,
        a: &Map<String, Value>,
    ) -> Result<(), ApiError> {
        let ids: Vec<&str> = c.survey.iter().map(|q| q.id.as_str()).collect();
        no_unknown(a, &ids)?;
        let mut kept = Map::new();
        for q in &c.survey {
            let v = a.get(&q.id).filter(|v| !v.is_null());
            let Some(v) = v else {
                if q.required {
                    return Err(ApiError::Bad(format!("answers.{} is missing", q.id)));
                }
                continue;
            };
            let ok = match q.kind {
                SurveyKind::Choice => v
                    .as_str()
                    .is_some_and(|s| q.options.iter().flatten().any(|o| o == s)),
                SurveyKind::Scale => v
                    .as_i64()
                    .is_some_and(|x| q.min.is_none_or(|m| x >= m) && q.max.is_none_or(|m| x <= m)),
                SurveyKind::Text => v.as_str().is_some_and(|s| s.chars().count() <= MAX_TEXT),
            };
            if !ok {
                let what = match q.kind {
                    SurveyKind::Choice => "one of the options".to_string(),
                    SurveyKind::Scale => format!(
                        "a whole number from {} to {}",
                        q.min.unwrap_or(i64::MIN),
                        q.max.unwrap_or(i64::MAX)
                    ),
                    SurveyKind::Text => format!("text of at most {MAX_TEXT} characters"),
                };
                return Err(ApiError::Bad(format!("answers.{} is {what}", q.id)));
            }
            kept.insert(q.id.clone(), v.clone());
        }
        let _g = self.db.lock.lock().await;
        let mut tx = self.db.pool.begin().await?;
        let now = crate::unix_ms();
        let moved = sqlx::query(
            "UPDATE participants SET updated_ms = $3 WHERE study = $1 AND pseudonym = $2 AND phase = 'survey'",
        )
        .bind(&c.name)
        .bind(&p.pseudonym)
        .bind(now)
        .execute(&mut *tx)
        .await?;
        if moved.rows_affected() == 0 {
            return Err(ApiError::Conflict(
                json!({ "error": "you are not in the survey" }),
            ));
        }
        sqlx::query(
            "INSERT INTO survey_answers (study, pseudonym, answers, at_ms) VALUES ($1, $2, $3, $4) \
             ON CONFLICT (study, pseudonym) DO NOTHING",
        )
        .bind(&c.name)
        .bind(&p.pseudonym)
        .bind(Value::Object(kept).to_string())
        .bind(now)
        .execute(&mut *tx)
        .await?;
        finish(&mut tx, c, &p.pseudonym, Outcome::Completed).await?;
        tx.commit().await?;
        Ok(())
    }
}
