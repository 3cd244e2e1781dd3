//! The experimenter's console API (`/api/admin/…`, docs/admin.md) against
//! the server in-process: the token rules, and every session control, with
//! protocol clients playing over loopback.

use crate::common::{http, until};
use serde_json::{Value, json};
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use usar_core::log::{Data, PlayerKind, SeatReason, parse_log, replay};
use usar_core::protocol::{ClientMsg, ErrorCode, ServerMsg, TeamOptions};
use usar_core::role::Role;
use usar_server::client::Client;
use usar_server::{Config, Running, start};

const TOKEN: &str = "0123456789abcdef-console-token";

async fn server(token: Option<&str>) -> (Running, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let mut config = Config::new(SocketAddr::from(([127, 0, 0, 1], 0)), dir.path().into());
    config.admin_token = token.map(str::to_string);
    config.linger = Duration::from_secs(30);
    (start(config).await.unwrap(), dir)
}

async fn get(addr: SocketAddr, path: &str) -> Value {
    let (status, body) = http(addr, "GET", path, Some(&bearer()), None).await;
    assert_eq!(status, 200, "{path}: {}", String::from_utf8_lossy(&body));
    serde_json::from_slice(&body).unwrap()
}

async fn post(addr: SocketAddr, path: &str, body: Value) -> (u16, Value) {
    let (status, body) = http(addr, "POST", path, Some(&bearer()), Some(&body)).await;
    (status, serde_json::from_slice(&body).unwrap_or(Value::Null))
}

fn bearer() -> String {
    format!("Bearer {TOKEN}")
}

/// Every console route, with a path that names a session or study.
const ROUTES: &[(&str, &str)] = &[
    ("GET", "/api/admin/overview"),
    ("GET", "/api/admin/sessions"),
    ("GET", "/api/admin/sessions/abc/log"),
    ("POST", "/api/admin/sessions/abc/pause"),
    ("POST", "/api/admin/sessions/abc/resume"),
    ("POST", "/api/admin/sessions/abc/end"),
    ("POST", "/api/admin/sessions/abc/message"),
    ("POST", "/api/admin/sessions/abc/intervene"),
    ("POST", "/api/admin/sessions/abc/remove"),
    ("GET", "/api/admin/studies/pilot/manifest"),
    ("GET", "/api/admin/studies/pilot/archive"),
    ("POST", "/api/admin/studies/pilot/remove"),
    ("GET", "/api/admin"),
    ("GET", "/api/admin/no-such-route"),
];

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_console_route_refuses_without_the_right_token() {
    let (srv, _dir) = server(Some(TOKEN)).await;
    let wrong = [
        None,
        Some("Bearer wrong".to_string()),
        Some(format!("Bearer {}", &TOKEN[..TOKEN.len() - 1])),
        Some(format!("Bearer {TOKEN}x")),
        Some(format!("Basic {TOKEN}")),
        Some(TOKEN.to_string()),
    ];
    let body = json!({ "seat": 0, "text": "hi" });
    for (method, path) in ROUTES {
        for auth in &wrong {
            let (status, _) = http(srv.addr, method, path, auth.as_deref(), Some(&body)).await;
            assert_eq!(status, 401, "{method} {path} with {auth:?}");
        }
        // With the token the route exists (whatever it then says).
        let (status, _) = http(srv.addr, method, path, Some(&bearer()), Some(&body)).await;
        assert_ne!(status, 401, "{method} {path} with the token");
    }
    // A server without a token has the console off: 401 whatever is sent.
    let (off, _dir) = server(None).await;
    for (method, path) in ROUTES {
        let (status, _) = http(off.addr, method, path, Some(&bearer()), Some(&body)).await;
        assert_eq!(status, 401, "{method} {path} on a server without a console");
    }
}

/// What a participant's page was sent, gathered by a task that keeps
/// reading (so the session never counts it as behind).
#[derive(Default)]
struct Seen {
    chat: Vec<(String, String)>,
    interventions: Vec<(String, String, String)>,
    errors: Vec<(ErrorCode, String)>,
    step: u32,
    closed: bool,
}

async fn person(addr: SocketAddr, team: &str, role: Role, o: &TeamOptions) -> Arc<Mutex<Seen>> {
    let mut c = Client::connect(addr).await.unwrap();
    c.hello(team, Some(role), role.name(), None, Some(o.clone()))
        .await
        .unwrap();
    c.until(|m| matches!(m, ServerMsg::Welcome { .. }).then_some(()))
        .await
        .unwrap();
    let seen = Arc::new(Mutex::new(Seen::default()));
    let s = seen.clone();
    tokio::spawn(async move {
        // The page's reports: a round trip, then a hidden tab and back.
        for hidden in [true, false] {
            let r = ClientMsg::Report {
                rtt_ms: Some(42),
                behind: Some(1),
                hidden,
            };
            c.send(&r).await.unwrap();
        }
        loop {
            let m = match tokio::time::timeout(Duration::from_secs(60), c.recv()).await {
                Ok(Ok(Some(m))) => m,
                _ => break,
            };
            let mut s = s.lock().unwrap();
            let (chat, interventions, step) = match &m {
                ServerMsg::Frame { frame } => (&frame.chat, &frame.interventions, frame.step),
                ServerMsg::Delta { delta } => (&delta.chat, &delta.interventions, delta.step),
                ServerMsg::Error { code, message } => {
                    s.errors.push((*code, message.clone()));
                    continue;
                }
                _ => continue,
            };
            s.step = step;
            for c in chat {
                s.chat.push((c.sender.clone(), c.text.clone()));
            }
            for i in interventions {
                s.interventions
                    .push((i.advisor.clone(), i.kind.clone(), i.content.clone()));
            }
        }
        s.lock().unwrap().closed = true;
    });
    seen
}

async fn session_of(addr: SocketAddr, team: &str) -> Value {
    let list = get(addr, "/api/admin/sessions").await;
    list.as_array()
        .unwrap()
        .iter()
        .find(|s| s["team"] == team)
        .cloned()
        .unwrap_or(Value::Null)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_console_lists_pauses_messages_intervenes_removes_and_ends() {
    let (srv, dir) = server(Some(TOKEN)).await;
    let addr = srv.addr;
    let o = TeamOptions {
        mission: Some("saturn-a".into()),
        seed: Some(5),
        speed: Some(4),
        planning: Some(false),
        mission_steps: Some(2400),
        ..TeamOptions::default()
    };
    let medic = person(addr, "ADM", Role::Medic, &o).await;
    let engineer = person(addr, "ADM", Role::Engineer, &o).await;
    // In the lobby there is nothing to pause.
    let s = session_of(addr, "ADM").await;
    let id = s["session"].as_str().unwrap().to_string();
    assert_eq!(s["watch"], format!("/index.html?mode=watch&session={id}"));
    let (status, v) = post(addr, &format!("/api/admin/sessions/{id}/pause"), json!({})).await;
    assert_eq!(status, 409, "{v}");
    // A third person starts it.
    let transporter = person(addr, "ADM", Role::Transporter, &o).await;

    // The list: the session running, its players with their reports.
    until("the session runs with its reports", async || {
        let s = session_of(addr, "ADM").await;
        s["state"] == "running"
            && s["players"][0]["rtt_ms"] == 42
            && s["players"][0]["focus_losses"] == 1
            && s["players"][1]["connected"] == true
    })
    .await;
    let s = session_of(addr, "ADM").await;
    assert_eq!(s["players"][0]["role"], "medic");
    assert_eq!(s["players"][0]["name"], "medic");
    assert_eq!(s["players"][0]["human"], true);
    assert_eq!(s["players"][0]["hidden"], false);
    assert_eq!(s["paused"], false);
    assert!(s["tick_lag_ms"].is_number());
    let overview = get(addr, "/api/admin/overview").await;
    assert_eq!(overview["sessions"].as_array().unwrap().len(), 1);
    assert_eq!(overview["studies"], json!([]));

    // Pause: no tick while paused; resume: ticks again.
    let base = format!("/api/admin/sessions/{id}");
    let (status, v) = post(addr, &format!("{base}/pause"), json!({})).await;
    assert_eq!(status, 200, "{v}");
    let (status, _) = post(addr, &format!("{base}/pause"), json!({})).await;
    assert_eq!(status, 409);
    until("the console shows the pause", async || {
        session_of(addr, "ADM").await["paused"] == true
    })
    .await;
    let paused_at = session_of(addr, "ADM").await["step"].as_u64().unwrap();
    tokio::time::sleep(Duration::from_millis(600)).await;
    assert_eq!(
        session_of(addr, "ADM").await["step"].as_u64().unwrap(),
        paused_at,
        "the trial ticked while paused"
    );
    let (status, v) = post(addr, &format!("{base}/resume"), json!({})).await;
    assert_eq!(status, 200, "{v}");
    until("the trial ticks again", async || {
        session_of(addr, "ADM").await["step"].as_u64().unwrap() > paused_at + 2
    })
    .await;

    // A message only the engineer sees.
    let (status, v) = post(
        addr,
        &format!("{base}/message"),
        json!({ "seat": 1, "text": "engineer, please check your connection" }),
    )
    .await;
    assert_eq!(status, 200, "{v}");
    until("the engineer sees the message", async || {
        engineer
            .lock()
            .unwrap()
            .chat
            .iter()
            .any(|(from, t)| from == "experimenter" && t.contains("check your connection"))
    })
    .await;
    // A Wizard-of-Oz intervention to the medic.
    let (status, v) = post(
        addr,
        &format!("{base}/intervene"),
        json!({ "seats": [0], "text": "Medic, a critical victim waits in the west wing." }),
    )
    .await;
    assert_eq!(status, 200, "{v}");
    until("the medic sees the intervention", async || {
        medic
            .lock()
            .unwrap()
            .interventions
            .iter()
            .any(|(a, k, c)| a == "experimenter" && k == "wizard_of_oz" && c.contains("west wing"))
    })
    .await;
    // Refused: bad bodies, unknown seats, an unknown session.
    for (path, body) in [
        ("message", json!({ "seat": 7, "text": "x" })),
        ("message", json!({ "seat": 0, "text": "" })),
        ("message", json!({ "seat": 0 })),
        ("intervene", json!({ "seats": [], "text": "x" })),
        (
            "intervene",
            json!({ "seats": [0], "text": "x", "kind": "Bad Kind" }),
        ),
        (
            "intervene",
            json!({ "seats": [0], "text": "x", "kind": "pause" }),
        ),
        ("remove", json!({ "seat": "medic" })),
    ] {
        let (status, v) = post(addr, &format!("{base}/{path}"), body.clone()).await;
        assert!(
            status == 400 || status == 409,
            "{path} {body}: {status} {v}"
        );
    }
    let (status, _) = post(addr, "/api/admin/sessions/nope/end", json!({})).await;
    assert_eq!(status, 404);

    // Remove the transporter: an AI plays the seat for good.
    let (status, v) = post(addr, &format!("{base}/remove"), json!({ "seat": 2 })).await;
    assert_eq!(status, 200, "{v}");
    until("the transporter's page is told and closed", async || {
        let t = transporter.lock().unwrap();
        t.closed && t.errors.iter().any(|(c, _)| *c == ErrorCode::Ended)
    })
    .await;
    until("the console shows an AI in the seat", async || {
        let p = &session_of(addr, "ADM").await["players"][2];
        p["human"] == false && p["gone"] == true && p["connected"] == false
    })
    .await;

    // End: the session stops, its log is complete and replays.
    let (status, v) = post(addr, &format!("{base}/end"), json!({})).await;
    assert_eq!(status, 200, "{v}");
    until("the session is ended", async || {
        session_of(addr, "ADM").await["state"] == "ended"
    })
    .await;
    let (status, _) = post(addr, &format!("{base}/pause"), json!({})).await;
    assert_eq!(status, 409);
    let (status, log) = http(addr, "GET", &format!("{base}/log"), Some(&bearer()), None).await;
    assert_eq!(status, 200);
    let lines = parse_log(std::str::from_utf8(&log).unwrap()).unwrap();
    let report = replay(&lines).expect("the log replays");
    let by_hand: Vec<&str> = report
        .interventions
        .iter()
        .filter(|i| i.advisor == "experimenter")
        .map(|i| i.kind.as_str())
        .collect();
    assert_eq!(by_hand, ["pause", "resume", "wizard_of_oz"]);
    let woz = report
        .interventions
        .iter()
        .find(|i| i.kind == "wizard_of_oz")
        .unwrap();
    assert_eq!(woz.receivers, ["medic"]);
    assert!(woz.explanation.contains("experimenter console"));
    assert!(
        report
            .chats
            .iter()
            .any(|c| c.sender == "experimenter" && c.addressees == ["engineer"])
    );
    let left = lines.iter().any(|m| {
        matches!(&m.data, Data::Seat(s)
            if s.agent == 2 && s.played_by == PlayerKind::Ai && s.reason == SeatReason::Left)
    });
    assert!(left, "the log does not say the transporter left");
    // The console's totals.
    let s = session_of(addr, "ADM").await;
    assert!(s["by_hand"].as_u64().unwrap() >= 4, "{s}");
    let recent = s["recent"].as_array().unwrap();
    assert!(recent.iter().any(|i| i["type"] == "wizard_of_oz"), "{s}");

    // The token is nowhere in the data directory.
    for entry in walk(dir.path()) {
        let bytes = std::fs::read(&entry).unwrap();
        assert!(
            !bytes.windows(TOKEN.len()).any(|w| w == TOKEN.as_bytes()),
            "the console token is in {}",
            entry.display()
        );
    }
    assert!(!medic.lock().unwrap().closed || medic.lock().unwrap().step > 0);
}

fn walk(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

/// A log is served for any session id that has one, and only ids that can
/// be file names are read.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn logs_are_read_by_session_id_only() {
    let (srv, dir) = server(Some(TOKEN)).await;
    std::fs::write(dir.path().join("secret.txt"), "no").unwrap();
    for path in [
        "/api/admin/sessions/..%2Fsecret.txt/log",
        "/api/admin/sessions/a.b/log",
        "/api/admin/sessions/missing/log",
    ] {
        let (status, _) = http(srv.addr, "GET", path, Some(&bearer()), None).await;
        assert!(status == 400 || status == 404, "{path}: {status}");
    }
}
