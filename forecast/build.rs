//! Lists the shipped models for the tests: every `static/models/NAME.json`
//! with `NAME.onnx` and `NAME.golden.json` beside it becomes an entry of
//! `$OUT_DIR/shipped_models.rs` (embedded with `include_bytes!`, so the wasm
//! tests have them too): in `SHIPPED_GATES` when its card's `kind` is
//! `"gate"` (the advisor's gate), in `SHIPPED_POLICIES` when it is
//! `"grid-policy"` (learned teammates), in `SHIPPED_MODELS` (forecasters)
//! otherwise.

use std::fmt::Write as _;
use std::path::Path;

fn main() {
    // Read when the script runs, not baked in when it is compiled: a build
    // cache shared by two checkouts (CI's clean clone and a work tree) runs
    // one compiled script for both, and must list each one's own models.
    let manifest = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    let dir = Path::new(&manifest).join("../static/models");
    println!("cargo:rerun-if-changed={}", dir.display());
    let (mut models, mut gates, mut policies) = (Vec::new(), Vec::new(), Vec::new());
    if let Ok(entries) = std::fs::read_dir(&dir) {
        for entry in entries.flatten() {
            let path = entry.path();
            let Some(file) = path.file_name().and_then(|f| f.to_str()) else {
                continue;
            };
            let Some(name) = file.strip_suffix(".json") else {
                continue;
            };
            if name.ends_with(".golden") {
                continue;
            }
            let onnx = dir.join(format!("{name}.onnx"));
            let golden = dir.join(format!("{name}.golden.json"));
            if onnx.is_file() && golden.is_file() {
                for p in [&path, &onnx, &golden] {
                    println!("cargo:rerun-if-changed={}", p.display());
                }
                // A card that does not parse is listed as a forecaster, whose
                // test then reports what is wrong with it.
                let kind = std::fs::read_to_string(&path)
                    .ok()
                    .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
                    .and_then(|v| v["kind"].as_str().map(str::to_string));
                match kind.as_deref() {
                    Some("gate") => gates.push(name.to_string()),
                    Some("grid-policy") => policies.push(name.to_string()),
                    _ => models.push(name.to_string()),
                }
            }
        }
    }
    models.sort();
    gates.sort();
    policies.sort();
    let mut out = String::new();
    for (konst, what, names) in [
        ("SHIPPED_MODELS", "forecasting model", &models),
        ("SHIPPED_GATES", "advisor gate", &gates),
        ("SHIPPED_POLICIES", "learned teammate", &policies),
    ] {
        writeln!(
            out,
            "/// (name, ONNX bytes, card text, golden text) of each shipped {what}.\n\
             #[allow(dead_code)]\n\
             pub const {konst}: &[(&str, &[u8], &str, &str)] = &["
        )
        .unwrap();
        for name in names {
            let p = |suffix: &str| {
                format!(
                    "{:?}",
                    dir.join(format!("{name}{suffix}")).display().to_string()
                )
            };
            writeln!(
                out,
                "    ({name:?}, include_bytes!({}), include_str!({}), include_str!({})),",
                p(".onnx"),
                p(".json"),
                p(".golden.json")
            )
            .unwrap();
        }
        out.push_str("];\n");
    }
    let dest = Path::new(&std::env::var("OUT_DIR").unwrap()).join("shipped_models.rs");
    std::fs::write(dest, out).unwrap();
}
