//! `usar replay LOG` on logs written by the recorder.

use std::io::Write;
use std::process::{Command, Output};
use usar_core::grid::{Action, AgentInput, GridConfig, GridSim, MarkerCommand, MarkerKind};
use usar_core::log::{Data, Message, PlayerSpec, Recorder, StopReason, hash_hex, to_log};
use usar_core::seed::mix64;

/// A deterministic pseudo-random input (no generator needed).
fn input(seed: u64, step: u32, agent: usize) -> AgentInput {
    let h = mix64(seed ^ mix64(u64::from(step) * 3 + agent as u64));
    let action = Action::BASIC[(h % Action::BASIC.len() as u64) as usize];
    let marker = (h >> 32).is_multiple_of(50);
    AgentInput {
        action,
        marker: marker.then_some(MarkerCommand::Place(MarkerKind::Sos)),
    }
}

/// A completed short trial on Saturn A (planning included) and its final simulator.
fn episode(seed: u64) -> (Vec<Message>, GridSim) {
    let config = GridConfig {
        mission_steps: Some(240),
        ..GridConfig::default()
    };
    let mut sim = GridSim::new(config, seed).unwrap();
    let players = PlayerSpec::ai_team(sim.config());
    let t0 = 1_700_000_000_000;
    let (mut rec, start) = Recorder::new("cli-test", "test", &sim, players, t0).unwrap();
    let mut log = vec![start];
    while !sim.done() {
        let step = sim.step_count();
        let inputs = [0, 1, 2].map(|i| input(seed, step, i));
        sim.step(&inputs);
        let t = t0 + i64::from(sim.step_count()) * 250;
        log.extend(rec.step(&sim, &inputs, t).unwrap());
    }
    let t = t0 + i64::from(sim.step_count()) * 250;
    log.push(rec.stop(&sim, StopReason::Completed, t).unwrap());
    (log, sim)
}

fn write(text: &str) -> tempfile::NamedTempFile {
    let mut f = tempfile::Builder::new()
        .suffix(".jsonl")
        .tempfile()
        .unwrap();
    f.write_all(text.as_bytes()).unwrap();
    f.flush().unwrap();
    f
}

fn usar_replay(path: &std::path::Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_usar"))
        .arg("replay")
        .arg(path)
        .output()
        .unwrap()
}

#[test]
fn a_good_log_replays_with_a_json_summary() {
    let (log, sim) = episode(21);
    let f = write(&to_log(&log));
    let out = usar_replay(f.path());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert_eq!(stdout.lines().count(), 1, "{stdout}");
    let expected = format!(
        r#"{{"steps":{},"score":{},"state_hash":"{}","ok":true}}"#,
        sim.step_count(),
        sim.score(),
        hash_hex(sim.state_hash())
    );
    assert_eq!(stdout.trim_end(), expected);
    assert_eq!(sim.step_count(), 480 + 240);
}

#[test]
fn a_tampered_log_fails_naming_the_step() {
    let (mut log, _) = episode(22);
    let (k, step) = log
        .iter()
        .enumerate()
        .find_map(|(k, m)| match &m.data {
            Data::State(s) if s.step > 500 && s.inputs[1].action == Action::TurnLeft => {
                Some((k, s.step))
            }
            _ => None,
        })
        .unwrap();
    let Data::State(s) = &mut log[k].data else {
        unreachable!()
    };
    s.inputs[1].action = Action::TurnRight;
    let f = write(&to_log(&log));
    let out = usar_replay(f.path());
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stdout.is_empty());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains(&f.path().display().to_string()), "{stderr}");
    assert!(
        stderr.contains(&format!("line {}: step {step}: divergence", k + 1)),
        "{stderr}"
    );
    assert!(stderr.contains("agent 1 (engineer) yaw"), "{stderr}");
}

#[test]
fn a_malformed_log_fails_naming_the_line() {
    let (log, _) = episode(23);
    let text = to_log(&log);
    let mut lines: Vec<&str> = text.lines().collect();
    let half = &lines[6][..lines[6].len() / 2];
    lines[6] = half;
    let f = write(&lines.join("\n"));
    let out = usar_replay(f.path());
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains(&f.path().display().to_string()), "{stderr}");
    assert!(stderr.contains("line 7: invalid JSON"), "{stderr}");

    // Cut at a line boundary: reads, but has no stop.
    let f = write(&text.lines().take(100).collect::<Vec<_>>().join("\n"));
    let out = usar_replay(f.path());
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("truncated"), "{stderr}");
}

#[test]
fn a_missing_file_fails_naming_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("no-such-log.jsonl");
    let out = usar_replay(&path);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains(&path.display().to_string()), "{stderr}");
}

/// The committed fixture model of `usar-forecast` (untrained, but a real
/// ONNX graph of the shipped models' contract), so these tests do not hang
/// on training.
const FIXTURE_MODEL: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/forecast/tests/fixtures/fixture.onnx"
);

fn usar_replay_forecast(log: &std::path::Path, model: &str, json: bool) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_usar"));
    cmd.arg("replay")
        .arg("--forecast")
        .arg("--model")
        .arg(model);
    if json {
        cmd.arg("--json");
    }
    cmd.arg(log).output().unwrap()
}

#[test]
fn replay_forecast_prints_the_model_after_every_window() {
    use usar_core::features::{WINDOW_STEPS, from_log};
    let (log, sim) = episode(5);
    let f = write(&to_log(&log));
    let out = usar_replay_forecast(f.path(), FIXTURE_MODEL, true);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let curve: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(curve["final_score"], sim.score());
    let points = curve["points"].as_array().unwrap();
    // 240 mission steps: six 10 s windows.
    assert_eq!(points.len(), 240 / WINDOW_STEPS as usize);

    // Each point is the model run on the rows the session had by then.
    let model = usar_forecast::Forecaster::from_path(std::path::Path::new(FIXTURE_MODEL)).unwrap();
    let windows = from_log(&log).unwrap().windows();
    for (w, p) in points.iter().enumerate() {
        let expected = *model.forecast(&windows[..=w]).unwrap().last().unwrap();
        let got = p["forecast"].as_f64().unwrap() as f32;
        assert!(
            (got - expected).abs() < 1e-4,
            "window {w}: {got} vs {expected}"
        );
        let (low, high) = (p["low"].as_f64().unwrap(), p["high"].as_f64().unwrap());
        assert!((high - low - 2.0 * f64::from(model.band(w))).abs() < 1e-3);
        assert_eq!(p["time_s"], 10.0 * (w + 1) as f64);
        assert_eq!(
            p["actual"],
            sim.score(),
            "a long model forecasts the final score"
        );
    }
    let rmse = (points
        .iter()
        .map(|p| (p["forecast"].as_f64().unwrap() - f64::from(sim.score())).powi(2))
        .sum::<f64>()
        / points.len() as f64)
        .sqrt();
    assert!((curve["rmse"].as_f64().unwrap() - rmse).abs() < 1e-2);

    // Without --json: the replay summary, then the table and its summary line.
    let out = usar_replay_forecast(f.path(), FIXTURE_MODEL, false);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.starts_with(r#"{"steps":"#), "{text}");
    assert!(text.contains("forecast of the final score"), "{text}");
    assert!(text.contains("RMSE"), "{text}");
}

#[test]
fn replay_forecast_with_a_missing_or_broken_model_fails_cleanly() {
    let (log, _) = episode(6);
    let f = write(&to_log(&log));
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("none.onnx");
    let out = usar_replay_forecast(f.path(), missing.to_str().unwrap(), true);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("none.onnx"), "{stderr}");

    let broken = dir.path().join("broken.onnx");
    std::fs::write(&broken, b"not a model").unwrap();
    std::fs::copy(
        std::path::Path::new(FIXTURE_MODEL).with_extension("json"),
        broken.with_extension("json"),
    )
    .unwrap();
    let out = usar_replay_forecast(f.path(), broken.to_str().unwrap(), true);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("model"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// `docs/session-log.schema.json` and the examples of `docs/session-log.md`
/// follow the code. (No JSON Schema validator runs here: the `jsonschema`
/// crate brings about a hundred crates into the build. Validating recorded
/// lines against the schema is described in the docs.)
#[test]
fn the_schema_and_the_docs_match_the_code() {
    use usar_core::grid::MarkerKind;
    use usar_core::log::{EventDetail, Topic};
    use usar_core::role::Role;
    let root = env!("CARGO_MANIFEST_DIR");
    let read = |p: &str| std::fs::read_to_string(format!("{root}/{p}")).unwrap();
    let schema: serde_json::Value =
        serde_json::from_str(&read("docs/session-log.schema.json")).unwrap();
    assert_eq!(
        schema["$schema"],
        "https://json-schema.org/draft/2020-12/schema"
    );

    // One branch per topic and event kind, with the code's message_type.
    let konst = |b: &serde_json::Value, part: &str, field: &str| {
        b["properties"][part]["properties"][field]["const"]
            .as_str()
            .unwrap()
            .to_string()
    };
    let mut branches: Vec<(String, String)> = schema["oneOf"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| {
            (
                konst(b, "header", "message_type"),
                konst(b, "msg", "sub_type"),
            )
        })
        .collect();
    let mut topics: Vec<(String, String)> = Topic::ALL
        .iter()
        .filter_map(|t| t.sub_type().map(|s| (t.message_type(), s)))
        .chain(EventDetail::SUB_TYPES.iter().map(|s| ("event", *s)))
        .map(|(m, s)| (m.to_string(), s.to_string()))
        .collect();
    branches.sort();
    topics.sort();
    assert_eq!(branches, topics);

    // Enumerations.
    let names = |v: Vec<serde_json::Value>| serde_json::Value::Array(v);
    let ser = |x: serde_json::Result<serde_json::Value>| x.unwrap();
    let defs = &schema["$defs"];
    assert_eq!(
        defs["action"]["enum"],
        names(
            Action::ALL
                .iter()
                .map(|a| ser(serde_json::to_value(a)))
                .collect()
        )
    );
    assert_eq!(
        defs["marker_kind"]["enum"],
        names(
            MarkerKind::ALL
                .iter()
                .map(|k| ser(serde_json::to_value(k)))
                .collect()
        )
    );
    assert_eq!(
        defs["role"]["enum"],
        names(
            Role::ALL
                .iter()
                .map(|r| ser(serde_json::to_value(r)))
                .collect()
        )
    );
    assert_eq!(
        defs["testbed_role"]["enum"],
        names(Role::ALL.iter().map(|r| r.testbed_name().into()).collect())
    );

    // Every example line of the docs reads, and every topic has one.
    let doc = read("docs/session-log.md");
    let examples: Vec<Message> = doc
        .lines()
        .filter(|l| l.starts_with(r#"{"header":{"#))
        .map(|l| Message::from_line(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    for (_, sub) in &topics {
        assert!(
            examples.iter().any(|m| &m.msg.sub_type == sub),
            "docs/session-log.md has no example of {sub}"
        );
    }
}
