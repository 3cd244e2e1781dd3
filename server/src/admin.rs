//! The experimenter's console: the page at `/admin` and its JSON API under
//! `/api/admin/…` (docs/admin.md).
//!
//! Every API route takes the console's token (`Config::admin_token`) as
//! `Authorization: Bearer TOKEN` and answers 401 without it, compared in
//! constant time; with no token configured the console is off and every
//! route answers 401. The token is never written anywhere: not to the
//! session logs, not to the data directory, not to the server's output
//! (only `usar serve` prints the console's link once, at start, with the
//! token in the URL fragment, which browsers never send).
//!
//! What it reads: the live sessions ([`session::Status`] and the console's
//! [`session::Detail`]: players, their pages' reports, tick lag, the
//! advisor's interventions), and the studies (`crate::study`). What it does:
//! [`session::AdminAction`]s sent to a session's task, which alone touches
//! its trial; and downloads: a session's log, a study's archive.

use crate::Shared;
use crate::session::{self, AdminAction, Event};
use axum::Router;
use axum::extract::{FromRequestParts, Path, State};
use axum::http::{HeaderMap, StatusCode, header, request::Parts};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use serde::Deserialize;
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::oneshot;
use usar_core::protocol::MAX_CHAT_CHARS;

/// How long a session may take to answer the console.
const REPLY_TIMEOUT: Duration = Duration::from_secs(5);
/// The format name of a study archive's manifest.
pub const ARCHIVE_FORMAT: &str = "usar-study-archive/1";

pub(crate) fn routes() -> Router<Arc<Shared>> {
    Router::new()
        .route("/admin", get(page))
        .route("/api/admin/overview", get(overview))
        .route("/api/admin/sessions", get(sessions))
        .route("/api/admin/sessions/{id}/log", get(session_log))
        .route("/api/admin/sessions/{id}/pause", post(pause))
        .route("/api/admin/sessions/{id}/resume", post(resume))
        .route("/api/admin/sessions/{id}/end", post(end))
        .route("/api/admin/sessions/{id}/message", post(message))
        .route("/api/admin/sessions/{id}/intervene", post(intervene))
        .route("/api/admin/sessions/{id}/remove", post(remove))
        .route("/api/admin/studies/{name}/manifest", get(manifest))
        .route("/api/admin/studies/{name}/archive", get(archive))
        .route("/api/admin/studies/{name}/remove", post(study_remove))
        // Any other console route: 401 without the token, 404 with it.
        .route("/api/admin", get(unknown).post(unknown))
        .route("/api/admin/{*rest}", get(unknown).post(unknown))
}

/// Proof that a request carries the console's token.
pub(crate) struct Admin;

impl FromRequestParts<Arc<Shared>> for Admin {
    type Rejection = Response;

    async fn from_request_parts(
        parts: &mut Parts,
        shared: &Arc<Shared>,
    ) -> Result<Self, Self::Rejection> {
        let given = bearer(&parts.headers);
        match (&shared.config.admin_token, given) {
            (Some(token), Some(given)) if same(token.as_bytes(), given.as_bytes()) => Ok(Admin),
            (None, _) => Err(unauthorized("the console is off on this server")),
            _ => Err(unauthorized(
                "the console needs its token (Authorization: Bearer TOKEN)",
            )),
        }
    }
}

fn bearer(headers: &HeaderMap) -> Option<&str> {
    let v = headers.get(header::AUTHORIZATION)?.to_str().ok()?;
    let (scheme, token) = v.split_once(' ')?;
    scheme.eq_ignore_ascii_case("bearer").then(|| token.trim())
}

/// Equal in time independent of where `a` and `b` differ (the length of
/// the configured token is not secret: generated ones are all 32 digits).
pub(crate) fn same(a: &[u8], b: &[u8]) -> bool {
    let mut diff = u8::from(a.len() != b.len());
    for (i, x) in a.iter().enumerate() {
        let y = b.get(i).copied().unwrap_or(!x);
        diff |= x ^ y;
    }
    std::hint::black_box(diff) == 0
}

fn unauthorized(why: &str) -> Response {
    (
        StatusCode::UNAUTHORIZED,
        [(header::WWW_AUTHENTICATE, "Bearer")],
        axum::Json(json!({ "error": why })),
    )
        .into_response()
}

fn error(status: StatusCode, why: impl Into<String>) -> Response {
    (status, axum::Json(json!({ "error": why.into() }))).into_response()
}

async fn unknown(_: Admin) -> Response {
    error(
        StatusCode::NOT_FOUND,
        "no such console route (docs/admin.md)",
    )
}

/// The console page; it reads the token from its URL fragment. The page
/// holds no data, so it is served to anyone while the console is on.
async fn page(State(shared): State<Arc<Shared>>) -> Response {
    if shared.config.admin_token.is_none() {
        return error(StatusCode::NOT_FOUND, "the console is off on this server");
    }
    let Some(dir) = &shared.config.static_dir else {
        return error(StatusCode::NOT_FOUND, "this server serves no pages");
    };
    let path = dir.join("static").join("admin").join("index.html");
    match tokio::fs::read_to_string(&path).await {
        Ok(html) => (
            [
                (header::CACHE_CONTROL, "no-store"),
                (header::REFERRER_POLICY, "no-referrer"),
            ],
            Html(html),
        )
            .into_response(),
        Err(e) => error(
            StatusCode::INTERNAL_SERVER_ERROR,
            format!("the console page cannot be read ({}): {e}", path.display()),
        ),
    }
}

/// A live session as the console lists it.
fn session_json(h: &session::Handle, study: Option<&Value>) -> Value {
    let mut v = serde_json::to_value(h.status()).unwrap_or_default();
    let detail = serde_json::to_value(h.detail()).unwrap_or_default();
    if let (Some(o), Some(d)) = (v.as_object_mut(), detail.as_object()) {
        o.extend(d.clone());
        o.insert(
            "watch".into(),
            format!("/index.html?mode=watch&session={}", h.id).into(),
        );
        o.insert("study".into(), study.cloned().unwrap_or(Value::Null));
    }
    v
}

fn live_handles(shared: &Shared) -> Vec<session::Handle> {
    let reg = shared.registry.lock().expect("registry lock");
    reg.ids.values().cloned().collect()
}

/// Every study's sessions, by session id (what the console adds to a live
/// session: its study, condition and mission index).
async fn study_sessions(shared: &Shared) -> (Vec<Value>, BTreeMap<String, Value>) {
    let mut studies = Vec::new();
    let mut by_id = BTreeMap::new();
    if !shared.studies.enabled() {
        return (studies, by_id);
    }
    let overview = shared.studies.overview().await;
    for o in overview {
        let sessions = shared.studies.sessions_of(&o.study).await;
        let mut v = serde_json::to_value(&o).unwrap_or_default();
        for s in &sessions {
            let mut sv = serde_json::to_value(s).unwrap_or_default();
            if let Some(m) = sv.as_object_mut() {
                m.insert("study".into(), o.study.clone().into());
                // Server paths stay on the server.
                m.remove("log_path");
            }
            by_id.insert(s.session.clone(), sv.clone());
        }
        if let Some(m) = v.as_object_mut() {
            m.insert(
                "sessions".into(),
                sessions
                    .iter()
                    .filter_map(|s| by_id.get(&s.session).cloned())
                    .collect(),
            );
        }
        studies.push(v);
    }
    (studies, by_id)
}

/// Everything the console shows, in one answer (it polls this).
async fn overview(_: Admin, State(shared): State<Arc<Shared>>) -> Response {
    let (studies, by_id) = study_sessions(&shared).await;
    let sessions: Vec<Value> = live_handles(&shared)
        .iter()
        .map(|h| session_json(h, by_id.get(&h.id)))
        .collect();
    let stats = shared.stats.snapshot();
    axum::Json(json!({
        "server": {
            "instance": shared.config.instance,
            "live_sessions": sessions.len(),
            "max_sessions": shared.config.max_sessions,
            "connections": stats.open_connections,
            "advisor": shared.config.advisor.mode.name(),
        },
        "studies": studies,
        "sessions": sessions,
    }))
    .into_response()
}

async fn sessions(_: Admin, State(shared): State<Arc<Shared>>) -> Response {
    let (_, by_id) = study_sessions(&shared).await;
    let list: Vec<Value> = live_handles(&shared)
        .iter()
        .map(|h| session_json(h, by_id.get(&h.id)))
        .collect();
    axum::Json(list).into_response()
}

/// Session ids go into file names: letters, digits and `-` only.
fn check_id(id: &str) -> Result<(), Response> {
    let ok =
        (1..=80).contains(&id.len()) && id.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-');
    if ok {
        Ok(())
    } else {
        Err(error(StatusCode::BAD_REQUEST, "not a session id"))
    }
}

/// The whole lines of a log (a running session's last line may be half
/// written).
fn whole_lines(mut bytes: Vec<u8>) -> Vec<u8> {
    let end = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    bytes.truncate(end);
    bytes
}

/// A session's log (live or finished), as JSON Lines.
async fn session_log(
    _: Admin,
    State(shared): State<Arc<Shared>>,
    Path(id): Path<String>,
) -> Response {
    if let Err(r) = check_id(&id) {
        return r;
    }
    let path = shared.store.path_of(&id);
    match tokio::fs::read(&path).await {
        Ok(bytes) => (
            [
                (header::CONTENT_TYPE, "application/jsonl".to_string()),
                (
                    header::CONTENT_DISPOSITION,
                    format!("attachment; filename=\"{id}.jsonl\""),
                ),
            ],
            whole_lines(bytes),
        )
            .into_response(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => error(
            StatusCode::NOT_FOUND,
            "no log for this session (it has not started, or never existed)",
        ),
        Err(e) => error(
            StatusCode::INTERNAL_SERVER_ERROR,
            format!("cannot read the log: {e}"),
        ),
    }
}

/// Sends `action` to live session `id` and answers with what it did.
async fn act(shared: &Shared, id: &str, action: AdminAction) -> Response {
    let Some(handle) = shared.session(id) else {
        return error(StatusCode::NOT_FOUND, "no live session has this id");
    };
    let (reply, answer) = oneshot::channel();
    let ev = Event::Admin { action, reply };
    if handle.tx.send(ev).await.is_err() {
        return error(StatusCode::NOT_FOUND, "the session is over");
    }
    match tokio::time::timeout(REPLY_TIMEOUT, answer).await {
        Ok(Ok(Ok(done))) => axum::Json(json!({ "ok": true, "done": done })).into_response(),
        Ok(Ok(Err(why))) => error(StatusCode::CONFLICT, why),
        Ok(Err(_)) => error(StatusCode::NOT_FOUND, "the session is over"),
        Err(_) => error(
            StatusCode::SERVICE_UNAVAILABLE,
            "the session did not answer in time",
        ),
    }
}

async fn pause(_: Admin, State(shared): State<Arc<Shared>>, Path(id): Path<String>) -> Response {
    act(&shared, &id, AdminAction::Pause).await
}

async fn resume(_: Admin, State(shared): State<Arc<Shared>>, Path(id): Path<String>) -> Response {
    act(&shared, &id, AdminAction::Resume).await
}

async fn end(_: Admin, State(shared): State<Arc<Shared>>, Path(id): Path<String>) -> Response {
    act(&shared, &id, AdminAction::End).await
}

/// A JSON body, or a 400 naming what is wrong (never a bare 422).
fn body<T: for<'de> Deserialize<'de>>(bytes: &[u8]) -> Result<T, Response> {
    serde_json::from_slice(bytes)
        .map_err(|e| error(StatusCode::BAD_REQUEST, format!("bad request body: {e}")))
}

fn check_text(text: &str) -> Result<String, Response> {
    let text = text.trim();
    let chars = text.chars().count();
    if chars == 0 || chars > MAX_CHAT_CHARS {
        return Err(error(
            StatusCode::BAD_REQUEST,
            format!("a text is 1 to {MAX_CHAT_CHARS} characters"),
        ));
    }
    Ok(text
        .chars()
        .filter(|c| !c.is_control() || *c == '\n')
        .collect())
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MessageBody {
    seat: usize,
    text: String,
}

async fn message(
    _: Admin,
    State(shared): State<Arc<Shared>>,
    Path(id): Path<String>,
    bytes: axum::body::Bytes,
) -> Response {
    let b: MessageBody = match body(&bytes) {
        Ok(b) => b,
        Err(r) => return r,
    };
    let text = match check_text(&b.text) {
        Ok(t) => t,
        Err(r) => return r,
    };
    act(&shared, &id, AdminAction::Message { seat: b.seat, text }).await
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct InterveneBody {
    /// Receivers by seat.
    seats: Vec<usize>,
    text: String,
    /// The intervention's type (`wizard_of_oz` when not given).
    #[serde(default)]
    kind: Option<String>,
}

async fn intervene(
    _: Admin,
    State(shared): State<Arc<Shared>>,
    Path(id): Path<String>,
    bytes: axum::body::Bytes,
) -> Response {
    let b: InterveneBody = match body(&bytes) {
        Ok(b) => b,
        Err(r) => return r,
    };
    let text = match check_text(&b.text) {
        Ok(t) => t,
        Err(r) => return r,
    };
    let mut seats = b.seats;
    seats.sort_unstable();
    seats.dedup();
    if seats.is_empty() {
        return error(StatusCode::BAD_REQUEST, "name at least one receiver seat");
    }
    let kind = b.kind.unwrap_or_else(|| "wizard_of_oz".to_string());
    let kind_ok = (1..=40).contains(&kind.len())
        && kind
            .bytes()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == b'_');
    if !kind_ok || kind == "pause" || kind == "resume" {
        return error(
            StatusCode::BAD_REQUEST,
            "an intervention type is 1 to 40 lower-case letters, digits or '_' (not pause or resume)",
        );
    }
    act(&shared, &id, AdminAction::Intervene { seats, text, kind }).await
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RemoveBody {
    seat: usize,
}

/// Removes the person in a seat. A study participant is removed from the
/// study (their outcome `removed`, which also hands the seat to an AI).
async fn remove(
    _: Admin,
    State(shared): State<Arc<Shared>>,
    Path(id): Path<String>,
    bytes: axum::body::Bytes,
) -> Response {
    let b: RemoveBody = match body(&bytes) {
        Ok(b) => b,
        Err(r) => return r,
    };
    let Some(handle) = shared.session(&id) else {
        return error(StatusCode::NOT_FOUND, "no live session has this id");
    };
    let (_, by_id) = study_sessions(&shared).await;
    if let Some(study) = by_id.get(&id).and_then(|s| s["study"].as_str()) {
        let pid = handle
            .detail()
            .players
            .get(b.seat)
            .and_then(|p| p.pid.clone());
        let Some(pid) = pid else {
            return error(
                StatusCode::CONFLICT,
                format!("nobody holds seat {}", b.seat),
            );
        };
        return study_remove_one(&shared, study, &pid).await;
    }
    act(&shared, &id, AdminAction::Remove { seat: b.seat }).await
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StudyRemoveBody {
    pseudonym: String,
}

async fn study_remove(
    _: Admin,
    State(shared): State<Arc<Shared>>,
    Path(name): Path<String>,
    bytes: axum::body::Bytes,
) -> Response {
    let b: StudyRemoveBody = match body(&bytes) {
        Ok(b) => b,
        Err(r) => return r,
    };
    study_remove_one(&shared, &name, &b.pseudonym).await
}

async fn study_remove_one(shared: &Shared, study: &str, pseudonym: &str) -> Response {
    use crate::study::StudyError;
    match shared.studies.remove(study, pseudonym).await {
        Ok(r) => axum::Json(json!({ "ok": true, "removed": r })).into_response(),
        Err(e @ (StudyError::UnknownStudy(_) | StudyError::NotFound(_))) => {
            error(StatusCode::NOT_FOUND, e.to_string())
        }
        Err(e @ StudyError::Conflict(_)) => error(StatusCode::CONFLICT, e.to_string()),
        Err(e @ StudyError::Bad(_)) => error(StatusCode::BAD_REQUEST, e.to_string()),
        Err(e) => error(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()),
    }
}

/// The manifest of a study's archive: one row per participant per session.
async fn manifest_json(shared: &Shared, name: &str) -> Result<Value, Response> {
    if shared.studies.config(name).is_none() {
        return Err(error(StatusCode::NOT_FOUND, "no study has this name"));
    }
    let rows = shared.studies.manifest(name).await;
    let mut sessions: Vec<String> = Vec::new();
    let mut participants = Vec::new();
    for r in rows {
        let mut v = serde_json::to_value(&r).unwrap_or_default();
        if let Some(m) = v.as_object_mut() {
            m.remove("log_path");
            m.insert("log_file".into(), format!("sessions/{}", r.log_file).into());
        }
        if !sessions.contains(&r.session) {
            sessions.push(r.session.clone());
        }
        participants.push(v);
    }
    Ok(json!({
        "format": ARCHIVE_FORMAT,
        "study": name,
        "created_unix_ms": crate::unix_ms(),
        "sessions": sessions,
        "rows": participants,
    }))
}

async fn manifest(
    _: Admin,
    State(shared): State<Arc<Shared>>,
    Path(name): Path<String>,
) -> Response {
    match manifest_json(&shared, &name).await {
        Ok(v) => axum::Json(v).into_response(),
        Err(r) => r,
    }
}

/// `NAME.tar.gz`: `manifest.json` and `sessions/ID.jsonl` for every session
/// of the study whose log is on disk.
async fn archive(
    _: Admin,
    State(shared): State<Arc<Shared>>,
    Path(name): Path<String>,
) -> Response {
    let manifest = match manifest_json(&shared, &name).await {
        Ok(v) => v,
        Err(r) => return r,
    };
    let ids: Vec<String> = manifest["sessions"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|s| s.as_str().map(str::to_string))
        .filter(|s| check_id(s).is_ok())
        .collect();
    let logs: Vec<(String, std::path::PathBuf)> = ids
        .into_iter()
        .map(|id| {
            let p = shared.store.path_of(&id);
            (id, p)
        })
        .collect();
    let built = tokio::task::spawn_blocking(move || build_archive(&manifest, &logs)).await;
    match built {
        Ok(Ok(bytes)) => (
            [
                (header::CONTENT_TYPE, "application/gzip".to_string()),
                (
                    header::CONTENT_DISPOSITION,
                    format!("attachment; filename=\"{name}.tar.gz\""),
                ),
            ],
            bytes,
        )
            .into_response(),
        Ok(Err(e)) => error(
            StatusCode::INTERNAL_SERVER_ERROR,
            format!("building the archive: {e}"),
        ),
        Err(e) => error(
            StatusCode::INTERNAL_SERVER_ERROR,
            format!("building the archive: {e}"),
        ),
    }
}

/// The archive's bytes (logs that are not on disk yet are left out; the
/// manifest still names their sessions).
pub(crate) fn build_archive(
    manifest: &Value,
    logs: &[(String, std::path::PathBuf)],
) -> std::io::Result<Vec<u8>> {
    let gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    let mut tar = tar::Builder::new(gz);
    let mtime = u64::try_from(crate::unix_ms() / 1000).unwrap_or(0);
    let add = |tar: &mut tar::Builder<_>, path: &str, bytes: &[u8]| {
        let mut h = tar::Header::new_gnu();
        h.set_size(bytes.len() as u64);
        h.set_mode(0o644);
        h.set_mtime(mtime);
        h.set_cksum();
        tar.append_data(&mut h, path, bytes)
    };
    let text = serde_json::to_vec_pretty(manifest).map_err(std::io::Error::other)?;
    add(&mut tar, "manifest.json", &text)?;
    for (id, path) in logs {
        match std::fs::read(path) {
            Ok(bytes) => add(
                &mut tar,
                &format!("sessions/{id}.jsonl"),
                &whole_lines(bytes),
            )?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(e),
        }
    }
    tar.into_inner()?.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_compare_equal_only_when_equal() {
        assert!(same(b"abc", b"abc"));
        assert!(!same(b"abc", b"abd"));
        assert!(!same(b"abc", b"ab"));
        assert!(!same(b"ab", b"abc"));
        assert!(!same(b"", b"a"));
        assert!(same(b"", b""));
    }

    #[test]
    fn the_bearer_token_is_read_from_the_header() {
        let mut h = HeaderMap::new();
        assert_eq!(bearer(&h), None);
        h.insert(header::AUTHORIZATION, "Bearer xyz".parse().unwrap());
        assert_eq!(bearer(&h), Some("xyz"));
        h.insert(header::AUTHORIZATION, "Basic xyz".parse().unwrap());
        assert_eq!(bearer(&h), None);
    }
}
