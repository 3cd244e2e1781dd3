//! Session logs on disk: one JSON Lines file per session under
//! `DATA/sessions/`, appended as the trial runs and written through to the
//! operating system once per tick (one `write` per tick, no user-space
//! buffer), so a killed server loses nothing that a tick finished.
//!
//! On start, [`Store::open`] looks for logs without a trial stop (the server
//! died during their mission) and closes them: the lines are re-simulated
//! with [`Replayer`] (a torn last line is cut), and the stop line of the state
//! they reach is appended with reason `interrupted`. Such sessions are
//! closed, not resumed: the people have left by the time the server is
//! back, and the log says exactly how far the mission went.

use anyhow::{Context, Result};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use usar_core::log::{Data, Message, Replayer, StopReason, parse_log, to_log};

/// The data directory.
#[derive(Clone, Debug)]
pub struct Store {
    sessions: PathBuf,
}

/// A log the server found open at start and closed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Recovered {
    pub path: PathBuf,
    /// Steps the log holds.
    pub steps: u32,
    /// What was done: closed as interrupted, or why it could not be.
    pub outcome: Result<(), String>,
}

impl Store {
    /// Opens (creating) `dir`, and closes the logs an earlier run left open.
    pub fn open(dir: &Path, now_ms: i64) -> Result<(Store, Vec<Recovered>)> {
        let sessions = dir.join("sessions");
        std::fs::create_dir_all(&sessions)
            .with_context(|| format!("creating {}", sessions.display()))?;
        let mut paths: Vec<PathBuf> = std::fs::read_dir(&sessions)
            .with_context(|| format!("reading {}", sessions.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "jsonl"))
            .collect();
        paths.sort();
        let mut recovered = Vec::new();
        for path in paths {
            if let Some(r) = close_if_open(&path, now_ms) {
                recovered.push(r);
            }
        }
        Ok((Store { sessions }, recovered))
    }

    /// The log file of a new session.
    pub fn create(&self, session: &str) -> Result<LogFile> {
        let path = self.sessions.join(format!("{session}.jsonl"));
        let file = OpenOptions::new()
            .create_new(true)
            .append(true)
            .open(&path)
            .with_context(|| format!("creating {}", path.display()))?;
        Ok(LogFile { file, path })
    }

    pub fn path_of(&self, session: &str) -> PathBuf {
        self.sessions.join(format!("{session}.jsonl"))
    }
}

/// One session's log, open for appending.
#[derive(Debug)]
pub struct LogFile {
    file: File,
    path: PathBuf,
}

impl LogFile {
    /// Appends `lines` with one write (the tick's lines reach the operating
    /// system together).
    pub fn append(&mut self, lines: &[Message]) -> std::io::Result<()> {
        if lines.is_empty() {
            return Ok(());
        }
        self.file.write_all(to_log(lines).as_bytes())
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes the log through to the disk (a study's code waits for it).
    pub fn sync(&self) -> std::io::Result<()> {
        self.file.sync_all()
    }
}

/// Closes the log at `path` if it has no trial stop; `None` when it is
/// complete (or empty of any trial).
fn close_if_open(path: &Path, now_ms: i64) -> Option<Recovered> {
    let failed = |steps, why: String| {
        Some(Recovered {
            path: path.to_path_buf(),
            steps,
            outcome: Err(why),
        })
    };
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) => return failed(0, format!("cannot read: {e}")),
    };
    // A line torn by the kill (no newline yet) is not part of the log.
    let whole = &text[..text.rfind('\n').map_or(0, |i| i + 1)];
    if whole.is_empty() {
        return None;
    }
    let messages = match parse_log(whole) {
        Ok(m) => m,
        Err(e) => return failed(0, e.to_string()),
    };
    if matches!(messages.last().map(|m| &m.data), Some(Data::TrialStop(_))) {
        return None;
    }
    let mut r = match Replayer::new(&messages[0]) {
        Ok(r) => r,
        Err(e) => return failed(0, e.to_string()),
    };
    // Lines that do not replay are left as they are, for a person to look at.
    for m in &messages[1..] {
        if let Err(e) = r.push(m) {
            return failed(r.step(), e.to_string());
        }
    }
    let steps = r.step();
    let stop = match r.stop_line(StopReason::Interrupted, now_ms) {
        Ok(s) => s,
        Err(e) => return failed(steps, e.to_string()),
    };
    let outcome = append_after(path, whole.len() as u64, &stop).map_err(|e| e.to_string());
    Some(Recovered {
        path: path.to_path_buf(),
        steps,
        outcome,
    })
}

/// Cuts the file at `len` (a torn last line) and appends `stop`.
fn append_after(path: &Path, len: u64, stop: &Message) -> std::io::Result<()> {
    let f = OpenOptions::new().write(true).open(path)?;
    f.set_len(len)?;
    let mut f = OpenOptions::new().append(true).open(path)?;
    f.write_all(to_log(std::slice::from_ref(stop)).as_bytes())?;
    f.sync_all()
}
