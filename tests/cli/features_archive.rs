//! `usar features ARCHIVE.tar.gz`: a study archive as the experimenter
//! console builds it (manifest.json + sessions/ID.jsonl, docs/admin.md) gives
//! the features of its logs, with the manifest's condition and outcomes.

use flate2::Compression;
use flate2::write::GzEncoder;
use ndarray::{Array1, Array2};
use ndarray_npy::NpzReader;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use usar_core::grid::{Action, AgentInput, GridConfig, GridSim};
use usar_core::log::{PlayerSpec, Recorder, StopReason, to_log};
use usar_core::seed::mix64;

/// A completed short trial's log (deterministic pseudo-random inputs).
fn log_text(seed: u64) -> String {
    let config = GridConfig {
        mission_steps: Some(160),
        ..GridConfig::default()
    };
    let mut sim = GridSim::new(config, seed).unwrap();
    let players = PlayerSpec::ai_team(sim.config());
    let t0 = 1_700_000_000_000;
    let (mut rec, start) = Recorder::new("archive-test", "test", &sim, players, t0).unwrap();
    let mut log = vec![start];
    while !sim.done() {
        let step = sim.step_count();
        let inputs = [0u64, 1, 2].map(|i| {
            let h = mix64(seed ^ mix64(u64::from(step) * 3 + i));
            AgentInput::from(Action::BASIC[(h % Action::BASIC.len() as u64) as usize])
        });
        sim.step(&inputs);
        log.extend(
            rec.step(&sim, &inputs, t0 + i64::from(sim.step_count()) * 250)
                .unwrap(),
        );
    }
    let t = t0 + i64::from(sim.step_count()) * 250;
    log.push(rec.stop(&sim, StopReason::Completed, t).unwrap());
    to_log(&log)
}

/// A `.tar.gz` of `members` (name, bytes), in that order, as the server's
/// `build_archive` writes it.
fn tar_gz(path: &Path, members: &[(&str, Vec<u8>)]) {
    let mut tar = tar::Builder::new(GzEncoder::new(Vec::new(), Compression::default()));
    for (name, bytes) in members {
        let mut h = tar::Header::new_gnu();
        h.set_size(bytes.len() as u64);
        h.set_mode(0o644);
        h.set_mtime(1_700_000_000);
        h.set_cksum();
        tar.append_data(&mut h, name, bytes.as_slice()).unwrap();
    }
    std::fs::write(path, tar.into_inner().unwrap().finish().unwrap()).unwrap();
}

/// The console's manifest of sessions `s-a` (condition `advisor`), `s-b`
/// (`none`) and `s-c` (`none`, its log not on disk yet).
fn manifest() -> Value {
    let row = |session: &str, condition: &str, seat: u64, who: &str, outcome: Option<&str>| {
        json!({
            "session": session, "team": format!("team-{session}"), "condition": condition,
            "mission": "saturn-a", "index": 0, "seat": seat, "pseudonym": who,
            "outcome": outcome, "code": outcome.map(|_| "CODE"),
            "session_state": "completed", "log_file": format!("sessions/{session}.jsonl"),
            "survey": { "workload": 4 },
        })
    };
    json!({
        "format": "usar-study-archive/1",
        "study": "pilot",
        "created_unix_ms": 1_700_000_000_000i64,
        "sessions": ["s-a", "s-b", "s-c"],
        "rows": [
            row("s-a", "advisor", 1, "p-bo", Some("completed")),
            row("s-a", "advisor", 0, "p-ada", Some("completed")),
            row("s-b", "none", 0, "p-cy", Some("removed")),
            row("s-b", "none", 2, "p-dan", None),
            row("s-c", "none", 0, "p-eve", None),
        ],
    })
}

fn usar_features<P: AsRef<Path>>(inputs: &[P], out: &Path) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_usar"));
    cmd.arg("features");
    for i in inputs {
        cmd.arg(i.as_ref());
    }
    cmd.arg("--out")
        .arg(out)
        .args(["--every", "8"])
        .output()
        .unwrap()
}

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "usar features failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

struct Npz {
    features: Array2<f32>,
    floats: Vec<Array1<f32>>,
    step: Array1<i32>,
    offsets: Array1<i64>,
    condition: Option<Array1<i32>>,
    manifest: Value,
}

fn read_npz(path: &Path) -> Npz {
    let mut npz = NpzReader::new(std::fs::File::open(path).unwrap()).unwrap();
    let names = npz.names().unwrap();
    let floats = ["m1", "m1_ahead", "m1_final"]
        .iter()
        .map(|n| npz.by_name(n).unwrap())
        .collect();
    let manifest = std::fs::read_to_string(path.with_extension("manifest.json")).unwrap();
    Npz {
        features: npz.by_name("features").unwrap(),
        step: npz.by_name("step").unwrap(),
        offsets: npz.by_name("offsets").unwrap(),
        condition: names
            .iter()
            .any(|n| n.trim_end_matches(".npy") == "condition")
            .then(|| npz.by_name("condition").unwrap()),
        floats,
        manifest: serde_json::from_str(&manifest).unwrap(),
    }
}

#[test]
fn the_features_of_a_study_archive_equal_those_of_its_logs() {
    let dir = tempfile::tempdir().unwrap();
    let logs: PathBuf = dir.path().join("sessions");
    std::fs::create_dir(&logs).unwrap();
    let (a, b) = (log_text(3), log_text(4));
    std::fs::write(logs.join("s-a.jsonl"), &a).unwrap();
    std::fs::write(logs.join("s-b.jsonl"), &b).unwrap();
    let archive = dir.path().join("pilot.tar.gz");
    tar_gz(
        &archive,
        &[
            (
                "manifest.json",
                serde_json::to_vec_pretty(&manifest()).unwrap(),
            ),
            ("sessions/s-a.jsonl", a.into_bytes()),
            ("sessions/s-b.jsonl", b.into_bytes()),
        ],
    );

    let from_logs = dir.path().join("logs.npz");
    ok(&usar_features(&[&logs], &from_logs));
    let from_archive = dir.path().join("archive.npz");
    let out = usar_features(&[&archive], &from_archive);
    ok(&out);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("s-c") && stderr.contains("not in the archive"),
        "{stderr}"
    );

    let (l, r) = (read_npz(&from_logs), read_npz(&from_archive));
    assert_eq!(l.offsets.len(), 3, "two missions");
    assert!(l.features.nrows() > 20);
    assert_eq!(l.features, r.features);
    assert_eq!(l.step, r.step);
    assert_eq!(l.offsets, r.offsets);
    assert_eq!(l.floats, r.floats);
    // Plain logs: no condition; the archive's: one per mission, as the manifest says.
    assert!(l.condition.is_none());
    assert!(l.manifest.get("conditions").is_none());
    assert_eq!(r.condition.unwrap().to_vec(), [0, 1]);
    assert_eq!(r.manifest["conditions"], json!(["advisor", "none"]));
    let (ll, rl) = (&l.manifest["logs"], &r.manifest["logs"]);
    for m in 0..2 {
        for k in ["trial_id", "mission", "seed", "steps", "m1_final"] {
            assert_eq!(ll[m][k], rl[m][k], "log {m}: {k}");
        }
        assert!(ll[m].get("study").is_none());
    }
    let sa = &rl[0]["study"];
    assert_eq!(
        rl[0]["path"],
        format!("{}:sessions/s-a.jsonl", archive.display())
    );
    assert_eq!(sa["study"], "pilot");
    assert_eq!(sa["session"], "s-a");
    assert_eq!(sa["condition"], "advisor");
    assert_eq!(sa["team"], "team-s-a");
    assert_eq!(sa["mission_index"], 0);
    assert_eq!(
        sa["participants"],
        json!([
            { "seat": 0, "pseudonym": "p-ada", "outcome": "completed" },
            { "seat": 1, "pseudonym": "p-bo", "outcome": "completed" },
        ])
    );
    assert_eq!(rl[1]["study"]["participants"][1]["outcome"], Value::Null);
    assert_eq!(rl[1]["study"]["participants"][0]["outcome"], "removed");
    // The session without a log is listed, not silently dropped.
    let skipped = r.manifest["skipped"].as_array().unwrap();
    assert_eq!(skipped.len(), 1, "{skipped:?}");
    assert!(
        skipped[0]["path"]
            .as_str()
            .unwrap()
            .ends_with("sessions/s-c.jsonl")
    );

    // An archive and a log together: the log's condition is -1.
    let both = dir.path().join("both.npz");
    ok(&usar_features(&[&archive, &logs.join("s-a.jsonl")], &both));
    let m = read_npz(&both);
    assert_eq!(m.condition.unwrap().to_vec(), [0, 1, -1]);
    assert_eq!(m.offsets.len(), 4);
}

#[test]
fn a_bad_archive_is_refused_with_its_reason() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.npz");
    let err = |o: Output| {
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    // No manifest inside.
    let bare = dir.path().join("bare.tar.gz");
    tar_gz(&bare, &[("sessions/x.jsonl", log_text(1).into_bytes())]);
    let e = err(usar_features(&[&bare], &out));
    assert!(
        e.contains("bare.tar.gz") && e.contains("no manifest.json"),
        "{e}"
    );
    // A manifest of another format.
    let other = dir.path().join("other.tar.gz");
    let mut m = manifest();
    m["format"] = json!("something-else/9");
    tar_gz(&other, &[("manifest.json", m.to_string().into_bytes())]);
    let e = err(usar_features(&[&other], &out));
    assert!(
        e.contains("something-else/9") && e.contains("usar-study-archive/1"),
        "{e}"
    );
    // Gzip, but not a tar inside.
    let gz = dir.path().join("plain.gz");
    let mut enc = GzEncoder::new(Vec::new(), Compression::default());
    std::io::Write::write_all(&mut enc, &[7u8; 1000]).unwrap();
    std::fs::write(&gz, enc.finish().unwrap()).unwrap();
    let e = err(usar_features(&[&gz], &out));
    assert!(e.contains("plain.gz") && e.contains("study archive"), "{e}");
    // A log of an archive that does not replay names the archive and the member.
    let broken = dir.path().join("broken.tar.gz");
    tar_gz(
        &broken,
        &[
            ("manifest.json", manifest().to_string().into_bytes()),
            ("sessions/s-a.jsonl", b"{\"not\": \"a log\"}\n".to_vec()),
        ],
    );
    let e = err(usar_features(&[&broken], &out));
    assert!(e.contains("broken.tar.gz:sessions/s-a.jsonl"), "{e}");
    assert!(!out.exists(), "nothing written");
}
