//! A fixed seed and a fixed action script give the same final state hash in
//! wasm (`wasm-pack test --headless --chrome web`) as natively (`cargo test -p
//! usar-web`): both assert the committed constant below.

use usar_core::grid::{
    Action, AgentInput, GridConfig, GridSim, MarkerCommand, MarkerKind, N_AGENTS,
};

/// `state_hash` after [`script`] (committed fixture; change only with the simulator).
const FINAL_STATE_HASH: u64 = 0x30c0_a0de_4000_e4b4;
const FINAL_SCORE: u32 = 0;

/// Runs seed 11 on the top-left region for 200 steps with a scripted team:
/// a linear congruential sequence over the eight basic actions, plus a marker.
fn script() -> (u64, u32, u32) {
    let config = GridConfig {
        region: "top-left".into(),
        planning: false,
        mission_steps: Some(200),
        ..GridConfig::default()
    };
    let mut sim = GridSim::new(config, 11).expect("the top-left scenario");
    let mut x: u64 = 0x2545_f491_4f6c_dd1d;
    while !sim.done() {
        let inputs: [AgentInput; N_AGENTS] = std::array::from_fn(|i| {
            x = x
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let k = ((x >> 33) % Action::BASIC.len() as u64) as usize;
            AgentInput {
                action: Action::BASIC[k],
                marker: (sim.step_count() == 5 + i as u32)
                    .then_some(MarkerCommand::Place(MarkerKind::Sos)),
            }
        });
        sim.step(&inputs);
    }
    (sim.state_hash(), sim.score(), sim.step_count())
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn fixed_script_gives_the_committed_state_hash() {
    let (hash, score, steps) = script();
    assert_eq!(steps, 200);
    assert_eq!(
        (format!("{hash:#018x}"), score),
        (format!("{FINAL_STATE_HASH:#018x}"), FINAL_SCORE),
        "final state differs from the committed fixture"
    );
}
