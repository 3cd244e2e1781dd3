//! `usar serve` as a process: killed mid-mission with SIGKILL, its log
//! holds every tick it finished, and on restart the session is closed as
//! interrupted and replays with `usar replay`.

use crate::common::serve;
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering::Relaxed};
use std::time::Duration;
use usar_core::grid::{Action, AgentInput};
use usar_core::log::{Data, Replayer, StopReason, parse_log};
use usar_core::protocol::{ClientMsg, TeamOptions};
use usar_core::role::Role;
use usar_server::client::{Client, Follower};

#[test]
fn a_killed_server_leaves_a_log_that_replays_and_closes_it_on_restart() {
    let dir = tempfile::tempdir().unwrap();
    let (mut child, addr, _) = serve(dir.path(), &[]);
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let options = TeamOptions {
            mission: Some("saturn-b".into()),
            seed: Some(5),
            speed: Some(10),
            planning: Some(false),
            mission_steps: Some(3000),
            ..TeamOptions::default()
        };
        let step = Arc::new(AtomicU32::new(0));
        for role in Role::ALL {
            let mut c = Client::connect(addr).await.unwrap();
            c.hello("KILL", Some(role), role.name(), None, Some(options.clone()))
                .await
                .unwrap();
            let step = step.clone();
            // Each person walks, answering every frame with an input.
            tokio::spawn(async move {
                let mut f = Follower::default();
                while let Ok(Some(m)) = c.recv().await {
                    if f.take(&m).unwrap_or(false) {
                        let tick = f.frame.as_ref().unwrap().step;
                        step.fetch_max(tick, Relaxed);
                        let input = AgentInput {
                            action: Action::Forward1,
                            marker: None,
                        };
                        let _ = c.send(&ClientMsg::Input { tick, input }).await;
                    }
                }
            });
        }
        while step.load(Relaxed) < 60 {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    });
    // SIGKILL: no chance to write anything more.
    child.kill().unwrap();
    child.wait().unwrap();
    let logs: Vec<_> = std::fs::read_dir(dir.path().join("sessions"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(logs.len(), 1);
    let text = std::fs::read_to_string(&logs[0]).unwrap();
    let whole = &text[..text.rfind('\n').unwrap() + 1];
    let lines = parse_log(whole).unwrap();
    let mut r = Replayer::new(&lines[0]).unwrap();
    for m in &lines[1..] {
        r.push(m).unwrap();
    }
    assert!(!r.stopped());
    let steps = r.step();
    assert!(steps >= 50, "{steps} steps before the kill");

    // On restart the log is closed as interrupted, and replays.
    let (mut child, _, printed) = serve(dir.path(), &[]);
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        printed.iter().any(|l| l.contains("interrupted")),
        "{printed:?}"
    );
    let closed = parse_log(&std::fs::read_to_string(&logs[0]).unwrap()).unwrap();
    match &closed.last().unwrap().data {
        Data::TrialStop(t) => {
            assert_eq!(t.reason, StopReason::Interrupted);
            assert!(t.step >= steps);
        }
        other => panic!("the log ends with {other:?}"),
    }
    let out = Command::new(env!("CARGO_BIN_EXE_usar"))
        .arg("replay")
        .arg(&logs[0])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `--advisor` names a condition (on, the default, rules or off), and the
/// models it needs are loaded before the server starts: a value naming no
/// condition, or a gate that is not there, is refused, saying why.
#[test]
fn serve_refuses_an_advisor_it_cannot_run() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no-such-gate.onnx");
    let cases: [(&[&str], &str); 2] = [
        (&["--advisor", "maybe"], "advisor must be on, off or rules"),
        (
            &[
                "--advisor",
                "on",
                "--advisor-model",
                missing.to_str().unwrap(),
            ],
            "no-such-gate.onnx",
        ),
    ];
    for (args, why) in cases {
        let out = Command::new(env!("CARGO_BIN_EXE_usar"))
            .args(["serve", "--addr", "127.0.0.1:0", "--data"])
            .arg(dir.path())
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} started");
        assert!(err.contains(why), "{args:?}: {err}");
    }
}
