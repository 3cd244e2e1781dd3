//! The advisor's gate in tract against onnxruntime: the golden outputs of
//! the fixture (`tests/fixtures/gate-fixture.*`, made by
//! `make_gate_fixture.sh`) and of every shipped gate of `static/models/`
//! reproduced to 1e-4 of their scale, natively and in headless Chromium;
//! the cards and inputs it refuses; and its use as the engine's `Gate`.

use serde::Deserialize;
use usar_core::advisor::{GATE_INPUTS, Gate, InterventionType, gate_input, gate_input_names};
use usar_core::features::{FEATURES_VERSION, N_FEATURES};
use usar_core::role::Role;
use usar_forecast::{ForecastError, Forecaster, GOLDEN_TOLERANCE, GateModel, golden_error};

include!(concat!(env!("OUT_DIR"), "/shipped_models.rs"));

const GATE_ONNX: &[u8] = include_bytes!("../fixtures/gate-fixture.onnx");
const GATE_CARD: &str = include_str!("../fixtures/gate-fixture.json");
const GATE_GOLDEN: &str = include_str!("../fixtures/gate-fixture.golden.json");
const FORECAST_ONNX: &[u8] = include_bytes!("../fixtures/fixture.onnx");
const FORECAST_CARD: &str = include_str!("../fixtures/fixture.json");

#[derive(Deserialize)]
struct Golden {
    input: Vec<f32>,
    output: Vec<f32>,
}

fn golden(text: &str) -> (Vec<[f32; GATE_INPUTS]>, Vec<f32>) {
    let g: Golden = serde_json::from_str(text).unwrap();
    let (rows, rest) = g.input.as_chunks::<GATE_INPUTS>();
    assert!(
        rest.is_empty(),
        "golden input is not whole rows of {GATE_INPUTS}"
    );
    assert_eq!(rows.len(), g.output.len(), "one output per golden input");
    assert!(!rows.is_empty());
    (rows.to_vec(), g.output)
}

fn check_golden(name: &str, onnx: &[u8], card: &str, golden_text: &str) {
    let gate = GateModel::from_bytes(onnx, card).unwrap_or_else(|e| panic!("{name}: {e}"));
    let (inputs, want) = golden(golden_text);
    let got: Vec<f32> = inputs
        .iter()
        .map(|x| gate.expected_gain(x).unwrap())
        .collect();
    let error = golden_error(&got, &want);
    assert!(
        error <= GOLDEN_TOLERANCE,
        "{name}: tract differs from onnxruntime by {error:.2e} of the output's scale\n tract {got:?}\n ort {want:?}"
    );
    // The flat entry point (the page's) gives the same numbers.
    for (x, g) in inputs.iter().zip(&got) {
        assert_eq!(gate.expected_gain_flat(x).unwrap(), *g);
    }
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn fixture_gate_matches_onnxruntime() {
    check_golden("gate-fixture", GATE_ONNX, GATE_CARD, GATE_GOLDEN);
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn shipped_gates_match_onnxruntime() {
    // The page and `usar serve --advisor on` (the default) read this one.
    assert!(
        SHIPPED_GATES
            .iter()
            .any(|(name, ..)| *name == "advisor-gate"),
        "static/models/advisor-gate.{{onnx,json,golden.json}} is not shipped"
    );
    for (name, onnx, card, golden) in SHIPPED_GATES {
        check_golden(name, onnx, card, golden);
    }
}

/// The fixture's data has a known truth (`train/advisor/fixture.py`):
/// early in the mission a critical victim waiting is worth about +30 and an
/// unanswered request about −12. The model agrees only if
/// `usar_core::advisor::gate_input` lays the one-hots out as the training
/// data did.
#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn the_gate_reads_the_cores_gate_input() {
    let gate = GateModel::from_bytes(GATE_ONNX, GATE_CARD).unwrap();
    let mut row = [0f32; N_FEATURES];
    row[..6].copy_from_slice(&[-2150.0, 20.0, -2160.0, 10.0, -2140.0, 30.0]);
    row[6] = 0.9; // rooms unvisited
    row[7] = 60.0; // time in seconds
    let gain = |kind, role| gate.expected_gain(&gate_input(&row, kind, role)).unwrap();
    let waiting = gain(InterventionType::CriticalWaiting, Role::Medic);
    let unanswered = gain(InterventionType::UnansweredHelp, Role::Engineer);
    assert!(waiting > 15.0, "critical waiting: {waiting}");
    assert!(unanswered < -5.0, "unanswered help: {unanswered}");
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn the_gate_is_the_engines_gate() {
    let model = GateModel::from_bytes(GATE_ONNX, GATE_CARD).unwrap();
    let (inputs, _) = golden(GATE_GOLDEN);
    let want = model.expected_gain(&inputs[0]).unwrap();
    let mut gate: Box<dyn Gate> = Box::new(model);
    assert_eq!(gate.expected_gain(&inputs[0]), Ok(want));
    let mut nan = inputs[0];
    nan[3] = f32::NAN;
    let e = gate.expected_gain(&nan).unwrap_err();
    assert!(e.contains("column 3"), "{e}");
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn inputs_of_the_wrong_length_or_not_finite_are_errors() {
    let gate = GateModel::from_bytes(GATE_ONNX, GATE_CARD).unwrap();
    for len in [0, GATE_INPUTS - 1, GATE_INPUTS + 1, N_FEATURES] {
        let e = gate.expected_gain_flat(&vec![0.5; len]).unwrap_err();
        assert!(
            matches!(e, ForecastError::InputLength { len: l, expected: GATE_INPUTS } if l == len),
            "{len}: {e}"
        );
        assert!(e.to_string().contains("the gate takes 30"), "{e}");
    }
    let mut x = [0f32; GATE_INPUTS];
    x[7] = f32::INFINITY;
    assert!(matches!(
        gate.expected_gain(&x),
        Err(ForecastError::NonFinite { row: 0, col: 7, .. })
    ));
}

/// The fixture's card with one field replaced.
fn card_with(field: &str, value: serde_json::Value) -> String {
    let mut card: serde_json::Value = serde_json::from_str(GATE_CARD).unwrap();
    let mut target = &mut card;
    let mut parts = field.split('.').peekable();
    while let Some(p) = parts.next() {
        if parts.peek().is_none() {
            target[p] = value;
            break;
        }
        target = &mut target[p];
    }
    card.to_string()
}

fn load_err(onnx: &[u8], card: &str) -> ForecastError {
    GateModel::from_bytes(onnx, card).expect_err("loading should fail")
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn cards_for_other_inputs_are_refused() {
    use serde_json::json;
    let mut swapped = gate_input_names();
    swapped.swap(N_FEATURES, N_FEATURES + 1);
    let mut short = gate_input_names();
    short.pop();
    let (next_version, version) = (
        (FEATURES_VERSION + 1).to_string(),
        FEATURES_VERSION.to_string(),
    );
    let cases = [
        ("n_inputs", json!(29), "n_inputs", "29", "30"),
        (
            "features_version",
            json!(FEATURES_VERSION + 1),
            "features_version",
            next_version.as_str(),
            version.as_str(),
        ),
        (
            "input_names",
            json!(swapped),
            "input_names",
            "\"type_left_behind\" at position 18",
            "\"type_critical_waiting\"",
        ),
        (
            "input_names",
            json!(short),
            "input_names",
            "29 names",
            "30 names",
        ),
        ("kind", json!("long"), "kind", "\"long\"", "\"gate\""),
        (
            "input.shape",
            json!(["batch", 29]),
            "input.shape",
            "[\"batch\", 29]",
            "[batch, 30]",
        ),
        ("output.shape", json!([]), "output.shape", "[]", "[batch]"),
    ];
    for (field, value, named, card_says, expected) in cases {
        let e = load_err(GATE_ONNX, &card_with(field, value));
        assert!(
            matches!(&e, ForecastError::CardMismatch { field, .. } if *field == named),
            "{named}: {e}"
        );
        let text = e.to_string();
        assert!(
            text.contains(named) && text.contains(card_says) && text.contains(expected),
            "{named}: the error should say what the card says and what is expected: {text}"
        );
    }
    // A missing field or one of the wrong type: the error names it.
    let mut card: serde_json::Value = serde_json::from_str(GATE_CARD).unwrap();
    card.as_object_mut().unwrap().remove("n_inputs");
    let e = load_err(GATE_ONNX, &card.to_string());
    assert!(
        matches!(&e, ForecastError::Card(s) if s.contains("n_inputs")),
        "{e}"
    );
    let e = load_err(GATE_ONNX, &card_with("features_version", json!("one")));
    assert!(e.to_string().contains("features_version"), "{e}");
    assert!(matches!(load_err(GATE_ONNX, "{"), ForecastError::Card(_)));
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn models_that_do_not_fit_their_card_are_errors() {
    use serde_json::json;
    let e = load_err(GATE_ONNX, &card_with("input.name", json!("features")));
    assert!(
        matches!(
            e,
            ForecastError::ModelMismatch {
                what: "input name",
                ..
            }
        ),
        "{e}"
    );
    let e = load_err(GATE_ONNX, &card_with("output.name", json!("m1")));
    assert!(
        matches!(
            e,
            ForecastError::ModelMismatch {
                what: "output name",
                ..
            }
        ),
        "{e}"
    );
    // A forecaster's graph under a gate's card, and either card the wrong way round.
    let e = load_err(FORECAST_ONNX, GATE_CARD);
    assert!(matches!(e, ForecastError::ModelMismatch { .. }), "{e}");
    let e = load_err(GATE_ONNX, FORECAST_CARD);
    assert!(matches!(e, ForecastError::Card(_)), "{e}");
    let e = Forecaster::from_bytes(GATE_ONNX, GATE_CARD).unwrap_err();
    assert!(e.to_string().contains("kind"), "{e}");
    for (what, bytes) in [
        ("truncated", &GATE_ONNX[..GATE_ONNX.len() / 2]),
        ("empty", &[][..]),
        ("not onnx", &b"this is not a model"[..]),
    ] {
        let e = load_err(bytes, GATE_CARD);
        assert!(matches!(e, ForecastError::Model(_)), "{what}: {e}");
    }
}

#[cfg(not(target_arch = "wasm32"))]
#[test]
fn from_path_reads_the_card_beside_the_model() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    let gate = GateModel::from_path(&dir.join("gate-fixture.onnx")).unwrap();
    assert_eq!(gate.card().name, "gate-fixture");
    assert_eq!(gate.card().input_names, gate_input_names());
    assert_eq!(gate.card_json(), GATE_CARD);
    let e = GateModel::from_path(&dir.join("no-such-gate.onnx")).unwrap_err();
    assert!(matches!(&e, ForecastError::Read { path, .. } if path.ends_with("no-such-gate.onnx")));
}

/// The page's API: `new WasmGate(bytes, card)` and `expectedGain(x)`.
#[cfg(target_arch = "wasm32")]
#[wasm_bindgen_test::wasm_bindgen_test]
fn wasm_gate_gives_the_golden_gain_and_refuses_a_wrong_length() {
    use usar_forecast::wasm::WasmGate;
    let gate = WasmGate::new(GATE_ONNX, GATE_CARD).unwrap();
    let (inputs, want) = golden(GATE_GOLDEN);
    let got = gate.expected_gain(&inputs[0]).unwrap();
    assert!(
        golden_error(&[got], &want[..1]) <= GOLDEN_TOLERANCE,
        "{got} vs {}",
        want[0]
    );
    assert!(gate.expected_gain(&inputs[0][..GATE_INPUTS - 1]).is_err());
    assert!(gate.expected_gain(&[0.0; GATE_INPUTS + 1]).is_err());
    assert!(WasmGate::new(GATE_ONNX, &card_with("n_inputs", serde_json::json!(31))).is_err());
    assert!(gate.card_json().contains("gate-fixture"));
}
