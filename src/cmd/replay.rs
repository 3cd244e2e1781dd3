//! `usar replay LOG`: re-simulates a session log and checks that it
//! reproduces what was recorded (see `docs/session-log.md`); `--forecast`
//! then prints a forecasting model's curve over the session against its
//! real score (see `docs/forecasting.md`).

use clap::Args;
use serde::Serialize;
use std::path::{Path, PathBuf};
use usar_core::features::{self, WINDOW_STEPS};
use usar_core::grid::HZ;
use usar_core::log::{Message, parse_log, replay};
use usar_forecast::{Forecaster, Kind};

/// Exit status when the log cannot be read or is not a well-formed trial.
pub const EXIT_MALFORMED: i32 = 1;
/// Exit status when re-simulating the log gives something else than it records.
pub const EXIT_DIVERGENCE: i32 = 2;

#[derive(Args, Debug)]
pub struct ReplayArgs {
    /// The session log (JSON Lines, docs/session-log.md).
    pub log: PathBuf,
    /// After checking it, open the log in the browser's watch view (play,
    /// pause, seek): serves the page and the log, prints the URL.
    #[arg(long)]
    pub serve: bool,
    /// Address for --serve.
    #[arg(long, default_value = "127.0.0.1:8081")]
    pub addr: std::net::SocketAddr,
    /// Directory of the page, for --serve.
    #[arg(long, default_value = ".")]
    pub dir: PathBuf,
    /// After checking it, print the forecast of `--model` after every
    /// 10 s window of the session, against the real score.
    #[arg(long)]
    pub forecast: bool,
    /// The forecasting model for --forecast (its card is the `.json` beside it).
    #[arg(long, default_value = "static/models/forecast-long.onnx")]
    pub model: PathBuf,
    /// With --forecast: one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Runs the command; the exit status.
pub fn main(args: &ReplayArgs) -> i32 {
    let messages = match check(&args.log, !(args.forecast && args.json)) {
        Ok(m) => m,
        Err(code) => return code,
    };
    if args.forecast {
        match forecast(&messages, &args.model) {
            Ok(curve) if args.json => println!(
                "{}",
                serde_json::to_string(&curve).expect("a curve serializes")
            ),
            Ok(curve) => print!("{}", curve.table()),
            Err(e) => {
                eprintln!("error: {}: {e:#}", args.log.display());
                return EXIT_MALFORMED;
            }
        }
    }
    if !args.serve {
        return 0;
    }
    let serve = || -> anyhow::Result<()> {
        let data = std::env::temp_dir().join("usar-replay-serve");
        let mut config = usar_server::Config::new(args.addr, data);
        config.static_dir = Some(super::serve::static_dir(&args.dir)?);
        config.replay_log = Some(args.log.clone());
        super::serve::serve(config, |addr| {
            println!("watch the replay at http://{addr}/index.html?mode=watch&log=/api/log");
        })
    };
    match serve() {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e:#}");
            EXIT_MALFORMED
        }
    }
}

/// The one-line summary printed on success.
#[derive(Debug, Serialize)]
struct Summary {
    steps: u32,
    score: u32,
    state_hash: String,
    ok: bool,
}

/// Reads, parses and replays the log, printing the JSON summary when
/// `print`; its messages, or the exit status after saying on stderr what is
/// wrong (file, line, what).
fn check(path: &Path, print: bool) -> Result<Vec<Message>, i32> {
    let file = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| {
        eprintln!("error: {file}: cannot read the log: {e}");
        EXIT_MALFORMED
    })?;
    let messages = parse_log(&text).map_err(|e| {
        eprintln!("error: {file}: {e}");
        EXIT_MALFORMED
    })?;
    let report = replay(&messages).map_err(|e| {
        eprintln!("error: {file}: {e}");
        if e.is_divergence() {
            EXIT_DIVERGENCE
        } else {
            EXIT_MALFORMED
        }
    })?;
    if print {
        let summary = Summary {
            steps: report.steps,
            score: report.score,
            state_hash: report.state_hash_hex(),
            ok: true,
        };
        println!(
            "{}",
            serde_json::to_string(&summary).expect("a summary serializes")
        );
    }
    Ok(messages)
}

/// One window of a forecast curve.
#[derive(Debug, Serialize)]
pub struct CurvePoint {
    /// Seconds into the mission at the window's end.
    pub time_s: f32,
    /// The real score then.
    pub score: u32,
    /// What the model forecast then, and its 95% band.
    pub forecast: f32,
    pub low: f32,
    pub high: f32,
    /// What the forecast is of, as it turned out: the final score (long
    /// models) or the score 60 s later (short models).
    pub actual: u32,
}

/// The forecast curve of a session (`usar replay --forecast`).
#[derive(Debug, Serialize)]
pub struct Curve {
    pub model: String,
    pub kind: Kind,
    pub final_score: u32,
    pub points: Vec<CurvePoint>,
    /// RMSE of the forecasts against what they forecast, over all windows.
    pub rmse: f32,
    /// Share of windows whose band holds what it forecast.
    pub coverage: f32,
}

impl Curve {
    /// A fixed-width table, one line per minute, then the summary.
    pub fn table(&self) -> String {
        use std::fmt::Write as _;
        let target = match self.kind {
            Kind::Long => "final score",
            Kind::Short => "score 60 s later",
        };
        let mut out = format!(
            "forecast of the {target} by {} ({} windows; final score {})\n{:>7} {:>6} {:>9} {:>15} {:>7}\n",
            self.model,
            self.points.len(),
            self.final_score,
            "time",
            "score",
            "forecast",
            "95% band",
            "actual"
        );
        let per_minute = (60 * HZ / WINDOW_STEPS) as usize;
        for (i, p) in self.points.iter().enumerate() {
            if (i + 1) % per_minute != 0 && i + 1 != self.points.len() {
                continue;
            }
            let t = p.time_s as u32;
            let band = format!("{:.0}–{:.0}", p.low, p.high);
            writeln!(
                out,
                "{:>4}:{:02} {:>6} {:>9.0} {:>15} {:>7}",
                t / 60,
                t % 60,
                p.score,
                p.forecast,
                band,
                p.actual
            )
            .expect("writing to a string");
        }
        writeln!(
            out,
            "RMSE {:.1} points over all windows; the 95% band held the actual value in {:.0}% of them",
            self.rmse,
            100.0 * self.coverage
        )
        .expect("writing to a string");
        out
    }
}

/// Runs the model after every window of the session, on the rows the
/// session had by then (what the page does as it plays). The values are
/// the model's own, unclamped, so the RMSE is the one training reports.
pub fn forecast(messages: &[Message], model: &Path) -> anyhow::Result<Curve> {
    use anyhow::Context as _;
    let f = Forecaster::from_path(model).context("loading the forecasting model")?;
    let mission = features::from_log(messages)?;
    let windows = mission.windows();
    anyhow::ensure!(
        !windows.is_empty(),
        "the session ended before its first {} s window",
        WINDOW_STEPS / HZ
    );
    let kind = f.card().kind;
    let final_score = mission.m1_final();
    let mut points = Vec::with_capacity(windows.len());
    for w in 0..windows.len() {
        let forecast = *f
            .forecast(&windows[..=w])?
            .last()
            .expect("one value per row");
        // Row k of the mission is mission step k + 1.
        let k = (w + 1) * WINDOW_STEPS as usize - 1;
        let score = mission.m1[k];
        let band = f.band(w);
        points.push(CurvePoint {
            time_s: ((k + 1) as f32) / HZ as f32,
            score,
            forecast,
            low: forecast - band,
            high: forecast + band,
            actual: match kind {
                Kind::Long => final_score,
                Kind::Short => mission.m1_ahead(k),
            },
        });
    }
    let n = points.len() as f32;
    let rmse = (points
        .iter()
        .map(|p| (p.forecast - p.actual as f32).powi(2))
        .sum::<f32>()
        / n)
        .sqrt();
    let coverage = points
        .iter()
        .filter(|p| (p.low..=p.high).contains(&(p.actual as f32)))
        .count() as f32
        / n;
    Ok(Curve {
        model: model.display().to_string(),
        kind,
        final_score,
        points,
        rmse,
        coverage,
    })
}
