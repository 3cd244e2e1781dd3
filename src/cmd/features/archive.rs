//! Study archives as `usar features` reads them: the `NAME.tar.gz` the
//! experimenter console downloads (`GET /api/admin/studies/NAME/archive`,
//! docs/admin.md), a gzip-compressed tar holding `manifest.json` (format
//! `usar-study-archive/1`: the study, its sessions, and one row per
//! participant per session with condition and outcome) and
//! `sessions/ID.jsonl`, one session log per session whose log was on disk.
//!
//! The archive is read into memory (never extracted), so member names never
//! reach the file system.

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;

/// The manifest's format name this build reads (`usar_server`'s
/// `ARCHIVE_FORMAT`).
pub const FORMAT: &str = "usar-study-archive/1";

/// A study archive's logs with what its manifest says of each.
#[derive(Debug)]
pub struct Archive {
    pub study: String,
    /// The logs, in the archive's order.
    pub logs: Vec<ArchivedLog>,
    /// Sessions the manifest names whose log is not in the archive (not on
    /// disk yet when the archive was made).
    pub missing: Vec<String>,
}

#[derive(Debug)]
pub struct ArchivedLog {
    /// The member's name, `sessions/ID.jsonl`.
    pub member: String,
    pub text: String,
    pub study: StudyColumns,
}

/// The manifest's columns of one session, as the features manifest repeats
/// them beside the session's log.
#[derive(Clone, Debug, Serialize, PartialEq, Eq)]
pub struct StudyColumns {
    pub archive: String,
    pub member: String,
    pub study: String,
    pub session: String,
    /// `None`: the manifest has no row for this session.
    pub condition: Option<String>,
    pub team: Option<String>,
    /// The mission's index among the team's missions (0-based).
    pub mission_index: Option<u64>,
    pub session_state: Option<String>,
    /// The session's participants by seat, with their outcome (`None`:
    /// still playing when the archive was made).
    pub participants: Vec<Participant>,
}

#[derive(Clone, Debug, Serialize, PartialEq, Eq)]
pub struct Participant {
    pub seat: u64,
    pub pseudonym: String,
    pub outcome: Option<String>,
}

#[derive(Deserialize)]
struct Manifest {
    study: String,
    #[serde(default)]
    sessions: Vec<String>,
    #[serde(default)]
    rows: Vec<Row>,
}

#[derive(Deserialize)]
struct Row {
    session: String,
    #[serde(default)]
    team: Option<String>,
    condition: String,
    #[serde(default)]
    index: Option<u64>,
    seat: u64,
    pseudonym: String,
    #[serde(default)]
    outcome: Option<String>,
    #[serde(default)]
    session_state: Option<String>,
}

/// The file starts as gzip does (`1f 8b`): a study archive, not a log.
pub fn is_archive(path: &Path) -> Result<bool> {
    let mut f = std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let mut magic = [0u8; 2];
    let n = f
        .read(&mut magic)
        .with_context(|| format!("reading {}", path.display()))?;
    Ok(n == 2 && magic == [0x1f, 0x8b])
}

/// Reads study archive `path`.
pub fn read(path: &Path) -> Result<Archive> {
    let what = || format!("{}: not a readable study archive (.tar.gz)", path.display());
    let file = std::fs::File::open(path).with_context(what)?;
    let mut tar = tar::Archive::new(flate2::read::GzDecoder::new(std::io::BufReader::new(file)));
    let mut manifest: Option<Value> = None;
    let mut logs: Vec<(String, String)> = Vec::new();
    for entry in tar.entries().with_context(what)? {
        let mut entry = entry.with_context(what)?;
        if !entry.header().entry_type().is_file() {
            continue;
        }
        let name = entry
            .path()
            .with_context(what)?
            .to_string_lossy()
            .into_owned();
        let name = name.trim_start_matches("./").to_string();
        if name == "manifest.json" {
            let mut text = String::new();
            entry
                .read_to_string(&mut text)
                .with_context(|| format!("{}: reading manifest.json", path.display()))?;
            let v = serde_json::from_str(&text)
                .with_context(|| format!("{}: manifest.json is not JSON", path.display()))?;
            manifest = Some(v);
        } else if name.starts_with("sessions/") && name.ends_with(".jsonl") {
            let mut text = String::new();
            entry
                .read_to_string(&mut text)
                .with_context(|| format!("{}: reading {name}", path.display()))?;
            logs.push((name, text));
        }
    }
    let Some(manifest) = manifest else {
        bail!(
            "{}: no manifest.json inside (not a study archive of the experimenter console)",
            path.display()
        );
    };
    let format = manifest.get("format").and_then(Value::as_str).unwrap_or("");
    if format != FORMAT {
        bail!(
            "{}: manifest.json has format `{format}`; this build reads `{FORMAT}`",
            path.display()
        );
    }
    let m: Manifest = serde_json::from_value(manifest)
        .with_context(|| format!("{}: manifest.json", path.display()))?;
    let mut rows: BTreeMap<&str, Vec<&Row>> = BTreeMap::new();
    for r in &m.rows {
        rows.entry(r.session.as_str()).or_default().push(r);
    }
    let archive = path.display().to_string();
    let out: Vec<ArchivedLog> = logs
        .into_iter()
        .map(|(member, text)| {
            let session = member
                .trim_start_matches("sessions/")
                .trim_end_matches(".jsonl")
                .to_string();
            let mine = rows.get(session.as_str()).map(Vec::as_slice).unwrap_or(&[]);
            let first = mine.first();
            let mut participants: Vec<Participant> = mine
                .iter()
                .map(|r| Participant {
                    seat: r.seat,
                    pseudonym: r.pseudonym.clone(),
                    outcome: r.outcome.clone(),
                })
                .collect();
            participants.sort_by_key(|p| p.seat);
            let study = StudyColumns {
                archive: archive.clone(),
                member: member.clone(),
                study: m.study.clone(),
                condition: first.map(|r| r.condition.clone()),
                team: first.and_then(|r| r.team.clone()),
                mission_index: first.and_then(|r| r.index),
                session_state: first.and_then(|r| r.session_state.clone()),
                participants,
                session,
            };
            ArchivedLog {
                member,
                text,
                study,
            }
        })
        .collect();
    let missing = m
        .sessions
        .iter()
        .filter(|s| !out.iter().any(|l| l.study.session == **s))
        .cloned()
        .collect();
    Ok(Archive {
        study: m.study,
        logs: out,
        missing,
    })
}
