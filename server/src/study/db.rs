//! The studies' database: SQLite (a file under `--data`, WAL mode, the
//! default) or Postgres (`--db postgres://…`, so that several instances can
//! share a study), through sqlx's `Any` driver, so that one set of queries
//! and one set of migrations (`server/migrations/`, portable SQL) serve
//! both. Placeholders are `$1`, `$2`, … which both read.
//!
//! Writes that must not interleave (team formation, a session's end, an
//! outcome) run in a transaction under [`Db::lock`]: a mutex in this
//! process, and on Postgres also a transaction-level advisory lock per
//! study, which serialises them across instances too.

use anyhow::{Context, Result, bail};
use sqlx::AnyConnection;
use sqlx::any::AnyPoolOptions;
use sqlx::migrate::Migrator;
use sqlx::{AnyPool, Executor};
use std::path::Path;

static MIGRATOR: Migrator = sqlx::migrate!("./migrations");

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Sqlite,
    Postgres,
}

#[derive(Debug)]
pub struct Db {
    pub pool: AnyPool,
    pub kind: Kind,
    /// Held by this process's writers that must see a consistent study.
    pub lock: tokio::sync::Mutex<()>,
}

/// `sqlite://` URL of a file (created if missing).
pub fn sqlite_url(path: &Path) -> String {
    format!("sqlite://{}?mode=rwc", path.display())
}

impl Db {
    /// Connects and brings the schema up to date.
    pub async fn open(url: &str) -> Result<Db> {
        sqlx::any::install_default_drivers();
        let kind = if url.starts_with("sqlite:") {
            Kind::Sqlite
        } else if url.starts_with("postgres://") || url.starts_with("postgresql://") {
            Kind::Postgres
        } else {
            bail!("--db is a sqlite://FILE or postgres://… URL");
        };
        let shown = redact(url);
        let pool = match kind {
            // One connection: SQLite has one writer anyway, and this way no
            // transaction ever waits on a lock another one holds.
            Kind::Sqlite => AnyPoolOptions::new()
                .max_connections(1)
                .after_connect(|c: &mut AnyConnection, _| {
                    Box::pin(async move {
                        c.execute("PRAGMA journal_mode = WAL").await?;
                        // Every commit reaches the disk: an issued code is
                        // never forgotten by a crash.
                        c.execute("PRAGMA synchronous = FULL").await?;
                        c.execute("PRAGMA foreign_keys = ON").await?;
                        c.execute("PRAGMA busy_timeout = 10000").await?;
                        Ok(())
                    })
                })
                .connect(url)
                .await
                .with_context(|| format!("opening the study database {shown}"))?,
            Kind::Postgres => AnyPoolOptions::new()
                .max_connections(8)
                .connect(url)
                .await
                .with_context(|| format!("connecting to the study database {shown}"))?,
        };
        MIGRATOR
            .run(&pool)
            .await
            .with_context(|| format!("migrating the study database {shown}"))?;
        Ok(Db {
            pool,
            kind,
            lock: tokio::sync::Mutex::new(()),
        })
    }

    /// Inside a transaction: holds the study's lock across instances
    /// (Postgres; SQLite has one writer, and this process holds `lock`).
    pub async fn lock_study(&self, tx: &mut AnyConnection, study: &str) -> sqlx::Result<()> {
        if self.kind == Kind::Postgres {
            sqlx::query("SELECT COUNT(*) FROM (SELECT pg_advisory_xact_lock($1)) AS l")
                .bind(lock_key(study))
                .fetch_one(&mut *tx)
                .await?;
        }
        Ok(())
    }
}

/// The advisory lock key of a study (FNV-1a of its name).
fn lock_key(study: &str) -> i64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in study.bytes().chain(*b"usar-study") {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h as i64
}

/// A database URL without its password, for messages.
pub fn redact(url: &str) -> String {
    match (url.find("://"), url.rfind('@')) {
        (Some(s), Some(at)) if at > s => {
            let creds = &url[s + 3..at];
            let user = creds.split(':').next().unwrap_or("");
            format!("{}{user}:***{}", &url[..s + 3], &url[at..])
        }
        _ => url.to_string(),
    }
}
