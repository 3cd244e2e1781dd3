//! What a participant's HUD shows, built from their [`PlayerFrame`] and the
//! public building plan only (pure Rust, tested natively; the solo page
//! writes it into the DOM).
//!
//! Taking nothing but the frame is the point: the HUD cannot show what the
//! participant may not know. During a blackout the frame carries no markers,
//! so neither does the HUD.

use usar_core::grid::Phase;
use usar_core::map::{Building, CellIdx};
use usar_core::trial::PlayerFrame;

use crate::scene;

/// The HUD of one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Hud {
    /// The phase's name (`#status[data-phase]`).
    pub phase: &'static str,
    /// Steps taken (`#status[data-step]`).
    pub step: u32,
    /// Phase, stage countdown and blackout, as `#status` shows them.
    pub status: String,
    pub blackout: bool,
    pub score: u32,
    /// The participant's cell as (row, column), and the direction they face.
    pub row_col: (usize, usize),
    pub dir: &'static str,
    /// What the participant carries, as their role may know it.
    pub carried: &'static str,
    /// Markers on the shared map as the frame shows it, and how many are the
    /// participant's own (both 0 during a blackout).
    pub markers: usize,
    pub mine: usize,
    /// The participant's newest marker on the shared map.
    pub newest_mine: Option<CellIdx>,
    /// Victims evacuated, per type A, B, C (the end screen).
    pub evacuated: [u32; 3],
}

impl Hud {
    /// The HUD of frame `f` on the plan `plan`.
    pub fn from_frame(f: &PlayerFrame, plan: &Building) -> Hud {
        let phase = scene::phase_name(f.phase);
        let mut status = format!("{phase} {}", scene::countdown(f.stage_steps_left()));
        if f.blackout {
            status.push_str(" (blackout)");
        }
        let (markers, mine) = f.marker_counts();
        let own = f.seat + 1;
        let newest_mine = f
            .obs
            .markers
            .iter()
            .rev()
            .find(|&&(_, code)| code >> 4 == own)
            .map(|&(c, _)| c);
        Hud {
            phase,
            step: f.step,
            status,
            blackout: f.blackout,
            score: f.score,
            row_col: plan.row_col(f.cell),
            dir: ["north", "east", "south", "west"][f.dir as usize],
            carried: carried_text(f.carrying),
            markers,
            mine,
            newest_mine,
            evacuated: [f.evacuated.a, f.evacuated.b, f.evacuated.c],
        }
    }

    /// The marker count as `#markers` shows it.
    pub fn markers_text(&self) -> String {
        if self.blackout {
            "hidden (blackout)".to_string()
        } else {
            format!("{} ({} yours)", self.markers, self.mine)
        }
    }

    pub fn ended(&self) -> bool {
        self.phase == scene::phase_name(Phase::Ended)
    }
}

/// The role's one-line card, as ASIST's role briefings gave it.
pub fn role_card(role: usar_core::role::Role) -> &'static str {
    use usar_core::role::Role;
    match role {
        Role::Medic => {
            "stabilizes victims with Space (a critical one needs a second player within 2 m), \
             is the only one who sees victims' types, can carry any regular victim (E)"
        }
        Role::Engineer => {
            "clears rubble with Space, one block a press; slower on foot; \
             carries stabilized victims (E)"
        }
        Role::Transporter => {
            "fastest, and not slowed by a victim; hears victims behind doors on the purple \
             signal plates (one beep regular, two critical); carries stabilized victims (E)"
        }
    }
}

/// How many victims of each type (A, B, C) `mission` has: public, as the
/// briefing tells the participant.
pub fn victim_totals(mission: &usar_core::map::Mission) -> [u32; 3] {
    let mut totals = [0u32; 3];
    for v in &mission.victims {
        totals[v.victim_type.index()] += 1;
    }
    totals
}

/// Victims evacuated by type, out of the mission's when known:
/// "A 1/10 · B 0/10 · C 0/15".
pub fn evacuated_text(evacuated: [u32; 3], totals: Option<[u32; 3]>) -> String {
    let part = |k: usize, l: &str| match totals {
        Some(t) => format!("{l} {}/{}", evacuated[k], t[k]),
        None => format!("{l} {}", evacuated[k]),
    };
    format!("{} · {} · {}", part(0, "A"), part(1, "B"), part(2, "C"))
}

/// The beeps and on-screen cue of a signal reading: how many beeps (0 for
/// no victim), its result's name (`#cue[data-result]`) and the cue's text,
/// naming the rooms the plate reports on.
pub fn signal_cue(
    result: usar_core::grid::SignalResult,
    rooms: &[usar_core::map::AreaIdx],
    plan: &Building,
) -> (u32, &'static str, String) {
    use usar_core::grid::SignalResult as S;
    let names: Vec<&str> = rooms
        .iter()
        .filter_map(|&a| plan.areas.get(a as usize))
        .map(|a| scene::short_name(&a.name))
        .collect();
    let where_ = if names.is_empty() {
        "in the room".to_string()
    } else {
        format!("in {}", names.join(", "))
    };
    match result {
        S::NoVictim => (0, "no_victim", format!("Signal: no victim {where_}")),
        S::RegularVictim => (
            1,
            "regular_victim",
            format!("Signal (beep): regular victim {where_}"),
        ),
        S::CriticalVictim => (
            2,
            "critical_victim",
            format!("Signal (beep beep): critical victim {where_}"),
        ),
    }
}

/// A carried victim's description from its victim code
/// (`usar_core::grid::victim_code`), or "nothing".
pub fn carried_text(code: Option<u8>) -> &'static str {
    match code {
        None => "nothing",
        Some(1 | 4) => "victim A (abrasion)",
        Some(2 | 5) => "victim B (bone damage)",
        Some(3 | 6) => "victim C (critical)",
        Some(7) => "regular victim (A or B)",
        Some(_) => "stabilized victim",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{self, Memory};
    use usar_core::catalog::Catalog;
    use usar_core::grid::{AgentInput, GridConfig, MarkerCommand, MarkerKind};
    use usar_core::trial::{Seat, Trial, TrialConfig};

    /// Hosted play's HUD: the totals of the region the server says the
    /// team plays, and the rules of its config (not the defaults).
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn totals_and_rules_come_from_the_region_and_config_played() {
        let catalog = Catalog::shared();
        let full = catalog.scenario("saturn-a", "full").unwrap();
        let part = catalog.scenario("saturn-a", "top-left").unwrap();
        let (tf, tp) = (victim_totals(&full.mission), victim_totals(&part.mission));
        assert_eq!(tf.iter().sum::<u32>() as usize, full.mission.victims.len());
        assert_eq!(tp.iter().sum::<u32>() as usize, part.mission.victims.len());
        assert!(
            tp.iter().sum::<u32>() < tf.iter().sum::<u32>(),
            "{tp:?} {tf:?}"
        );
        assert_eq!(
            evacuated_text([1, 0, 0], Some(tp)),
            format!("A 1/{} · B 0/{} · C 0/{}", tp[0], tp[1], tp[2])
        );
        let config = GridConfig {
            critical_radius: 3,
            triage_toggles: 4,
            ..GridConfig::default()
        };
        let r = crate::target::Rules::of_mission(&config, &full.mission);
        assert_eq!((r.critical_radius, r.triage_toggles), (3, 4));
        assert_eq!(r.critical_players, full.mission.critical_players);
        assert_eq!(
            (r.regular_points, r.critical_points),
            (full.mission.points.regular, full.mission.points.critical)
        );
    }

    fn plan(config: &GridConfig) -> Building {
        Catalog::shared()
            .plan(&config.mission, &config.region)
            .unwrap()
            .building
    }

    /// A trial where seat 0 has placed a marker during planning; the other
    /// seats are people who do nothing (no AI: the test stays fast).
    fn with_a_marker(config: GridConfig) -> Trial {
        let seats = [Seat::human("you"), Seat::human("b"), Seat::human("c")];
        let mut t = Trial::new(TrialConfig::new(config, 3, seats)).unwrap();
        let place = AgentInput {
            marker: Some(MarkerCommand::Place(MarkerKind::Sos)),
            ..Default::default()
        };
        // Facing a wall refuses the marker: turn until one is placed.
        for _ in 0..4 {
            t.step(&[Some(place), None, None], 0).unwrap();
            if !t.sim().marker_cells().is_empty() {
                break;
            }
            let turn = AgentInput {
                action: usar_core::grid::Action::TurnRight,
                ..Default::default()
            };
            t.step(&[Some(turn), None, None], 0).unwrap();
        }
        assert_eq!(t.sim().marker_cells().len(), 1, "no marker was placed");
        t
    }

    #[test]
    fn the_hud_shows_the_frames_markers() {
        let config = GridConfig::default();
        let plan = plan(&config);
        let mut t = with_a_marker(config);
        let f = t.frame(0).unwrap();
        let hud = Hud::from_frame(&f, &plan);
        assert_eq!((hud.markers, hud.mine), (1, 1));
        assert_eq!(hud.newest_mine, Some(t.sim().marker_cells()[0]));
        assert_eq!(hud.markers_text(), "1 (1 yours)");
        assert_eq!(hud.phase, "planning");
        assert_eq!(hud.row_col, plan.row_col(t.sim().agents()[0].cell));
        assert_eq!(hud.carried, "nothing");
        assert!(!hud.blackout && !hud.ended());
    }

    /// Saturn D goes dark 540 s into the mission: the simulator still holds
    /// the marker, but the frame (and so the HUD) does not show it.
    #[test]
    fn during_a_blackout_the_hud_shows_no_markers() {
        let config = GridConfig {
            mission: "saturn-d".into(),
            ..GridConfig::default()
        };
        let plan = plan(&config);
        let mut t = with_a_marker(config);
        while !t.sim().blackout() {
            assert!(!t.done(), "the mission ended without a blackout");
            t.step(&[None, None, None], 0).unwrap();
        }
        let f = t.frame(0).unwrap();
        assert!(f.blackout);
        let hud = Hud::from_frame(&f, &plan);
        assert_eq!(t.sim().marker_cells().len(), 1, "the marker is still there");
        assert_eq!((hud.markers, hud.mine, hud.newest_mine), (0, 0, None));
        assert_eq!((hud.markers, hud.mine), f.marker_counts());
        assert!(hud.blackout);
        assert!(hud.status.ends_with("(blackout)"), "{}", hud.status);
        assert_eq!(hud.markers_text(), "hidden (blackout)");
        // The map shows no marker either.
        let mut mem = Memory::new(&plan, t.sim().config().roles);
        mem.update(&f);
        let mut boxes = Vec::new();
        scene::map(&plan, &mem, &f, &mut boxes);
        let marker_tiles = boxes.iter().filter(|b| b.size[0] == 0.7).count();
        assert_eq!(marker_tiles, 0);
    }

    /// The HUD and both views are a function of the frame alone: a frame that
    /// went through JSON (as a server would send it) gives the same picture,
    /// with no simulator on the receiving side.
    #[test]
    fn a_frame_from_the_wire_draws_the_same() {
        let config = GridConfig::default();
        let plan = plan(&config);
        let roles = config.roles;
        let mut t = with_a_marker(config);
        let f = t.frame(0).unwrap();
        let wire: PlayerFrame = serde_json::from_str(&serde_json::to_string(&f).unwrap()).unwrap();
        let draw = |f: &PlayerFrame| {
            let mut mem = Memory::new(&plan, roles);
            mem.update(f);
            let (mut fp, mut map) = (Vec::new(), Vec::new());
            scene::first_person(&mem, f, &mut fp);
            scene::map(&plan, &mem, f, &mut map);
            (Hud::from_frame(f, &plan), fp, map)
        };
        let (hud, fp, map) = draw(&f);
        assert!(!fp.is_empty() && map.len() > fp.len() / 4);
        assert_eq!(draw(&wire), (hud, fp, map));
    }

    #[test]
    fn evacuations_and_signal_cues() {
        assert_eq!(
            evacuated_text([1, 0, 2], Some([10, 10, 15])),
            "A 1/10 · B 0/10 · C 2/15"
        );
        assert_eq!(evacuated_text([1, 0, 2], None), "A 1 · B 0 · C 2");
        let plan = plan(&GridConfig::default());
        let (n, r, text) = signal_cue(usar_core::grid::SignalResult::CriticalVictim, &[], &plan);
        assert_eq!((n, r), (2, "critical_victim"));
        assert!(text.contains("critical victim"), "{text}");
        assert_eq!(
            signal_cue(usar_core::grid::SignalResult::RegularVictim, &[], &plan).0,
            1
        );
        for role in usar_core::role::Role::ALL {
            assert!(!role_card(role).is_empty());
        }
    }

    #[test]
    fn carried_victims_as_the_role_knows_them() {
        assert_eq!(carried_text(None), "nothing");
        assert_eq!(carried_text(Some(3)), "victim C (critical)");
        assert_eq!(carried_text(Some(7)), "regular victim (A or B)");
        assert_eq!(carried_text(Some(8)), "stabilized victim");
    }
}
