//! The projected final score against the time left, from the forecaster.
//!
//! Every [`PROJECTION_EVERY_STEPS`] of mission time (the first at 3:00
//! elapsed), the rule asks its [`Projector`] for the final score the team
//! is heading for, from the forecasting windows so far, and tells all three
//! players where that leaves them: the projection and its band against the
//! mission's maximum, and where in the building (west, middle or east wing,
//! by thirds of its width) most of the victims not yet evacuated lie. It is
//! information for people, so it carries no directive. Without a projector,
//! or when the projector fails, it says nothing.

use crate::advisor::{Candidate, InterventionType, Projection, Projector, Rule};
use crate::features::mission_step;
use crate::grid::{GridSim, HZ, Phase, VictimState};
use crate::trial::AdvisorContext;

/// Mission time between projections (3 min: often enough to steer by,
/// seldom enough not to become noise; five in a 15-minute mission).
pub const PROJECTION_EVERY_STEPS: u32 = 180 * HZ;

/// Projected scores are rounded to this many points (a regular victim's
/// worth: the forecaster is not more precise than that).
pub const ROUND_POINTS: f32 = 10.0;

#[derive(Debug)]
pub struct ProjectionRule {
    projector: Option<Box<dyn Projector>>,
}

impl ProjectionRule {
    /// A rule that projects with `projector` (`None`: it never proposes).
    pub fn new(projector: Option<Box<dyn Projector>>) -> ProjectionRule {
        ProjectionRule { projector }
    }
}

/// The building's wings, west to east.
const WINGS: [&str; 3] = ["west", "middle", "east"];

/// Victims not yet evacuated per wing: (regular, critical), west to east.
/// A carried victim is where its carrier is.
fn remaining_by_wing(sim: &GridSim) -> [(u32, u32); 3] {
    let b = sim.building();
    let cols = (0..b.len() as u32)
        .filter(|&c| b.cell(c).walkable())
        .map(|c| b.row_col(c).1);
    let (lo, hi) = cols.fold((usize::MAX, 0), |(lo, hi), c| (lo.min(c), hi.max(c)));
    let extent = hi.saturating_sub(lo) + 1;
    let mut out = [(0, 0); 3];
    for v in sim.victims() {
        if v.state == VictimState::Evacuated {
            continue;
        }
        let cell = v.cell.or_else(|| {
            v.carried_by
                .and_then(|a| sim.agents().get(a as usize))
                .map(|a| a.cell)
        });
        let Some(cell) = cell else { continue };
        let col = b.row_col(cell).1.saturating_sub(lo);
        let wing = (3 * col / extent).min(2);
        if v.victim_type.is_critical() {
            out[wing].1 += 1;
        } else {
            out[wing].0 += 1;
        }
    }
    out
}

/// "6 regular victims are", "1 critical and 2 regular victims are".
fn victims_phrase(regular: u32, critical: u32) -> String {
    let noun = |n: u32| if n == 1 { "victim is" } else { "victims are" };
    match (regular, critical) {
        (r, 0) => format!("{r} regular {}", noun(r)),
        (0, c) => format!("{c} critical {}", noun(c)),
        (r, c) => format!("{c} critical and {r} regular {}", noun(r + c)),
    }
}

/// A score rounded to [`ROUND_POINTS`] and kept between what the team has
/// and the maximum.
fn shown(x: f32, score: u32, max: u32) -> u32 {
    let r = ((x / ROUND_POINTS).round() * ROUND_POINTS).max(0.0) as u32;
    r.clamp(score, max.max(score))
}

impl Rule for ProjectionRule {
    fn kind(&self) -> InterventionType {
        InterventionType::Projection
    }

    fn check(&mut self, ctx: &AdvisorContext<'_>) -> Vec<Candidate> {
        let sim = ctx.sim;
        let Some(projector) = self.projector.as_mut() else {
            return Vec::new();
        };
        let Some(k) = mission_step(sim) else {
            return Vec::new();
        };
        if sim.phase() != Phase::Mission || k % PROJECTION_EVERY_STEPS != 0 {
            return Vec::new();
        }
        let Ok(Projection { score, low, high }) = projector.project(ctx.windows) else {
            return Vec::new();
        };
        if !(score.is_finite() && low.is_finite() && high.is_finite()) {
            return Vec::new();
        }
        let (now, max) = (sim.score(), sim.mission().max_score());
        let (s, lo, hi) = (
            shown(score, now, max),
            shown(low.min(score), now, max),
            shown(high.max(score), now, max),
        );
        let wings = remaining_by_wing(sim);
        let (wing, &(regular, critical)) = wings
            .iter()
            .enumerate()
            .max_by_key(|&(i, &(r, c))| (r + c, std::cmp::Reverse(i)))
            .expect("three wings");
        let rest = if regular + critical == 0 {
            "every victim has been evacuated".to_string()
        } else {
            format!(
                "{} still in the {} wing",
                victims_phrase(regular, critical),
                WINGS[wing]
            )
        };
        let minute = k / (60 * HZ);
        vec![Candidate {
            kind: InterventionType::Projection,
            receivers: (0..sim.agents().len()).collect(),
            subject: minute,
            content: format!(
                "At this pace the team reaches about {s} of {max} ({lo}–{hi}); {rest}."
            ),
            explanation: format!(
                "projection at mission minute {minute} from {} windows: {score:.1} \
                 ({low:.1} to {high:.1}), score now {now}",
                ctx.windows.len()
            ),
            directive: None,
        }]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::advisor::rules::testing::Harness;
    use crate::features::FeatureRow;
    use crate::grid::Dir;
    use std::sync::{Arc, Mutex};

    const MAP: [&str; 4] = [
        "##############",
        "#A..........B#",
        "#..........AC#",
        "##############",
    ];

    /// A projector that answers the same every time and notes how many
    /// windows it was given.
    #[derive(Debug)]
    struct Fixed {
        answer: Result<Projection, String>,
        calls: Arc<Mutex<Vec<usize>>>,
    }

    impl Projector for Fixed {
        fn project(&mut self, windows: &[FeatureRow]) -> Result<Projection, String> {
            self.calls.lock().unwrap().push(windows.len());
            self.answer.clone()
        }
    }

    fn rule(answer: Result<Projection, String>) -> (ProjectionRule, Arc<Mutex<Vec<usize>>>) {
        let calls = Arc::new(Mutex::new(Vec::new()));
        let p = Fixed {
            answer,
            calls: calls.clone(),
        };
        (ProjectionRule::new(Some(Box::new(p))), calls)
    }

    fn harness() -> Harness {
        let mut h = Harness::new(&MAP);
        h.poses([(1, 4, Dir::East), (2, 5, Dir::East), (1, 8, Dir::East)]);
        h
    }

    const ANSWER: Projection = Projection {
        score: 43.0,
        low: 21.0,
        high: 66.0,
    };

    #[test]
    fn projects_every_three_minutes_to_everyone() {
        let mut h = harness();
        let (mut rule, calls) = rule(Ok(ANSWER));
        assert!(h.idle(PROJECTION_EVERY_STEPS - 1, &mut rule).is_empty());
        assert!(calls.lock().unwrap().is_empty(), "asked only at its times");
        let got = h.idle(1, &mut rule);
        assert_eq!(got.len(), 1, "{got:?}");
        let c = &got[0];
        assert_eq!(c.receivers, vec![0, 1, 2]);
        assert_eq!(c.subject, 3);
        assert_eq!(c.directive, None);
        assert_eq!(
            c.content,
            "At this pace the team reaches about 40 of 80 (20–70); 1 critical and 2 regular \
             victims are still in the east wing."
        );
        let got = h.idle(PROJECTION_EVERY_STEPS, &mut rule);
        assert_eq!(got.len(), 1, "{got:?}");
        assert_eq!(got[0].subject, 6);
        // 10 s windows: 18 by 3:00, 36 by 6:00.
        assert_eq!(*calls.lock().unwrap(), vec![18, 36]);
    }

    #[test]
    fn quiet_without_a_projector_or_when_it_fails() {
        let mut h = harness();
        let mut none = ProjectionRule::new(None);
        let (mut failing, calls) = rule(Err("no model".to_string()));
        for _ in 0..PROJECTION_EVERY_STEPS {
            h.step([crate::grid::Action::Still; 3]);
            assert!(h.check(&mut none).is_empty());
            assert!(h.check(&mut failing).is_empty());
        }
        assert_eq!(*calls.lock().unwrap(), vec![18]);
    }

    #[test]
    fn no_projection_once_the_mission_is_over() {
        let config = crate::grid::GridConfig {
            planning: false,
            mission_steps: Some(PROJECTION_EVERY_STEPS),
            features: crate::grid::Features::none(),
            ..crate::grid::GridConfig::default()
        };
        let mut h = Harness::with_config(&MAP, config);
        let (mut rule, calls) = rule(Ok(ANSWER));
        assert!(h.idle(PROJECTION_EVERY_STEPS, &mut rule).is_empty());
        assert!(h.sim.done());
        assert!(calls.lock().unwrap().is_empty());
    }

    #[test]
    fn the_band_stays_between_the_score_and_the_maximum() {
        assert_eq!(shown(-12.0, 0, 80), 0);
        assert_eq!(shown(96.0, 0, 80), 80);
        assert_eq!(shown(14.0, 30, 80), 30);
        assert_eq!(shown(44.9, 0, 80), 40);
        assert_eq!(victims_phrase(1, 0), "1 regular victim is");
        assert_eq!(victims_phrase(0, 2), "2 critical victims are");
    }
}
