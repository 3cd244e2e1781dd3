//! Studies (`usar serve --study`, docs/studies.md) against the server
//! in-process, over HTTP on loopback: the participant's path from arrival to
//! code, team formation under a burst of arrivals, and each outcome. Every
//! test runs on SQLite and, when `USAR_TEST_POSTGRES` names a server (as
//! scripts/test.sh does), on a fresh Postgres database too.

use crate::common::{http, until_within};
use serde_json::{Value, json};
use std::collections::{BTreeMap, BTreeSet};
use std::net::SocketAddr;
use std::path::Path;
use std::time::Duration;
use usar_server::study::StudyConfig;
use usar_server::{Config, Running, start};

const TOKEN: &str = "0123456789abcdef-console-token";
const TINY: &str = include_str!("../../../studies/test-tiny.toml");

/// The databases to run on: SQLite (`None`: the default file under the data
/// directory) and a new database on `USAR_TEST_POSTGRES`, if set. Under CI
/// a missing Postgres fails instead of being skipped.
async fn backends() -> Vec<Option<String>> {
    let mut v = vec![None];
    match std::env::var("USAR_TEST_POSTGRES") {
        Ok(base) => v.push(Some(fresh_postgres(&base).await)),
        Err(_) => {
            assert!(
                std::env::var_os("CI").is_none(),
                "CI is set but USAR_TEST_POSTGRES is not: scripts/test.sh starts a PostgreSQL for these tests"
            );
            eprintln!("USAR_TEST_POSTGRES is not set: Postgres skipped");
        }
    }
    v
}

/// A new, empty database on the server `base` names; its URL.
async fn fresh_postgres(base: &str) -> String {
    use sqlx::Connection;
    let mut c = sqlx::postgres::PgConnection::connect(base)
        .await
        .unwrap_or_else(|e| panic!("USAR_TEST_POSTGRES={base}: {e}"));
    let mut b = [0u8; 6];
    getrandom::fill(&mut b).unwrap();
    let name: String = std::iter::once("usar_test_".to_string())
        .chain(b.iter().map(|x| format!("{x:02x}")))
        .collect();
    sqlx::query(&format!("CREATE DATABASE {name}"))
        .execute(&mut c)
        .await
        .unwrap();
    let (head, _) = base.rsplit_once('/').expect("a postgres://…/DATABASE URL");
    format!("{head}/{name}")
}

/// The tiny test study, changed by `edit`.
fn tiny(edit: impl FnOnce(&mut StudyConfig)) -> StudyConfig {
    let mut c = StudyConfig::parse(TINY).unwrap();
    edit(&mut c);
    c
}

async fn server(data: &Path, db: Option<String>, study: StudyConfig) -> Running {
    let mut config = Config::new(SocketAddr::from(([127, 0, 0, 1], 0)), data.into());
    config.admin_token = Some(TOKEN.into());
    config.studies = vec![study];
    config.db = db;
    config.linger = Duration::from_secs(30);
    start(config).await.unwrap()
}

async fn call(addr: SocketAddr, method: &str, path: &str, body: Option<Value>) -> (u16, Value) {
    let auth = format!("Bearer {TOKEN}");
    let (status, body) = http(addr, method, path, Some(&auth), body.as_ref()).await;
    (status, serde_json::from_slice(&body).unwrap_or(Value::Null))
}

async fn post(addr: SocketAddr, path: &str, body: Value) -> (u16, Value) {
    call(addr, "POST", path, Some(body)).await
}

async fn state(addr: SocketAddr, study: &str, token: &str) -> Value {
    let (status, v) = call(
        addr,
        "GET",
        &format!("/api/study/{study}/state?token={token}"),
        None,
    )
    .await;
    assert_eq!(status, 200, "{v}");
    v
}

/// The answers that pass phase `phase` of the tiny study.
fn passing(phase: &str) -> Value {
    match phase {
        "screening" => json!({ "adult": "yes" }),
        "consent" => json!({ "agree": true }),
        "check" => json!({ "webgl2": true, "webgpu": false, "latency_ms": 12 }),
        "quiz" => json!({ "medic": "The medic" }),
        "survey" => json!({ "workload": 4, "advisor_seen": "no", "comments": "fine" }),
        _ => json!({}),
    }
}

/// Arrives as `pid`; returns the token and the state answered.
async fn arrive(addr: SocketAddr, study: &str, pid: &str) -> (String, Value) {
    let (status, v) = post(
        addr,
        &format!("/api/study/{study}/arrive"),
        json!({ "pid": pid, "study_id": "S1", "session_id": format!("X-{pid}") }),
    )
    .await;
    assert_eq!(status, 200, "{v}");
    (v["token"].as_str().unwrap().to_string(), v)
}

async fn step(
    addr: SocketAddr,
    study: &str,
    token: &str,
    phase: &str,
    answers: Value,
) -> (u16, Value) {
    post(
        addr,
        &format!("/api/study/{study}/step"),
        json!({ "token": token, "phase": phase, "answers": answers }),
    )
    .await
}

/// Arrives as `pid` and passes every phase up to the lobby; the token.
async fn to_lobby(addr: SocketAddr, study: &str, pid: &str) -> String {
    let (token, mut s) = arrive(addr, study, pid).await;
    loop {
        let phase = s["phase"].as_str().unwrap().to_string();
        if matches!(phase.as_str(), "lobby" | "mission" | "survey" | "done") {
            return token;
        }
        let (status, v) = step(addr, study, &token, &phase, passing(&phase)).await;
        assert_eq!(status, 200, "{pid} at {phase}: {v}");
        s = v;
    }
}

async fn overview(addr: SocketAddr) -> Value {
    let (status, v) = call(addr, "GET", "/api/admin/overview", None).await;
    assert_eq!(status, 200, "{v}");
    v["studies"][0].clone()
}

/// Issue 12's load test: 60 arrivals within one second form 20 teams of
/// three, the two conditions get 10 each, and nobody is in two teams.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sixty_arrivals_in_a_second_form_twenty_balanced_teams() {
    for db in backends().await {
        let dir = tempfile::tempdir().unwrap();
        let study = tiny(|c| {
            // Straight to the lobby; the teams' sessions wait for their
            // people (who never connect here), so nothing is simulated.
            c.practice = None;
            c.join_timeout_s = 600;
            c.lobby_timeout_s = 600;
        });
        let srv = server(dir.path(), db.clone(), study).await;
        let addr = srv.addr;
        let t0 = std::time::Instant::now();
        let arrivals: Vec<_> = (0..60)
            .map(|i| {
                tokio::spawn(async move { to_lobby(addr, "test-tiny", &format!("P{i:02}")).await })
            })
            .collect();
        let mut tokens = Vec::new();
        for a in arrivals {
            tokens.push(a.await.unwrap());
        }
        let took = t0.elapsed();
        eprintln!("60 arrivals passed to the lobby in {took:?} ({db:?})");
        until_within(30, "every arrival is in a team", async || {
            overview(addr).await["mission"] == 60
        })
        .await;
        let mut teams: BTreeMap<String, BTreeSet<u64>> = BTreeMap::new();
        for t in &tokens {
            let s = state(addr, "test-tiny", t).await;
            assert_eq!(s["phase"], "mission", "{s}");
            let seats = teams
                .entry(s["team"].as_str().unwrap().to_string())
                .or_default();
            assert!(
                seats.insert(s["seat"].as_u64().unwrap()),
                "two people in one seat: {s}"
            );
        }
        assert_eq!(teams.len(), 20, "{teams:?}");
        assert!(teams.values().all(|s| s.len() == 3), "{teams:?}");
        let o = overview(addr).await;
        assert_eq!(o["teams"], 20, "{o}");
        assert_eq!(o["arrived"], 60, "{o}");
        let per: Vec<(String, u64)> = o["conditions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| {
                (
                    c["condition"].as_str().unwrap().to_string(),
                    c["teams"].as_u64().unwrap(),
                )
            })
            .collect();
        assert_eq!(
            per,
            [("advisor".to_string(), 10), ("none".to_string(), 10)],
            "{o}"
        );
        // The manifest: each participant in exactly one session.
        let (status, m) = call(addr, "GET", "/api/admin/studies/test-tiny/manifest", None).await;
        assert_eq!(status, 200, "{m}");
        let rows = m["rows"].as_array().unwrap();
        let people: BTreeSet<&str> = rows
            .iter()
            .map(|r| r["pseudonym"].as_str().unwrap())
            .collect();
        assert_eq!((rows.len(), people.len()), (60, 60), "{m}");
        srv.abort();
    }
}

/// One participant (the study's other seats are AI teammates) from the
/// study link to the completion code, which is shown once the session's log
/// and the survey are on disk; coming back shows the same code and runs
/// nothing again.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_participant_goes_from_arrival_to_their_code_once() {
    for db in backends().await {
        let dir = tempfile::tempdir().unwrap();
        let study = tiny(|c| {
            c.people = 1;
            c.join_timeout_s = 1;
        });
        let srv = server(dir.path(), db.clone(), study).await;
        let addr = srv.addr;
        // The public config names the phases but not the quiz's answers.
        let (status, c) = call(addr, "GET", "/api/study/test-tiny/config", None).await;
        assert_eq!(status, 200, "{c}");
        assert!(!c.to_string().contains("\"answer\""), "{c}");
        let (token, _) = arrive(addr, "test-tiny", "ALICE").await;
        // A wrong answer is counted; the right one passes.
        let mut phase = state(addr, "test-tiny", &token).await["phase"]
            .as_str()
            .unwrap()
            .to_string();
        while phase != "lobby" && phase != "mission" {
            if phase == "quiz" {
                let (status, v) = step(
                    addr,
                    "test-tiny",
                    &token,
                    "quiz",
                    json!({ "medic": "The engineer" }),
                )
                .await;
                assert_eq!(status, 200, "{v}");
                assert_eq!(
                    (v["passed"].clone(), v["attempts_left"].clone()),
                    (json!(false), json!(1)),
                    "{v}"
                );
            }
            let (status, v) = step(addr, "test-tiny", &token, &phase, passing(&phase)).await;
            assert_eq!(status, 200, "{phase}: {v}");
            phase = v["phase"].as_str().unwrap().to_string();
        }
        until_within(30, "the team forms", async || {
            state(addr, "test-tiny", &token).await["phase"] == "mission"
        })
        .await;
        let s = state(addr, "test-tiny", &token).await;
        assert_eq!(
            (s["index"].clone(), s["of"].clone()),
            (json!(0), json!(1)),
            "{s}"
        );
        assert!(s["resume"].as_str().is_some_and(|r| !r.is_empty()), "{s}");
        // The participant never connects: after the join timeout an AI plays
        // the seat, and the 60-step mission ends.
        until_within(60, "the mission ends", async || {
            state(addr, "test-tiny", &token).await["phase"] == "survey"
        })
        .await;
        let (status, v) = step(
            addr,
            "test-tiny",
            &token,
            "survey",
            json!({ "workload": 9, "advisor_seen": "no" }),
        )
        .await;
        assert_eq!(status, 400, "{v}");
        assert!(v.to_string().contains("workload"), "{v}");
        let (status, v) = step(addr, "test-tiny", &token, "survey", passing("survey")).await;
        assert_eq!(status, 200, "{v}");
        assert_eq!(
            (v["phase"].clone(), v["outcome"].clone(), v["code"].clone()),
            (json!("done"), json!("completed"), json!("TINY-COMPLETED")),
            "{v}"
        );
        // On disk: the session's log, the survey in the manifest.
        let (_, m) = call(addr, "GET", "/api/admin/studies/test-tiny/manifest", None).await;
        let row = &m["rows"][0];
        assert_eq!(row["survey"]["workload"], 4, "{m}");
        assert_eq!(row["code"], "TINY-COMPLETED", "{m}");
        let log = dir.path().join(row["log_file"].as_str().unwrap());
        let text = std::fs::read_to_string(&log).unwrap();
        let last = text.lines().last().unwrap_or("");
        assert!(
            last.contains(r#""sub_type":"stop""#),
            "{}: {last}",
            log.display()
        );
        assert!(!text.contains("ALICE"), "the platform id reached the log");
        // Back again: the same code, the same token, nothing run again.
        let (again, s) = arrive(addr, "test-tiny", "ALICE").await;
        assert_eq!(again, token);
        assert_eq!(
            (s["phase"].clone(), s["code"].clone()),
            (json!("done"), json!("TINY-COMPLETED")),
            "{s}"
        );
        assert_eq!(overview(addr).await["teams"], 1);
        // The platform id is in the pseudonym file only.
        let mapping =
            std::fs::read_to_string(dir.path().join("studies/test-tiny/pseudonyms.jsonl")).unwrap();
        assert!(mapping.contains("ALICE"), "{mapping}");
        srv.abort();
    }
}

/// The outcomes before a team: failed quiz, ineligible, declined consent,
/// and no team formed in time (with no AI fill); bad calls name the field.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn each_early_outcome_has_its_own_code_and_bad_calls_name_the_field() {
    for db in backends().await {
        let dir = tempfile::tempdir().unwrap();
        let study = tiny(|c| {
            c.practice = None;
            c.ai_fill = false;
            c.lobby_timeout_s = 1;
        });
        let srv = server(dir.path(), db.clone(), study).await;
        let addr = srv.addr;
        let done = async |token: &str| {
            let s = state(addr, "test-tiny", token).await;
            (
                s["outcome"].as_str().unwrap_or("").to_string(),
                s["code"].as_str().unwrap_or("").to_string(),
            )
        };
        // Ineligible at screening.
        let (t, _) = arrive(addr, "test-tiny", "YOUNG").await;
        step(addr, "test-tiny", &t, "screening", json!({ "adult": "no" })).await;
        assert_eq!(
            done(&t).await,
            ("ineligible".into(), "TINY-INELIGIBLE".into())
        );
        // Two wrong quiz answers.
        let (t, _) = arrive(addr, "test-tiny", "GUESS").await;
        for phase in ["screening", "consent", "check", "instructions"] {
            assert_eq!(
                step(addr, "test-tiny", &t, phase, passing(phase)).await.0,
                200
            );
        }
        for _ in 0..2 {
            step(
                addr,
                "test-tiny",
                &t,
                "quiz",
                json!({ "medic": "The transporter" }),
            )
            .await;
        }
        assert_eq!(done(&t).await, ("failed_quiz".into(), "TINY-QUIZ".into()));
        // Alone in the lobby past its timeout, with no AI fill.
        let t = to_lobby(addr, "test-tiny", "ALONE").await;
        until_within(20, "the lobby times out", async || {
            done(&t).await.0 == "no_team"
        })
        .await;
        assert_eq!(done(&t).await.1, "TINY-NOTEAM");
        // Bad calls: 409 in the wrong phase, 400 naming the field, 404 unknown.
        let (t, _) = arrive(addr, "test-tiny", "ODD").await;
        let (status, v) = step(addr, "test-tiny", &t, "consent", json!({ "agree": true })).await;
        assert_eq!(status, 409, "{v}");
        assert_eq!(v["phase"], "screening", "{v}");
        let (status, v) = step(
            addr,
            "test-tiny",
            &t,
            "screening",
            json!({ "adult": "perhaps" }),
        )
        .await;
        assert_eq!(status, 400, "{v}");
        assert!(v.to_string().contains("answers.adult"), "{v}");
        let (status, v) = step(
            addr,
            "test-tiny",
            &t,
            "screening",
            json!({ "adult": "yes", "age": 30 }),
        )
        .await;
        assert_eq!(status, 400, "{v}");
        assert!(v.to_string().contains("answers.age"), "{v}");
        let (status, v) = post(addr, "/api/study/test-tiny/arrive", json!({ "pid": "a b" })).await;
        assert_eq!(status, 400, "{v}");
        assert!(v.to_string().contains("pid"), "{v}");
        let (status, _) = post(addr, "/api/study/test-tiny/arrive", json!("not an object")).await;
        assert_eq!(status, 400);
        let (status, _) = post(addr, "/api/study/nope/arrive", json!({ "pid": "X" })).await;
        assert_eq!(status, 404);
        let (status, _) = call(
            addr,
            "GET",
            "/api/study/test-tiny/state?token=unknown",
            None,
        )
        .await;
        assert_eq!(status, 404);
        // The server still serves: the overview counts every outcome once.
        let o = overview(addr).await;
        assert_eq!(
            o["outcomes"],
            json!({ "failed_quiz": 1, "ineligible": 1, "no_team": 1 }),
            "{o}"
        );
        assert_eq!(o["arrived"], 4, "{o}");
        srv.abort();
    }
}

/// A team plays its order's missions one after another, each session runs
/// the advisor of the team's condition, and the survey follows the last.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_team_plays_its_missions_in_order_with_its_conditions_advisor() {
    let dir = tempfile::tempdir().unwrap();
    let study = tiny(|c| {
        c.people = 1;
        c.join_timeout_s = 1;
        c.practice = None;
        c.missions = vec![vec!["saturn-a".into(), "saturn-b".into()]];
    });
    let srv = server(dir.path(), None, study).await;
    let addr = srv.addr;
    let a = to_lobby(addr, "test-tiny", "ANN").await;
    let b = to_lobby(addr, "test-tiny", "BEN").await;
    // Seen while playing: (participant, mission index, mission) and each
    // live session's (condition, advisor).
    let mut played = BTreeSet::new();
    let mut advisors = BTreeSet::new();
    until_within(90, "both reach the survey", async || {
        let mut surveys = 0;
        for (who, t) in [("ANN", &a), ("BEN", &b)] {
            let s = state(addr, "test-tiny", t).await;
            match s["phase"].as_str() {
                Some("mission") => {
                    played.insert((who, s["index"].as_u64().unwrap(), s["mission"].to_string()));
                }
                Some("survey") => surveys += 1,
                _ => {}
            }
        }
        let (_, list) = call(addr, "GET", "/api/admin/sessions", None).await;
        for s in list.as_array().unwrap() {
            let condition = s["study"]["condition"].as_str().unwrap_or("").to_string();
            advisors.insert((condition, s["advisor"].as_str().unwrap_or("").to_string()));
        }
        surveys == 2
    })
    .await;
    for who in ["ANN", "BEN"] {
        let seen: Vec<(u64, &str)> = played
            .iter()
            .filter(|p| p.0 == who)
            .map(|p| (p.1, p.2.as_str()))
            .collect();
        assert_eq!(
            seen,
            [(0, "\"saturn-a\""), (1, "\"saturn-b\"")],
            "{who}: {played:?}"
        );
    }
    let want: BTreeSet<(String, String)> = [("advisor", "rules"), ("none", "off")]
        .iter()
        .map(|(c, a)| (c.to_string(), a.to_string()))
        .collect();
    assert_eq!(advisors, want);
    // Four sessions in the manifest: two missions for each participant.
    let (_, m) = call(addr, "GET", "/api/admin/studies/test-tiny/manifest", None).await;
    assert_eq!(m["sessions"].as_array().unwrap().len(), 4, "{m}");
    srv.abort();
}

/// A stand-in teammate model: uniform logits, so its seats act at random
/// (enough to tell its seats from the planning agents' in the log).
#[derive(Debug)]
struct Uniform;

impl usar_core::agents::learned::Policy for Uniform {
    fn grid(&self) -> (usize, usize) {
        (17, 28)
    }
    fn logits(&self, _obs: &[f32]) -> Result<[f32; 10], String> {
        Ok([0.0; 10])
    }
}

/// A condition with `teammates = "learned"` plays the learned teammate's
/// environment with the model in every seat no person holds, and a study
/// that cannot is refused when the server starts, naming the field.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_learned_condition_plays_the_models_environment_with_learned_seats() {
    use usar_core::grid::GridConfig;
    use usar_core::log::{Data, parse_log};
    use usar_core::protocol::Teammates;
    let trained = GridConfig {
        mission: "saturn-a".into(),
        region: "top-left".into(),
        mission_steps: Some(40),
        planning: false,
        ..GridConfig::default()
    };
    let teammate = || usar_server::LearnedTeammate {
        name: "uniform".into(),
        policy: std::sync::Arc::new(Uniform),
        grid: trained.clone(),
    };
    let learned = |c: &mut StudyConfig| {
        c.people = 1;
        c.join_timeout_s = 1;
        c.practice = None;
        c.missions = vec![vec!["saturn-a".into()]];
        c.mission_steps = None;
        c.conditions.truncate(1);
        c.conditions[0].teammates = Teammates::Learned;
    };
    let dir = tempfile::tempdir().unwrap();
    let start_with = async |study: StudyConfig, t: Option<usar_server::LearnedTeammate>| {
        let mut config = Config::new(SocketAddr::from(([127, 0, 0, 1], 0)), dir.path().into());
        config.admin_token = Some(TOKEN.into());
        config.studies = vec![study];
        config.teammate = t;
        config.linger = Duration::from_secs(30);
        start(config).await
    };
    // Refused: no learned teammate; a mission the model does not play; a
    // length the model's sessions would not honour.
    let refused = [
        (tiny(learned), None, "the server has none"),
        (
            tiny(|c| {
                learned(c);
                c.missions = vec![vec!["saturn-b".into()]];
            }),
            Some(teammate()),
            "every mission must be saturn-a, not saturn-b",
        ),
        (
            tiny(|c| {
                learned(c);
                c.mission_steps = Some(60);
            }),
            Some(teammate()),
            "leave mission_steps out",
        ),
    ];
    for (study, t, want) in refused {
        let Err(e) = start_with(study, t).await else {
            panic!("a study the server cannot run started ({want})");
        };
        let e = format!("{e:#}");
        assert!(
            e.contains("conditions[0].teammates") && e.contains(want),
            "{e}"
        );
    }
    let srv = start_with(tiny(learned), Some(teammate())).await.unwrap();
    let addr = srv.addr;
    let a = to_lobby(addr, "test-tiny", "ANN").await;
    until_within(60, "the survey", async || {
        state(addr, "test-tiny", &a).await["phase"] == "survey"
    })
    .await;
    let o = overview(addr).await;
    assert_eq!(o["conditions"][0]["teammates"], "learned", "{o}");
    let (_, m) = call(addr, "GET", "/api/admin/studies/test-tiny/manifest", None).await;
    let id = m["sessions"][0].as_str().unwrap().to_string();
    let log = parse_log(&std::fs::read_to_string(srv.log_path(&id)).unwrap()).unwrap();
    let Some(Data::TrialStart(start)) = log.first().map(|m| &m.data) else {
        panic!("no trial start");
    };
    assert_eq!(start.config.region, "top-left");
    let ids: Vec<&str> = start
        .players
        .iter()
        .map(|p| p.participant_id.as_str())
        .collect();
    assert_eq!(
        ids[1..],
        ["learned-engineer-1", "learned-transporter-2"],
        "{ids:?}"
    );
    srv.abort();
}
