//! Checks an exported model against tract, natively:
//!
//!     cargo run -p usar-forecast --release --example check -- NAME.onnx [NAME.golden.json]
//!
//! Loads `NAME.onnx` with the card `NAME.json` beside it, prints the load
//! time, and if a golden file is given (or `NAME.golden.json` exists) runs
//! its input and prints the largest difference from its output. A card of
//! kind `"gate"` is loaded as the advisor's gate (`GateModel`, one
//! candidate of 30 inputs at a time). For the training scripts: a model
//! that passes here passes the crate's tests.

use std::time::Instant;
use usar_forecast::{Forecaster, GATE_INPUTS, GATE_KIND, GateModel, N_FEATURES};

/// A loaded model of either kind.
enum Model {
    Forecaster(Forecaster),
    Gate(GateModel),
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let onnx_path = args
        .first()
        .ok_or("usage: check NAME.onnx [NAME.golden.json]")?;
    let stem = onnx_path.strip_suffix(".onnx").unwrap_or(onnx_path);
    let card_path = format!("{stem}.json");
    let golden_path = args
        .get(1)
        .cloned()
        .unwrap_or_else(|| format!("{stem}.golden.json"));
    let onnx = std::fs::read(onnx_path)?;
    let card = std::fs::read_to_string(&card_path).map_err(|e| format!("{card_path}: {e}"))?;
    let kind: serde_json::Value = serde_json::from_str(&card)?;
    let start = Instant::now();
    let model = if kind["kind"] == GATE_KIND {
        Model::Gate(GateModel::from_bytes(&onnx, &card)?)
    } else {
        Model::Forecaster(Forecaster::from_bytes(&onnx, &card)?)
    };
    println!(
        "{onnx_path}: loaded and optimized in {:.1} ms",
        start.elapsed().as_secs_f64() * 1e3
    );
    let Ok(text) = std::fs::read_to_string(&golden_path) else {
        return Ok(());
    };
    let golden: serde_json::Value = serde_json::from_str(&text)?;
    let floats = |k: &str| -> Result<Vec<f32>, String> {
        golden[k]
            .as_array()
            .ok_or(format!("{golden_path}: no `{k}` array"))?
            .iter()
            .map(|v| {
                v.as_f64()
                    .map(|v| v as f32)
                    .ok_or(format!("{k}: not a number"))
            })
            .collect()
    };
    let input = floats("input")?;
    let want = floats("output")?;
    let start = Instant::now();
    let (got, width) = match &model {
        Model::Forecaster(f) => (f.forecast_flat(&input)?, N_FEATURES),
        Model::Gate(g) => (
            input
                .chunks(GATE_INPUTS)
                .map(|x| g.expected_gain_flat(x))
                .collect::<Result<Vec<f32>, _>>()?,
            GATE_INPUTS,
        ),
    };
    let ms = start.elapsed().as_secs_f64() * 1e3;
    let worst = usar_forecast::golden_error(&got, &want);
    println!(
        "{golden_path}: {} rows of {width} in {ms:.2} ms, largest error {worst:.2e} ({})",
        got.len(),
        if worst <= usar_forecast::GOLDEN_TOLERANCE {
            "ok"
        } else {
            "FAIL"
        }
    );
    Ok(())
}
