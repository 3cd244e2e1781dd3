//! `usar serve --study` as a process, killed with SIGKILL while people wait
//! in the lobby and a team plays: after the restart nobody is lost from the
//! study's records, the mission in flight is marked interrupted with its
//! code, the lobby still holds its people, and no code is issued twice.
//! On SQLite, and on Postgres when `USAR_TEST_POSTGRES` names a server.

use crate::common::serve;
use crate::http::{http, until_within};
use serde_json::{Value, json};
use std::net::SocketAddr;
use std::path::Path;

const TOKEN: &str = "0123456789abcdef-console-token";

async fn call(addr: SocketAddr, method: &str, path: &str, body: Option<Value>) -> Value {
    let auth = format!("Bearer {TOKEN}");
    let (status, body) = http(addr, method, path, Some(&auth), body.as_ref()).await;
    let v = serde_json::from_slice(&body).unwrap_or(Value::Null);
    assert_eq!(status, 200, "{method} {path}: {v}");
    v
}

/// Arrives as `pid` and passes every phase up to the lobby; the token.
async fn to_lobby(addr: SocketAddr, study: &str, pid: &str) -> String {
    let arrive = format!("/api/study/{study}/arrive");
    let mut s = call(addr, "POST", &arrive, Some(json!({ "pid": pid }))).await;
    let token = s["token"].as_str().unwrap().to_string();
    loop {
        let phase = s["phase"].as_str().unwrap().to_string();
        let answers = match phase.as_str() {
            "lobby" | "mission" => return token,
            "screening" => json!({ "adult": "yes" }),
            "consent" => json!({ "agree": true }),
            "check" => json!({ "webgl2": true, "webgpu": false, "latency_ms": 5 }),
            "quiz" => json!({ "medic": "The medic" }),
            _ => json!({}),
        };
        let body = json!({ "token": token, "phase": phase, "answers": answers });
        s = call(
            addr,
            "POST",
            &format!("/api/study/{study}/step"),
            Some(body),
        )
        .await;
    }
}

async fn state(addr: SocketAddr, study: &str, token: &str) -> Value {
    call(
        addr,
        "GET",
        &format!("/api/study/{study}/state?token={token}"),
        None,
    )
    .await
}

fn restart_survives(db: Option<&str>) {
    let dir = tempfile::tempdir().unwrap();
    // A study of its own name, so that runs can share one Postgres database.
    let mut b = [0u8; 4];
    getrandom::fill(&mut b).unwrap();
    let name = format!("restart-{:02x}{:02x}{:02x}{:02x}", b[0], b[1], b[2], b[3]);
    let tiny = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/test-tiny.toml"),
    )
    .unwrap();
    let text = tiny
        .replacen("name = \"test-tiny\"", &format!("name = \"{name}\""), 1)
        .replacen("\npractice = ", "\n# practice = ", 1)
        .replacen("join_timeout_s = 15", "join_timeout_s = 1", 1)
        .replacen("lobby_timeout_s = 20", "lobby_timeout_s = 600", 1)
        .replacen("mission_steps = 60", "mission_steps = 2400", 1);
    let file = dir.path().join("study.toml");
    std::fs::write(&file, text).unwrap();
    let data = dir.path().join("data");
    let mut args = vec!["--study", file.to_str().unwrap(), "--admin-token", TOKEN];
    if let Some(url) = db {
        args.extend(["--db", url]);
    }
    let rt = tokio::runtime::Runtime::new().unwrap();

    let (mut child, addr, _) = serve(&data, &args);
    let (team, lobby) = rt.block_on(async {
        let mut team = Vec::new();
        for pid in ["T1", "T2", "T3"] {
            team.push(to_lobby(addr, &name, pid).await);
        }
        until_within(30, "the team's mission runs", async || {
            let sessions = call(addr, "GET", "/api/admin/sessions", None).await;
            sessions
                .as_array()
                .unwrap()
                .iter()
                .any(|s| s["state"] == "running" && s["step"].as_u64() > Some(4))
        })
        .await;
        let mut lobby = Vec::new();
        for pid in ["L1", "L2"] {
            lobby.push(to_lobby(addr, &name, pid).await);
        }
        for t in &team {
            assert_eq!(state(addr, &name, t).await["phase"], "mission");
        }
        for t in &lobby {
            assert_eq!(state(addr, &name, t).await["phase"], "lobby");
        }
        (team, lobby)
    });
    // SIGKILL: nothing is written after this.
    child.kill().unwrap();
    child.wait().unwrap();

    let mut codes = Vec::new();
    for round in 0..2 {
        let (mut child, addr, _) = serve(&data, &args);
        rt.block_on(async {
            let mut now = Vec::new();
            for t in &team {
                let s = state(addr, &name, t).await;
                assert_eq!(
                    (s["phase"].clone(), s["outcome"].clone()),
                    (json!("done"), json!("interrupted")),
                    "{s}"
                );
                assert_eq!(s["code"], "TINY-INTERRUPTED", "{s}");
                now.push(s["code"].clone());
            }
            for t in &lobby {
                assert_eq!(
                    state(addr, &name, t).await["phase"],
                    "lobby",
                    "round {round}"
                );
            }
            let o = call(addr, "GET", "/api/admin/overview", None).await;
            let o = &o["studies"][0];
            assert_eq!(o["arrived"], 5, "{o}");
            assert_eq!(o["lobby"], 2, "{o}");
            assert_eq!(o["outcomes"], json!({ "interrupted": 3 }), "{o}");
            let m = call(
                addr,
                "GET",
                &format!("/api/admin/studies/{name}/manifest"),
                None,
            )
            .await;
            let rows = m["rows"].as_array().unwrap();
            assert_eq!(rows.len(), 3, "{m}");
            assert!(
                rows.iter().all(|r| r["session_state"] == "interrupted"),
                "{m}"
            );
            codes.push(now);
        });
        child.kill().unwrap();
        child.wait().unwrap();
    }
    assert_eq!(codes[0], codes[1], "a code changed between restarts");
}

#[test]
fn a_killed_study_server_loses_nobody_on_sqlite() {
    restart_survives(None);
}

#[test]
fn a_killed_study_server_loses_nobody_on_postgres() {
    match std::env::var("USAR_TEST_POSTGRES") {
        Ok(url) => restart_survives(Some(&url)),
        Err(_) => {
            assert!(
                std::env::var_os("CI").is_none(),
                "CI is set but USAR_TEST_POSTGRES is not (scripts/test.sh starts PostgreSQL)"
            );
            eprintln!("USAR_TEST_POSTGRES is not set: skipped");
        }
    }
}

/// A study file that does not read stops the server at start, naming the
/// file, the line and the field.
#[test]
fn a_malformed_study_file_is_refused_at_start() {
    let dir = tempfile::tempdir().unwrap();
    let tiny = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/test-tiny.toml"),
    )
    .unwrap();
    let bad = tiny.replacen("grace_s = 30", "grace_s = \"thirty\"", 1);
    let line = bad.lines().position(|l| l.starts_with("grace_s")).unwrap() + 1;
    let file = dir.path().join("bad.toml");
    std::fs::write(&file, bad).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_usar"))
        .args(["serve", "--addr", "127.0.0.1:0", "--no-admin", "--study"])
        .arg(&file)
        .arg("--data")
        .arg(dir.path().join("data"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.toml"), "{err}");
    assert!(err.contains(&format!("line {line}")), "{err}");
    assert!(err.contains("grace_s"), "{err}");
}
