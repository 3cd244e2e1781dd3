//! The shipped learned teammate (`static/models/teammate-grid-top-left`)
//! beside people on the server, and `usar teammates eval`.

use std::net::SocketAddr;
use std::path::Path;
use std::process::Command;
use std::sync::Arc;
use std::time::Duration;
use usar_core::log::{Data, parse_log, replay};
use usar_core::protocol::{ClientMsg, ErrorCode, ServerMsg, TeamOptions, Teammates};
use usar_core::role::Role;
use usar_forecast::PolicyModel;
use usar_server::client::{Client, Follower};
use usar_server::{Config, LearnedTeammate, start};

const MODEL: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/static/models/teammate-grid-top-left.onnx"
);

fn teammate() -> LearnedTeammate {
    let model = PolicyModel::from_path(Path::new(MODEL)).unwrap();
    LearnedTeammate {
        name: model.card().name.clone(),
        grid: model.grid_config().clone(),
        policy: Arc::new(model),
    }
}

fn learned(speed: u32) -> TeamOptions {
    TeamOptions {
        seed: Some(21),
        speed: Some(speed),
        teammates: Some(Teammates::Learned),
        ..TeamOptions::default()
    }
}

async fn hello(addr: SocketAddr, team: &str, o: TeamOptions) -> (Client, ServerMsg) {
    let mut c = Client::connect(addr).await.unwrap();
    c.hello(team, Some(Role::Medic), "ada", None, Some(o))
        .await
        .unwrap();
    let first = c
        .until(|m| {
            matches!(m, ServerMsg::Welcome { .. } | ServerMsg::Error { .. }).then(|| m.clone())
        })
        .await
        .unwrap();
    (c, first)
}

/// A person plays the medic; the learned teammate plays the engineer and
/// the transporter in the environment it was trained in (the page is told
/// the region and rules), and the log replays to the score the person was
/// told.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_person_plays_beside_two_learned_teammates_on_the_server() {
    let dir = tempfile::tempdir().unwrap();
    let t = teammate();
    let trained = t.grid.clone();
    let mut config = Config::new(SocketAddr::from(([127, 0, 0, 1], 0)), dir.path().into());
    config.teammate = Some(t);
    let srv = start(config).await.unwrap();
    let (mut c, welcome) = hello(srv.addr, "LEARN", learned(40)).await;
    let ServerMsg::Welcome {
        config: Some(told), ..
    } = welcome
    else {
        panic!("refused: {welcome:?}");
    };
    assert_eq!(*told, trained);
    assert_eq!(told.region, "top-left");
    c.send(&ClientMsg::Start).await.unwrap();
    let mut f = Follower::default();
    let score = loop {
        let m = c
            .recv_within(Duration::from_secs(30))
            .await
            .unwrap()
            .expect("the server closed before the end");
        f.take(&m).unwrap();
        if let ServerMsg::Ended { score, .. } = m {
            break score;
        }
    };
    let id = srv.sessions()[0].session.clone();
    let log = parse_log(&std::fs::read_to_string(srv.log_path(&id)).unwrap()).unwrap();
    let Some(Data::TrialStart(start)) = log.first().map(|m| &m.data) else {
        panic!("no trial start");
    };
    let ids: Vec<&str> = start
        .players
        .iter()
        .map(|p| p.participant_id.as_str())
        .collect();
    assert_eq!(ids[1..], ["learned-engineer-1", "learned-transporter-2"]);
    // The model's seats acted (their inputs are in the log).
    let acted = log
        .iter()
        .filter_map(|m| match &m.data {
            Data::State(s) => Some(s),
            _ => None,
        })
        .flat_map(|s| &s.inputs[1..])
        .filter(|i| i.action != usar_core::grid::Action::Still)
        .count();
    assert!(acted > 50, "{acted} actions other than still");
    let r = replay(&log).unwrap();
    assert_eq!(r.score, score);
    srv.abort();
}

/// A team that names a mission with learned teammates, or asks a server
/// without one, is refused in words; the server goes on serving.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn learned_teammates_are_refused_where_they_cannot_play() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = Config::new(SocketAddr::from(([127, 0, 0, 1], 0)), dir.path().into());
    config.teammate = Some(teammate());
    let srv = start(config).await.unwrap();
    let o = TeamOptions {
        mission: Some("saturn-b".into()),
        ..learned(1)
    };
    let (_c, m) = hello(srv.addr, "NAMED", o).await;
    let ServerMsg::Error { code, message } = m else {
        panic!("accepted: {m:?}");
    };
    assert_eq!(code, ErrorCode::BadMessage);
    assert!(message.starts_with("mission:"), "{message}");
    assert!(message.contains("top-left"), "{message}");
    // The planning agents still play for anyone else.
    let (_d, m) = hello(srv.addr, "OTHER", TeamOptions::default()).await;
    assert!(matches!(m, ServerMsg::Welcome { .. }), "{m:?}");
    srv.abort();

    let bare = Config::new(SocketAddr::from(([127, 0, 0, 1], 0)), dir.path().into());
    let srv = start(bare).await.unwrap();
    let (_c, m) = hello(srv.addr, "NONE", learned(1)).await;
    let ServerMsg::Error { message, .. } = m else {
        panic!("accepted: {m:?}");
    };
    assert!(message.contains("no learned teammate"), "{message}");
    srv.abort();
}

/// `usar teammates eval` plays every team over the same missions and says
/// so in its JSON summary.
#[test]
fn teammates_eval_reports_each_team_over_the_same_missions() {
    let out = Command::new(env!("CARGO_BIN_EXE_usar"))
        .args([
            "teammates",
            "eval",
            "--missions",
            "3",
            "--seed",
            "5",
            "--json",
        ])
        .args(["--model", MODEL])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(s["seed"], 5);
    assert_eq!(s["config"]["region"], "top-left");
    let teams: Vec<&str> = s["teams"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["team"].as_str().unwrap())
        .collect();
    assert_eq!(teams, ["learned", "one_learned", "planners", "random"]);
    for t in s["teams"].as_array().unwrap() {
        assert_eq!(t["scores"].as_array().unwrap().len(), 3, "{t}");
        assert_eq!(t["m1"]["n"], 3);
    }
    // The planning agents score on these missions (the comparison means something).
    assert!(s["teams"][2]["m1"]["mean"].as_f64().unwrap() > 0.0, "{s}");
    // A model that is not there is refused by name.
    let out = Command::new(env!("CARGO_BIN_EXE_usar"))
        .args(["teammates", "eval", "--missions", "1", "--seed", "5"])
        .args(["--model", "no/such/model.onnx"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("no/such/model.onnx"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
