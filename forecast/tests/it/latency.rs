//! Load time and the latency of one forecast over a full mission (90
//! windows), printed for the fixture and every shipped model, and of one
//! advisor gate decision (one candidate) for the gate fixture and every
//! shipped gate: natively with
//! `cargo test -p usar-forecast --release --test it latency:: -- --nocapture`, in
//! headless Chromium with `wasm-pack test --headless --chrome --release
//! forecast --test it` (the figure the 10 ms budget is about). It only
//! reports; the page measures its own figure in `#perf`.

use usar_forecast::{Forecaster, GATE_INPUTS, GateModel, N_FEATURES, WINDOWS};

include!(concat!(env!("OUT_DIR"), "/shipped_models.rs"));

#[cfg(target_arch = "wasm32")]
fn now_ms() -> f64 {
    web_sys::window().unwrap().performance().unwrap().now()
}

#[cfg(not(target_arch = "wasm32"))]
fn now_ms() -> f64 {
    use std::sync::OnceLock;
    use std::time::Instant;
    static START: OnceLock<Instant> = OnceLock::new();
    START.get_or_init(Instant::now).elapsed().as_secs_f64() * 1e3
}

macro_rules! report {
    ($($t:tt)*) => {
        #[cfg(target_arch = "wasm32")]
        wasm_bindgen_test::console_log!($($t)*);
        #[cfg(not(target_arch = "wasm32"))]
        println!($($t)*);
    };
}

fn measure(name: &str, onnx: &[u8], card: &str) {
    let start = now_ms();
    let f = Forecaster::from_bytes(onnx, card).unwrap();
    let load = now_ms() - start;
    let rows: Vec<[f32; N_FEATURES]> = (0..WINDOWS)
        .map(|w| std::array::from_fn(|c| (w * N_FEATURES + c) as f32 * 0.01))
        .collect();
    f.forecast(&rows).unwrap();
    let mut ms: Vec<f64> = (0..60)
        .map(|_| {
            let t = now_ms();
            std::hint::black_box(f.forecast(&rows).unwrap());
            now_ms() - t
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    report!(
        "forecast latency {name}: load + optimize {load:.1} ms; 90-window forecast median {:.3} ms, p95 {:.3} ms ({} runs)",
        ms[ms.len() / 2],
        ms[ms.len() * 95 / 100],
        ms.len()
    );
}

fn measure_gate(name: &str, onnx: &[u8], card: &str) {
    let start = now_ms();
    let g = GateModel::from_bytes(onnx, card).unwrap();
    let load = now_ms() - start;
    let x: [f32; GATE_INPUTS] = std::array::from_fn(|c| c as f32 * 0.1);
    g.expected_gain(&x).unwrap();
    let mut ms: Vec<f64> = (0..200)
        .map(|_| {
            let t = now_ms();
            std::hint::black_box(g.expected_gain(&x).unwrap());
            now_ms() - t
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    report!(
        "gate latency {name}: load + optimize {load:.1} ms; one candidate median {:.4} ms, p95 {:.4} ms ({} runs)",
        ms[ms.len() / 2],
        ms[ms.len() * 95 / 100],
        ms.len()
    );
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn gate_latency() {
    measure_gate(
        "gate-fixture",
        include_bytes!("../fixtures/gate-fixture.onnx"),
        include_str!("../fixtures/gate-fixture.json"),
    );
    for (name, onnx, card, _) in SHIPPED_GATES {
        measure_gate(name, onnx, card);
    }
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn latency() {
    measure(
        "fixture",
        include_bytes!("../fixtures/fixture.onnx"),
        include_str!("../fixtures/fixture.json"),
    );
    for (name, onnx, card, _) in SHIPPED_MODELS {
        measure(name, onnx, card);
    }
}
