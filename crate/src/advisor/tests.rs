//! The engine's gate: what it delivers and what it holds back, and why.

use super::rules::CriticalWaiting;
use super::rules::testing::Harness;
use super::{Engine, GATE_INPUTS, Gate};
use crate::grid::{Action, Dir, HZ, N_AGENTS};
use crate::trial::{Advice, Advisor, AdvisorContext};

const MAP: [&str; 5] = [
    "##########",
    "#C.......#",
    "#........#",
    "#........#",
    "##########",
];

/// A gate that expects `gain` from everything, or is not ready.
#[derive(Debug)]
struct Fixed {
    gain: f32,
    ready: Result<(), String>,
}

impl Gate for Fixed {
    fn expected_gain(&mut self, _: &[f32; GATE_INPUTS]) -> Result<f32, String> {
        Ok(self.gain)
    }

    fn ready(&self) -> Result<(), String> {
        self.ready.clone()
    }
}

/// The medic waits alone at a critical victim until the rule proposes;
/// returns everything the engine said.
fn advise(engine: &mut Engine) -> Vec<Advice> {
    let mut h = Harness::new(&MAP);
    h.poses([(1, 2, Dir::West), (3, 5, Dir::North), (3, 8, Dir::North)]);
    let mut out = Vec::new();
    // The rule asks after 10 s of waiting.
    for _ in 0..12 * HZ {
        h.step([Action::Still; N_AGENTS]);
        let ctx = AdvisorContext {
            sim: &h.sim,
            windows: h.features.windows(),
            features: h.features.latest(),
            players: &h.players,
            board: None,
            events: h.sim.events(),
            chat: &h.chat,
        };
        out.extend(engine.advise(&ctx));
    }
    out
}

fn gated(gain: f32, ready: Result<(), String>) -> Engine {
    Engine::new(vec![Box::new(CriticalWaiting::default())]).gated(Box::new(Fixed { gain, ready }))
}

#[test]
fn a_gate_that_is_not_ready_holds_everything_back_with_its_own_reason() {
    let mut e = gated(5.0, Err("the model is not loaded yet".into()));
    let got = advise(&mut e);
    assert_eq!(got.len(), 1, "said once, not every tick: {got:?}");
    assert_eq!(
        got[0].withheld.as_deref(),
        Some("the model is not loaded yet")
    );
    assert_eq!(e.counts().withheld, 1);
    assert_eq!(e.counts().delivered, 0);
}

#[test]
fn a_ready_gate_delivers_what_it_expects_to_help_and_holds_back_the_rest() {
    let mut e = gated(5.0, Ok(()));
    let got = advise(&mut e);
    assert_eq!(got.len(), 1);
    assert_eq!(got[0].withheld, None);
    assert_eq!(got[0].kind, "critical_waiting");
    let mut e = gated(-1.0, Ok(()));
    let got = advise(&mut e);
    assert_eq!(
        got[0].withheld.as_deref(),
        Some("the model expects -1.0 M1 from it")
    );
}
