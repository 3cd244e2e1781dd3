//! What a candidate intervention would change: the same mission continued
//! from the same moment with and without it.
//!
//! The simulator is deterministic and a [`Trial`] can be forked
//! ([`Trial::fork`]), so the effect of an intervention on an AI team is
//! measured, not guessed: each continuation seed reseeds both forks alike
//! (common random numbers), one fork gets the candidate's directive, and the
//! difference of their final scores is the gain. An intervention without a
//! directive, or one addressed only to people, cannot change what an AI team
//! does (advice never touches the simulation), so its gain is exactly zero
//! and nothing is simulated for it. This is what the gate's training data is
//! made of (`usar advisor data`).

use crate::grid::N_AGENTS;
use crate::trial::{Directive, Trial, TrialError};

/// Plays `trial` to the end of its mission (people, if any, stand still);
/// returns the final score.
pub fn play_out(trial: &mut Trial) -> Result<u32, TrialError> {
    while !trial.done() && !trial.stopped() {
        trial.step(&[None; N_AGENTS], 0)?;
    }
    Ok(trial.score())
}

/// The gain in final score of relaying `directive` now, once per seed of
/// `seeds` (with minus without, same seed for both).
pub fn gains(
    trial: &Trial,
    directive: Option<&Directive>,
    seeds: &[u64],
) -> Result<Vec<f32>, TrialError> {
    let mut out = Vec::with_capacity(seeds.len());
    for &seed in seeds {
        let mut with = trial.fork(Some(seed));
        if !directive.is_some_and(|d| with.relay(d)) {
            out.push(0.0);
            continue;
        }
        let mut without = trial.fork(Some(seed));
        let (a, b) = (play_out(&mut with)?, play_out(&mut without)?);
        out.push(a as f32 - b as f32);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::MsgKind;
    use crate::grid::GridConfig;
    use crate::trial::{Seat, TrialConfig};

    fn short_trial() -> Trial {
        let config = GridConfig {
            mission: "saturn-a".to_string(),
            planning: false,
            mission_steps: Some(600),
            ..GridConfig::default()
        };
        let seats = [Seat::Planner, Seat::Planner, Seat::Planner];
        let mut t = Trial::new(TrialConfig::new(config, 11, seats)).unwrap();
        for _ in 0..200 {
            t.step(&[None; N_AGENTS], 0).unwrap();
        }
        t
    }

    #[test]
    fn a_fork_without_reseeding_continues_exactly_as_the_trial() {
        let t = short_trial();
        let mut a = t.fork(None);
        let mut b = t.fork(None);
        let (sa, sb) = (play_out(&mut a).unwrap(), play_out(&mut b).unwrap());
        assert_eq!(sa, sb);
        assert_eq!(a.sim().state_hash(), b.sim().state_hash());
    }

    #[test]
    fn reseeded_forks_are_reproducible_and_differ_between_seeds() {
        let t = short_trial();
        let run = |seed| {
            let mut f = t.fork(Some(seed));
            play_out(&mut f).unwrap();
            f.sim().state_hash()
        };
        assert_eq!(run(3), run(3));
        assert!(
            (1..6).any(|s| run(s) != run(0)),
            "reseeding changed nothing"
        );
    }

    #[test]
    fn advice_without_a_directive_gains_exactly_nothing() {
        let t = short_trial();
        assert_eq!(gains(&t, None, &[1, 2]).unwrap(), vec![0.0, 0.0]);
    }

    #[test]
    fn a_relayed_directive_reaches_the_board_only_for_ai_seats() {
        let t = short_trial();
        let sim = t.sim();
        let victim = sim.victims().iter().find_map(|v| v.cell).unwrap();
        let room = sim.building().area_of(victim);
        let d = Directive {
            on_behalf: 0,
            to: Some(1),
            kind: MsgKind::Gather { victim, room },
        };
        let mut f = t.fork(Some(1));
        assert!(f.relay(&d));
        // Posted now, heard when the agents next begin a step.
        f.step(&[None; N_AGENTS], 0).unwrap();
        f.step(&[None; N_AGENTS], 0).unwrap();
        let board = f.team().unwrap().board();
        assert!(
            board.requests().iter().any(|r| r.msg.kind == d.kind),
            "the request is not on the board"
        );
        // A person's seat is not an AI teammate: nothing is posted.
        let config = GridConfig {
            planning: false,
            ..GridConfig::default()
        };
        let seats = [Seat::Planner, Seat::human("P1"), Seat::Planner];
        let mut h = Trial::new(TrialConfig::new(config, 1, seats)).unwrap();
        assert!(!h.relay(&d));
    }

    #[test]
    fn a_relayed_request_is_cancelled_once_it_no_longer_needs_doing() {
        let t = short_trial();
        let sim = t.sim();
        // A cell with no victim: a Gather there needs nothing.
        let empty = (0..sim.building().len() as u32)
            .find(|&c| sim.enterable(c) && sim.victim_at(c).is_none())
            .unwrap();
        let room = sim.building().area_of(empty);
        let stale = Directive {
            on_behalf: 0,
            to: Some(1),
            kind: MsgKind::Gather {
                victim: empty,
                room,
            },
        };
        let mut f = t.fork(None);
        assert!(f.relay(&stale));
        for _ in 0..3 {
            f.step(&[None; N_AGENTS], 0).unwrap();
        }
        let open = |f: &Trial| {
            f.team()
                .unwrap()
                .board()
                .requests()
                .iter()
                .any(|r| r.msg.kind == stale.kind)
        };
        assert!(!open(&f), "a request for an empty cell stayed open");
        // One that still needs doing stays open until its time is up.
        let victim = sim
            .victims()
            .iter()
            .find(|v| v.state == crate::grid::VictimState::Unstabilized && v.cell.is_some())
            .and_then(|v| v.cell)
            .unwrap();
        let live = Directive {
            on_behalf: 0,
            to: Some(1),
            kind: MsgKind::Gather {
                victim,
                room: sim.building().area_of(victim),
            },
        };
        let mut f = t.fork(None);
        assert!(f.relay(&live));
        for _ in 0..3 {
            f.step(&[None; N_AGENTS], 0).unwrap();
        }
        let still = live.still_needed(f.sim());
        let on_board = f
            .team()
            .unwrap()
            .board()
            .requests()
            .iter()
            .any(|r| r.msg.kind == live.kind);
        assert_eq!(on_board, still);
        for _ in 0..crate::trial::RELAYED_TTL_STEPS {
            if f.done() {
                break;
            }
            f.step(&[None; N_AGENTS], 0).unwrap();
        }
        let on_board = f
            .team()
            .unwrap()
            .board()
            .requests()
            .iter()
            .any(|r| r.msg.kind == live.kind);
        assert!(!on_board, "a relayed request outlived its time");
    }
}
