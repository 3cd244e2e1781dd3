//! `usar advisor data|eval` and `usar generate --advisor`, on short Saturn
//! missions played by the planning agents.

use ndarray::{Array1, Array2};
use ndarray_npy::NpzReader;
use std::process::{Command, Output};

fn usar(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_usar"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap()
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "usar failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout.clone()).unwrap()
}

#[test]
fn data_holds_the_gate_inputs_and_the_measured_gains() {
    let dir = tempfile::tempdir().unwrap();
    let npz = dir.path().join("gate.npz");
    let out = usar(&[
        "advisor",
        "data",
        "--missions",
        "saturn-a",
        "--episodes",
        "1",
        "--continuations",
        "2",
        "--mission-steps",
        "1600",
        "--seed",
        "3",
        "--out",
        npz.to_str().unwrap(),
    ]);
    ok(&out);
    let manifest: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("gate.manifest.json")).unwrap(),
    )
    .unwrap();
    let mut r = NpzReader::new(std::fs::File::open(&npz).unwrap()).unwrap();
    let x: Array2<f32> = r.by_name("x").unwrap();
    let gain: Array1<f32> = r.by_name("gain").unwrap();
    let seeds: Array2<f32> = r.by_name("gain_seeds").unwrap();
    let kind: Array1<i32> = r.by_name("kind").unwrap();
    let n = x.nrows();
    assert!(n > 0);
    assert_eq!(manifest["samples"], n);
    assert_eq!(
        x.ncols(),
        manifest["gate_inputs"].as_u64().unwrap() as usize
    );
    assert_eq!(x.ncols(), manifest["input_names"].as_array().unwrap().len());
    assert_eq!((gain.len(), seeds.dim()), (n, (n, 2)));
    for i in 0..n {
        // The gain is the mean over continuations; the kind and the role
        // are one-hot after the 18 features.
        let mean = (seeds[[i, 0]] + seeds[[i, 1]]) / 2.0;
        assert!((gain[i] - mean).abs() < 1e-4);
        let kinds: f32 = (18..27).map(|c| x[[i, c]]).sum();
        let roles: f32 = (27..30).map(|c| x[[i, c]]).sum();
        assert_eq!((kinds, roles), (1.0, 1.0));
        assert_eq!(x[[i, 18 + kind[i] as usize]], 1.0);
    }
}

#[test]
fn eval_compares_conditions_on_the_same_seeds_and_repeats_exactly() {
    let args = [
        "advisor",
        "eval",
        "--missions",
        "saturn-b",
        "--episodes",
        "2",
        "--conditions",
        "off,rules,on",
        "--mission-steps",
        "800",
        "--seed",
        "20000",
        "--json",
    ];
    let first = ok(&usar(&args));
    assert_eq!(first, ok(&usar(&args)), "the evaluation is not repeatable");
    let rows: Vec<serde_json::Value> = first
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(rows.len(), 3);
    assert_eq!(rows[0]["condition"], "off");
    assert!(rows[0]["m1_vs_off"].is_null());
    assert_eq!(rows[0]["delivered_per_mission"]["mean"], 0.0);
    assert_eq!(rows[1]["condition"], "rules");
    assert!(rows[1]["m1_vs_off"]["mean"].is_number());
    // The shipped gate decides: it holds back at least some of what the
    // rules propose.
    assert_eq!(rows[2]["condition"], "on");
    assert!(rows[2]["m1_vs_off"]["mean"].is_number());
    assert!(rows[2]["m1_vs_rules"]["mean"].is_number());
    assert!(rows[1]["m1_vs_rules"].is_null());
    assert!(
        rows[2]["withheld_per_mission"]["mean"].as_f64().unwrap() > 0.0,
        "{}",
        rows[2]
    );
}

#[test]
fn without_a_seed_the_run_draws_one_prints_it_and_records_it() {
    let args = [
        "advisor",
        "eval",
        "--missions",
        "saturn-a",
        "--episodes",
        "1",
        "--conditions",
        "off",
        "--mission-steps",
        "200",
        "--json",
    ];
    let run = |extra: &[&str]| {
        let out = usar(&[&args[..], extra].concat());
        let row: serde_json::Value = serde_json::from_str(ok(&out).trim()).unwrap();
        (row, String::from_utf8_lossy(&out.stderr).into_owned())
    };
    let (first, err) = run(&[]);
    let seed = first["seed"].as_u64().unwrap();
    assert!(
        err.contains(&format!("seed {seed} (drawn from the system's entropy")),
        "{err}"
    );
    let (second, _) = run(&[]);
    assert_ne!(second["seed"], first["seed"], "two runs drew the same seed");
    // The printed seed repeats the run.
    let (again, err) = run(&["--seed", &seed.to_string()]);
    assert_eq!(again, first);
    assert!(!err.contains("entropy"), "{err}");
    let out = usar(&[&args[..], &["--seed", "soon"]].concat());
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("neither a seed"), "{err}");
}

#[test]
fn an_unknown_condition_is_refused_by_name() {
    let out = usar(&["advisor", "eval", "--conditions", "off,maybe"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("advisor must be on, off or rules"), "{err}");
}

#[test]
fn advised_generated_sessions_log_the_advisor_and_replay_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("config.json");
    std::fs::write(&config, r#"{"mission": "saturn-a", "mission_steps": 1600}"#).unwrap();
    let logs = dir.path().join("logs");
    ok(&usar(&[
        "generate",
        "--config",
        config.to_str().unwrap(),
        "--episodes",
        "1",
        "--seed",
        "3",
        "--advisor",
        "rules",
        "--out",
        logs.to_str().unwrap(),
    ]));
    let log = logs.join("episode-00000.jsonl");
    let text = std::fs::read_to_string(&log).unwrap();
    let advised = text
        .lines()
        .filter(|l| l.contains("\"Intervention:Chat\"") || l.contains("\"Intervention:Withheld\""))
        .count();
    assert!(advised > 0, "the advisor said nothing in 400 s of Saturn A");
    ok(&usar(&["replay", log.to_str().unwrap()]));
}
