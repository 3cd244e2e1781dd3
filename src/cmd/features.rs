//! `usar features LOG… --out FILE.npz`: the forecasting features of session
//! logs (`usar_core::features`), in a file numpy reads directly, with a
//! manifest of what went in. `usar generate --features` writes the same file
//! from missions as they are played.
//!
//! The file is an `.npz` (`np.load`), rows of every mission concatenated:
//! - `features` float32 [R, 18]; `step` int32 [R] (mission step, 1-based);
//!   `m1` float32 [R] (score after the step); `m1_ahead` float32 [R] (score
//!   60 s later, clamped to the last step);
//! - `offsets` int64 [M + 1] (mission m is rows `offsets[m]..offsets[m+1]`),
//!   `m1_final` float32 [M].
//!
//! `--every K` keeps every K-th mission step (40: the 10 s window ends the
//! forecasters read). `FILE.manifest.json` names the layout version, the
//! feature names and every log with its seed and final score.
//!
//! A study archive (`NAME.tar.gz` from the experimenter console,
//! docs/admin.md) is read directly, wherever a log may be named: its
//! `sessions/*.jsonl` in the archive's order, each log's manifest entry
//! then carrying the archive's columns of its session (`study`: condition,
//! team, mission index, participants with their outcomes), and the `.npz`
//! one more array, `condition` int32 [M] (an index into the manifest's
//! `conditions`, -1 for a log from no archive).

mod archive;

use super::generate::parallel;
use anyhow::{Context, Result, bail};
use archive::StudyColumns;
use clap::Args;
use ndarray::{Array1, Array2};
use ndarray_npy::NpzWriter;
use serde::Serialize;
use std::path::{Path, PathBuf};
use usar_core::features::{
    FEATURE_NAMES, FEATURES_VERSION, MissionFeatures, N_FEATURES, WINDOW_STEPS, from_log,
};
use usar_core::log::{Data, parse_log};

#[derive(Args, Debug)]
pub struct FeaturesArgs {
    /// Session logs, directories of them (every `*.jsonl` inside, in name
    /// order), or study archives (`.tar.gz` from the experimenter console).
    #[arg(required = true)]
    pub logs: Vec<PathBuf>,
    /// The `.npz` file to write (its manifest goes beside it).
    #[arg(long)]
    pub out: PathBuf,
    /// Keep every K-th mission step (1: 4 Hz; 40: window ends).
    #[arg(long, default_value_t = 1)]
    pub every: u32,
    /// Worker threads.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Leave out logs that do not replay (listed in the manifest) instead of failing.
    #[arg(long)]
    pub skip_invalid: bool,
}

/// One mission's sampled rows.
#[derive(Debug)]
pub struct Sampled {
    pub rows: Vec<[f32; N_FEATURES]>,
    pub step: Vec<i32>,
    pub m1: Vec<f32>,
    pub m1_ahead: Vec<f32>,
    pub m1_final: f32,
}

impl Sampled {
    pub fn new(f: &MissionFeatures, every: u32) -> Sampled {
        let ks: Vec<usize> = f.sampled(every).collect();
        Sampled {
            rows: ks.iter().map(|&k| f.rows[k]).collect(),
            step: ks.iter().map(|&k| k as i32 + 1).collect(),
            m1: ks.iter().map(|&k| f.m1[k] as f32).collect(),
            m1_ahead: ks.iter().map(|&k| f.m1_ahead(k) as f32).collect(),
            m1_final: f.m1_final() as f32,
        }
    }
}

/// What the manifest says of one mission.
#[derive(Debug, Serialize)]
pub struct LogEntry {
    pub path: String,
    pub trial_id: String,
    pub mission: String,
    pub seed: u64,
    pub steps: usize,
    pub m1_final: u32,
}

/// A log left out with `--skip-invalid`.
#[derive(Debug, Serialize)]
pub struct Skipped {
    path: String,
    error: String,
}

/// A log of the manifest, with its study archive's columns when it came from one.
#[derive(Debug, Serialize)]
struct ManifestLog<'a> {
    #[serde(flatten)]
    entry: &'a LogEntry,
    #[serde(skip_serializing_if = "Option::is_none")]
    study: Option<&'a StudyColumns>,
}

#[derive(Debug, Serialize)]
struct Manifest<'a> {
    features_version: u32,
    every: u32,
    window_steps: u32,
    feature_names: [&'static str; N_FEATURES],
    source: &'a str,
    /// The study conditions the `.npz`'s `condition` array indexes (only
    /// when a study archive was read).
    #[serde(skip_serializing_if = "Option::is_none")]
    conditions: Option<&'a [String]>,
    logs: Vec<ManifestLog<'a>>,
    #[serde(skip_serializing_if = "<[_]>::is_empty")]
    skipped: &'a [Skipped],
    #[serde(skip_serializing_if = "Option::is_none")]
    generate: Option<&'a serde_json::Value>,
}

pub fn run(args: &FeaturesArgs) -> Result<()> {
    if args.every == 0 {
        bail!("--every must be at least 1");
    }
    if args.jobs == 0 {
        bail!("--jobs must be at least 1");
    }
    let (inputs, mut skipped) = inputs(&args.logs)?;
    let results = parallel(inputs.len(), args.jobs, |k| Ok(inputs[k].read(args.every)))?;
    let (mut missions, mut entries, mut studies) = (Vec::new(), Vec::new(), Vec::new());
    for (input, r) in inputs.iter().zip(results) {
        match r {
            Ok((entry, sampled)) => {
                entries.push(entry);
                missions.push(sampled);
                studies.push(input.study().cloned());
            }
            Err(e) if args.skip_invalid => {
                eprintln!("skipped {}: {e:#}", input.label());
                skipped.push(Skipped {
                    path: input.label(),
                    error: format!("{e:#}"),
                });
            }
            Err(e) => bail!(
                "{}: {e:#}\n(--skip-invalid leaves such logs out)",
                input.label()
            ),
        }
    }
    if missions.is_empty() {
        bail!("no log could be read");
    }
    let archived = inputs.iter().any(|i| i.study().is_some());
    write_with(
        &args.out,
        &missions,
        &entries,
        archived.then_some(studies.as_slice()),
        &skipped,
        args.every,
        "usar features",
        None,
    )?;
    println!(
        "{}",
        serde_json::json!({
            "out": args.out.display().to_string(),
            "missions": missions.len(),
            "rows": missions.iter().map(|m| m.rows.len()).sum::<usize>(),
            "skipped": skipped.len(),
        })
    );
    Ok(())
}

/// One log to read: a file, or a member of a study archive.
#[derive(Debug)]
enum Input {
    File(PathBuf),
    // Boxed: an archived log carries its text and study metadata.
    Archived(Box<archive::ArchivedLog>),
}

impl Input {
    /// What the manifest and the messages call it (`ARCHIVE:sessions/ID.jsonl`
    /// for an archive's log).
    fn label(&self) -> String {
        match self {
            Input::File(p) => p.display().to_string(),
            Input::Archived(a) => format!("{}:{}", a.study.archive, a.member),
        }
    }

    fn study(&self) -> Option<&StudyColumns> {
        match self {
            Input::File(_) => None,
            Input::Archived(a) => Some(&a.study),
        }
    }

    fn read(&self, every: u32) -> Result<(LogEntry, Sampled)> {
        match self {
            Input::File(p) => read_one(p, every),
            Input::Archived(a) => read_text(&a.text, self.label(), every),
        }
    }
}

/// The logs named on the command line: directories expanded as
/// [`log_paths`] does, study archives opened (their sessions without a log
/// come back as skipped).
fn inputs(args: &[PathBuf]) -> Result<(Vec<Input>, Vec<Skipped>)> {
    let (mut out, mut skipped) = (Vec::new(), Vec::new());
    for p in args {
        if p.is_file() && archive::is_archive(p)? {
            let a = archive::read(p)?;
            for id in &a.missing {
                let error = "the manifest names this session, but its log is not in the \
                             archive (it was not on disk when the archive was made)";
                eprintln!("{}: session {id}: {error}", p.display());
                skipped.push(Skipped {
                    path: format!("{}:sessions/{id}.jsonl", p.display()),
                    error: error.to_string(),
                });
            }
            if a.logs.is_empty() {
                eprintln!(
                    "{}: study {} has no session log in this archive",
                    p.display(),
                    a.study
                );
            }
            out.extend(a.logs.into_iter().map(|l| Input::Archived(Box::new(l))));
        } else {
            out.extend(
                log_paths(std::slice::from_ref(p))?
                    .into_iter()
                    .map(Input::File),
            );
        }
    }
    Ok((out, skipped))
}

/// The logs named on the command line, directories expanded (sorted, so the
/// file's order does not depend on the file system). A study archive is
/// refused with a clear message (`usar features` reads archives itself).
pub fn log_paths(args: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in args {
        if p.is_dir() {
            let mut inside: Vec<PathBuf> = std::fs::read_dir(p)
                .with_context(|| format!("reading {}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|q| q.extension().is_some_and(|e| e == "jsonl"))
                .collect();
            inside.sort();
            if inside.is_empty() {
                bail!("{}: no *.jsonl session logs inside", p.display());
            }
            out.extend(inside);
        } else if p.is_file() && archive::is_archive(p)? {
            bail!(
                "{}: a study archive (.tar.gz); this command reads session logs or directories \
                 of them (usar features reads archives; or tar -xzf it first)",
                p.display()
            );
        } else if p.exists() {
            out.push(p.clone());
        } else {
            bail!("{}: no such file or directory", p.display());
        }
    }
    Ok(out)
}

pub fn read_one(path: &Path, every: u32) -> Result<(LogEntry, Sampled)> {
    let text = std::fs::read_to_string(path).context("cannot read the log")?;
    read_text(&text, path.display().to_string(), every)
}

/// The features of log text `text`, which the manifest calls `path`.
fn read_text(text: &str, path: String, every: u32) -> Result<(LogEntry, Sampled)> {
    let lines = parse_log(text)?;
    let f = from_log(&lines)?;
    let Some(Data::TrialStart(start)) = lines.first().map(|m| &m.data) else {
        bail!("the first line is not a trial start");
    };
    let entry = LogEntry {
        path,
        trial_id: lines[0].msg.trial_id.clone(),
        mission: start.mission.clone(),
        seed: start.seeds.parent,
        steps: f.rows.len(),
        m1_final: f.m1_final(),
    };
    Ok((entry, Sampled::new(&f, every)))
}

/// Writes the `.npz` and its manifest.
pub fn write(
    out: &Path,
    missions: &[Sampled],
    entries: &[LogEntry],
    skipped: &[Skipped],
    every: u32,
    source: &str,
    generate: Option<&serde_json::Value>,
) -> Result<()> {
    write_with(
        out, missions, entries, None, skipped, every, source, generate,
    )
}

/// [`write`], with each mission's study archive columns when a study archive
/// was read (`studies[m]`: mission m's; `None` for a log from no archive),
/// which adds the `condition` array and the manifest's `conditions`.
#[allow(clippy::too_many_arguments)]
fn write_with(
    out: &Path,
    missions: &[Sampled],
    entries: &[LogEntry],
    studies: Option<&[Option<StudyColumns>]>,
    skipped: &[Skipped],
    every: u32,
    source: &str,
    generate: Option<&serde_json::Value>,
) -> Result<()> {
    let mut conditions: Vec<String> = Vec::new();
    let condition: Option<Array1<i32>> = studies.map(|st| {
        st.iter()
            .map(|s| match s.as_ref().and_then(|s| s.condition.as_ref()) {
                Some(c) => {
                    let k = conditions.iter().position(|x| x == c).unwrap_or_else(|| {
                        conditions.push(c.clone());
                        conditions.len() - 1
                    });
                    k as i32
                }
                None => -1,
            })
            .collect()
    });
    let rows: usize = missions.iter().map(|m| m.rows.len()).sum();
    let flat: Vec<f32> = missions
        .iter()
        .flat_map(|m| m.rows.iter().flatten().copied())
        .collect();
    let features = Array2::from_shape_vec((rows, N_FEATURES), flat)?;
    let concat = |f: fn(&Sampled) -> &[f32]| -> Array1<f32> {
        missions.iter().flat_map(|m| f(m).iter().copied()).collect()
    };
    let step: Array1<i32> = missions
        .iter()
        .flat_map(|m| m.step.iter().copied())
        .collect();
    let mut offsets = vec![0i64];
    for m in missions {
        offsets.push(offsets.last().unwrap() + m.rows.len() as i64);
    }
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let file = std::fs::File::create(out).with_context(|| format!("creating {}", out.display()))?;
    let mut npz = NpzWriter::new_compressed(std::io::BufWriter::new(file));
    let add = |name: &str, r: Result<(), ndarray_npy::WriteNpzError>| {
        r.with_context(|| format!("writing {name} to {}", out.display()))
    };
    add("features", npz.add_array("features", &features))?;
    add("step", npz.add_array("step", &step))?;
    add("m1", npz.add_array("m1", &concat(|m| &m.m1)))?;
    add(
        "m1_ahead",
        npz.add_array("m1_ahead", &concat(|m| &m.m1_ahead)),
    )?;
    add("offsets", npz.add_array("offsets", &Array1::from(offsets)))?;
    let finals: Array1<f32> = missions.iter().map(|m| m.m1_final).collect();
    add("m1_final", npz.add_array("m1_final", &finals))?;
    if let Some(c) = &condition {
        add("condition", npz.add_array("condition", c))?;
    }
    npz.finish()
        .with_context(|| format!("finishing {}", out.display()))?;
    let manifest = Manifest {
        features_version: FEATURES_VERSION,
        every,
        window_steps: WINDOW_STEPS,
        feature_names: FEATURE_NAMES,
        source,
        conditions: studies.map(|_| conditions.as_slice()),
        logs: entries
            .iter()
            .enumerate()
            .map(|(m, entry)| ManifestLog {
                entry,
                study: studies.and_then(|s| s.get(m)).and_then(Option::as_ref),
            })
            .collect(),
        skipped,
        generate,
    };
    let path = manifest_path(out);
    std::fs::write(&path, serde_json::to_string_pretty(&manifest)? + "\n")
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// `FILE.npz` → `FILE.manifest.json`.
pub fn manifest_path(npz: &Path) -> PathBuf {
    npz.with_extension("manifest.json")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cmd::generate::record_episode;
    use ndarray::Ix1;
    use ndarray_npy::NpzReader;
    use usar_core::agents::AgentParams;
    use usar_core::grid::GridConfig;

    fn args(logs: Vec<PathBuf>, out: PathBuf, every: u32) -> FeaturesArgs {
        FeaturesArgs {
            logs,
            out,
            every,
            jobs: 2,
            skip_invalid: false,
        }
    }

    #[test]
    fn the_npz_holds_every_log_s_rows_as_numpy_reads_them() {
        let dir = tempfile::tempdir().unwrap();
        let config = GridConfig {
            mission_steps: Some(200),
            ..GridConfig::default()
        };
        let params = AgentParams::default();
        let mut live = Vec::new();
        for seed in [5, 6] {
            let log = dir.path().join(format!("s{seed}.jsonl"));
            live.push(record_episode(&config, &params, seed, Some(&log), Some(40), None).unwrap());
        }
        let out = dir.path().join("f/features.npz");
        run(&args(vec![dir.path().to_path_buf()], out.clone(), 40)).unwrap();
        let mut npz = NpzReader::new(std::fs::File::open(&out).unwrap()).unwrap();
        let features: Array2<f32> = npz.by_name("features").unwrap();
        let offsets: Array1<i64> = npz.by_name("offsets").unwrap();
        let step: ndarray::Array<i32, Ix1> = npz.by_name("step").unwrap();
        let finals: Array1<f32> = npz.by_name("m1_final").unwrap();
        assert_eq!(features.dim(), (10, N_FEATURES));
        assert_eq!(offsets.to_vec(), [0, 5, 10]);
        assert_eq!(step.to_vec()[..5], [40, 80, 120, 160, 200]);
        for (m, ep) in live.iter().enumerate() {
            let f = ep.features.as_ref().unwrap();
            assert_eq!(finals[m], ep.score as f32);
            for (k, row) in f.rows.iter().enumerate() {
                assert_eq!(features.row(m * 5 + k).to_vec(), row.to_vec());
            }
        }
        let manifest: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(manifest_path(&out)).unwrap()).unwrap();
        assert_eq!(manifest["features_version"], FEATURES_VERSION);
        assert_eq!(manifest["logs"][1]["seed"], 6);
        assert_eq!(manifest["feature_names"][7], "time_in_seconds");
    }

    #[test]
    fn a_bad_log_is_named_and_can_be_left_out() {
        let dir = tempfile::tempdir().unwrap();
        let config = GridConfig {
            mission_steps: Some(40),
            ..GridConfig::default()
        };
        let good = dir.path().join("a.jsonl");
        record_episode(&config, &AgentParams::default(), 1, Some(&good), None, None).unwrap();
        let bad = dir.path().join("b.jsonl");
        std::fs::write(&bad, "{\"not\": \"a log\"}\n").unwrap();
        let out = dir.path().join("out.npz");
        let err = run(&args(vec![dir.path().to_path_buf()], out.clone(), 1)).unwrap_err();
        assert!(format!("{err:#}").contains("b.jsonl"), "{err:#}");
        assert!(!out.exists(), "nothing half-written");
        let mut a = args(vec![dir.path().to_path_buf()], out.clone(), 1);
        a.skip_invalid = true;
        run(&a).unwrap();
        let manifest = std::fs::read_to_string(manifest_path(&out)).unwrap();
        assert!(manifest.contains("b.jsonl") && manifest.contains("skipped"));
        let missing = run(&args(vec![dir.path().join("nope")], out, 1)).unwrap_err();
        assert!(format!("{missing:#}").contains("no such file"));
    }
}
