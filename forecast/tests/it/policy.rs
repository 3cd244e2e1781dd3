//! The learned teammates of `static/models/` in tract against onnxruntime:
//! every shipped teammate's golden logits reproduced to 1e-4 of their
//! scale, natively and in headless Chromium; the cards and inputs the
//! runtime refuses; and the model playing a whole trial's seats.

use serde::Deserialize;
use std::sync::Arc;
use usar_core::agents::learned::N_ACTIONS;
use usar_core::grid::N_AGENTS;
use usar_core::grid::layout::CHANNELS;
use usar_core::log::{Data, parse_log, replay};
use usar_core::trial::{LogSpec, Seat, Trial, TrialConfig};
use usar_forecast::{ForecastError, GOLDEN_TOLERANCE, PolicyModel, golden_error};

include!(concat!(env!("OUT_DIR"), "/shipped_models.rs"));

#[derive(Deserialize)]
struct Golden {
    input: Vec<f32>,
    output: Vec<f32>,
}

fn shipped() -> (PolicyModel, &'static str, &'static [u8], &'static str) {
    let names: Vec<&str> = SHIPPED_POLICIES.iter().map(|m| m.0).collect();
    assert_eq!(names, ["teammate-grid-top-left"]);
    let (name, onnx, card, golden) = SHIPPED_POLICIES[0];
    let model = PolicyModel::from_bytes(onnx, card).unwrap_or_else(|e| panic!("{name}: {e}"));
    (model, golden, onnx, card)
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn shipped_teammates_match_onnxruntime() {
    let (model, golden, _, _) = shipped();
    let g: Golden = serde_json::from_str(golden).unwrap();
    let (rows, cols) = model.card().grid();
    let len = rows * cols * CHANNELS;
    assert_eq!(
        g.input.len() % len,
        0,
        "golden input is not whole observations"
    );
    let n = g.input.len() / len;
    assert!(n >= 8, "{n} golden observations");
    assert_eq!(g.output.len(), n * N_ACTIONS);
    let mut got = Vec::new();
    for obs in g.input.chunks_exact(len) {
        got.extend(model.logits(obs).unwrap());
    }
    let error = golden_error(&got, &g.output);
    assert!(
        error <= GOLDEN_TOLERANCE,
        "tract differs from onnxruntime by {error:.2e} of the logits' scale"
    );
}

fn card_with(card: &str, edit: impl FnOnce(&mut serde_json::Value)) -> String {
    let mut v: serde_json::Value = serde_json::from_str(card).unwrap();
    edit(&mut v);
    v.to_string()
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn cards_for_other_observations_or_actions_are_refused_by_field() {
    let (model, _, onnx, card) = shipped();
    let refused = |text: String| match PolicyModel::from_bytes(onnx, &text) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("accepted {text}"),
    };
    let e = refused(card_with(card, |v| v["kind"] = "gate".into()));
    assert!(e.contains("`kind`"), "{e}");
    let e = refused(card_with(card, |v| {
        v["output"]["actions"].as_array_mut().unwrap().swap(0, 1);
    }));
    assert!(e.contains("output.actions"), "{e}");
    let e = refused(card_with(card, |v| v["map"]["grid"][0] = 18.into()));
    assert!(e.contains("input.shape"), "{e}");
    let e = refused(card_with(card, |v| {
        v["training"]["config"]["region"] = "attic".into();
    }));
    assert!(e.contains("training.config"), "{e}");
    let e = refused(card_with(card, |v| {
        v["map"].as_object_mut().unwrap().remove("grid");
    }));
    assert!(e.contains("map"), "{e}");
    // A graph for another grid than its card's: the model says so.
    let e = match PolicyModel::from_bytes(&onnx[..onnx.len() / 2], card) {
        Err(e) => e,
        Ok(_) => panic!("half a model loaded"),
    };
    assert!(matches!(e, ForecastError::Model(_)), "{e}");
    // Observations of the wrong length or with NaN are refused, not run.
    let (rows, cols) = model.card().grid();
    let e = model.logits(&vec![0.0; rows * cols]).unwrap_err();
    assert!(matches!(e, ForecastError::InputLength { .. }), "{e}");
    let mut obs = vec![0.0; rows * cols * CHANNELS];
    obs[7] = f32::NAN;
    assert!(matches!(
        model.logits(&obs).unwrap_err(),
        ForecastError::NonFinite { .. }
    ));
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn the_shipped_teammate_plays_beside_a_person_and_its_log_replays() {
    let (model, _, _, _) = shipped();
    let mut grid = model.grid_config().clone();
    grid.mission_steps = Some(120);
    let policy = Arc::new(model);
    let seats = [Seat::human("ada"), Seat::Learned, Seat::Learned];
    let log = LogSpec {
        trial_id: "learned".into(),
        source: "usar-test".into(),
        start_unix_ms: 0,
    };
    let tc = TrialConfig::new(grid, 17, seats)
        .with_policy(policy)
        .logged(log);
    let mut trial = Trial::new(tc).unwrap();
    let mut text = String::new();
    let mut moves = 0;
    for m in trial.take_lines() {
        text += &(m.to_line() + "\n");
    }
    while !trial.done() {
        let r = trial.step(&[None; N_AGENTS], 0).unwrap();
        moves += r.inputs[1..]
            .iter()
            .filter(|i| i.action != usar_core::grid::Action::Still)
            .count();
        for m in r.lines {
            text += &(m.to_line() + "\n");
        }
    }
    assert!(moves > 0, "the model's seats never acted");
    let lines = parse_log(&text).unwrap();
    let Some(Data::TrialStart(start)) = lines.first().map(|m| &m.data) else {
        panic!("no trial start");
    };
    assert_eq!(start.players[1].participant_id, "learned-engineer-1");
    assert_eq!(replay(&lines).unwrap().state_hash, trial.sim().state_hash());
}
