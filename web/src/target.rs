//! The target line (`#target`): what is in the cell in front of the
//! participant and what Space (toggle) and E (pick up / put down) would do
//! to it, and why the last action did nothing when it did nothing.
//!
//! Pure Rust, from the participant's [`PlayerFrame`], the public plan and
//! the mission's public rules ([`Rules`]) only. The predictions follow
//! `GridSim::toggle` and `GridSim::pick_up` case by case, and the tests
//! check them against the simulator itself: for every victim, rubble pile,
//! zone and door of a mission, in each role, carrying or not, the outcome
//! the line announces is the one the simulator produces.

use usar_core::grid::layout::{AGENT, CHANNELS, OBJECT, STATE, object};
use usar_core::grid::{Action, GridConfig, OwnEvent, Phase, Refusal};
use usar_core::map::{Building, CellIdx};
use usar_core::role::Role;
use usar_core::trial::PlayerFrame;

/// The rules a participant is told before the mission (public).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rules {
    /// Players a critical victim needs around it (the medic included).
    pub critical_players: u32,
    /// Within how many metres of the victim the others must be.
    pub critical_radius: u32,
    /// Presses of Space a triage takes.
    pub triage_toggles: u32,
    pub regular_points: u32,
    pub critical_points: u32,
}

impl Rules {
    /// The rules of a mission run with `config` whose mission needs
    /// `critical_players` at a critical victim.
    pub fn new(config: &GridConfig, critical_players: u32, points: (u32, u32)) -> Rules {
        Rules {
            critical_players,
            critical_radius: config.critical_radius,
            triage_toggles: config.triage_toggles,
            regular_points: points.0,
            critical_points: points.1,
        }
    }
}

impl Rules {
    /// The rules of `mission` run with `config`: the config's radius and
    /// toggles, the mission's players at a critical victim and points (all
    /// public: the participant is told them before the mission).
    pub fn of_mission(config: &GridConfig, mission: &usar_core::map::Mission) -> Rules {
        Rules::new(
            config,
            mission.critical_players,
            (mission.points.regular, mission.points.critical),
        )
    }
}

impl Default for Rules {
    fn default() -> Rules {
        Rules::new(&GridConfig::default(), 2, (10, 50))
    }
}

/// What an action is expected to do.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// It acts.
    Acts,
    /// It does nothing, for this reason.
    Refused(Refusal),
    /// It acts only if a condition the participant cannot see holds (a
    /// second player near a critical victim, out of view; the type of a
    /// victim whose type this role does not know).
    Depends,
}

/// The target line of one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Target {
    /// What is in front (`data-object`): `nothing`, `wall`, `floor`,
    /// `door`, `rubble`, `victim`, `zone`, …
    pub object: &'static str,
    /// What is in front, in words.
    pub what: String,
    pub space: (Outcome, String),
    pub e: (Outcome, String),
}

impl Target {
    /// The whole line as `#target` shows it.
    pub fn text(&self) -> String {
        format!("{} · {} · {}", self.what, self.space.1, self.e.1)
    }
}

/// The cell in front of `cell` facing `dir` (0 north … 3 west) on `plan`.
pub fn facing(plan: &Building, cell: CellIdx, dir: u8) -> Option<CellIdx> {
    let (r, c) = plan.row_col(cell);
    let (dr, dc) = [(-1, 0), (0, 1), (1, 0), (0, -1)][dir as usize & 3];
    let (nr, nc) = (r as i64 + dr, c as i64 + dc);
    if nr < 0 || nc < 0 || nr as usize >= plan.height || nc as usize >= plan.width {
        return None;
    }
    Some(plan.idx(nr as usize, nc as usize))
}

fn type_name(code: u8) -> &'static str {
    match code {
        1 | 4 => "A (abrasion)",
        2 | 5 => "B (bone damage)",
        3 | 6 => "C (critical)",
        7 => "regular (type unknown)",
        _ => "of unknown type",
    }
}

fn zone_letter(t: u8) -> char {
    match t {
        1 => 'A',
        2 => 'B',
        _ => 'C',
    }
}

/// The target line of frame `f` on plan `plan` under `rules`.
pub fn target(f: &PlayerFrame, plan: &Building, rules: &Rules) -> Target {
    let front = facing(plan, f.cell, f.dir as u8);
    let seen: Option<[u8; CHANNELS]> = front.and_then(|c| {
        f.obs
            .cells
            .iter()
            .position(|&o| o == c)
            .map(|k| f.obs.contents[k])
    });
    let Some((c, e)) = front.zip(seen) else {
        let nothing = |k: &str| (Outcome::Refused(Refusal::Nothing), format!("{k}: nothing"));
        return Target {
            object: "nothing",
            what: "Nothing in front".to_string(),
            space: nothing("Space"),
            e: nothing("E"),
        };
    };
    let (object, what) = describe(&e, plan, c);
    if f.phase != Phase::Mission {
        let wait = |k: &str| {
            (
                Outcome::Refused(Refusal::NotAllowed),
                format!("{k}: not before the mission starts (markers 1–8 only)"),
            )
        };
        return Target {
            object,
            what,
            space: wait("Space"),
            e: wait("E"),
        };
    }
    Target {
        object,
        what,
        space: space(f, plan, rules, c, &e),
        e: pick(f, plan, &e),
    }
}

fn describe(e: &[u8; CHANNELS], plan: &Building, c: CellIdx) -> (&'static str, String) {
    let teammate = match e[AGENT] {
        1 => " (the medic stands there)",
        2 => " (the engineer stands there)",
        3 => " (the transporter stands there)",
        _ => "",
    };
    let (object, what) = match e[OBJECT] {
        object::WALL => ("wall", "Wall".to_string()),
        object::TALL_FURNITURE => (
            "furniture",
            "Tall furniture (blocks the way and the view)".to_string(),
        ),
        object::LOW_FURNITURE => ("furniture", "Low furniture (blocks the way)".to_string()),
        object::GLASS => ("glass", "Window (see through, no way through)".to_string()),
        object::DOOR => ("door", "Open door".to_string()),
        object::RUBBLE => ("rubble", format!("Rubble, {} high", e[STATE])),
        object::VICTIM => {
            let state = if matches!(e[STATE], 4..=6 | 8) {
                "stabilized"
            } else {
                "untreated"
            };
            ("victim", format!("Victim {}, {state}", type_name(e[STATE])))
        }
        object::ZONE => (
            "zone",
            format!(
                "Evacuation zone {} (victims of type {0})",
                zone_letter(e[STATE])
            ),
        ),
        object::THREAT_PLATE => (
            "threat",
            "Threat plate: stepping on it collapses the doorway".to_string(),
        ),
        object::SIGNAL_PLATE => (
            "signal",
            "Signal plate (the transporter hears victims in the rooms)".to_string(),
        ),
        _ => match plan.zone_of(c) {
            Some(_) => ("zone", "Evacuation zone".to_string()),
            None => ("floor", "Floor".to_string()),
        },
    };
    (object, format!("{what}{teammate}"))
}

/// The zone type (1 A, 2 B, 3 C) of the facing cell, as seen or on the plan.
fn zone_type(plan: &Building, c: CellIdx, e: &[u8; CHANNELS]) -> Option<u8> {
    if e[OBJECT] == object::ZONE {
        return Some(e[STATE]);
    }
    plan.zone_of(c)
        .map(|z| plan.zones[z].victim_type.index() as u8 + 1)
}

fn space(
    f: &PlayerFrame,
    plan: &Building,
    rules: &Rules,
    c: CellIdx,
    e: &[u8; CHANNELS],
) -> (Outcome, String) {
    use Outcome::*;
    // Evacuation: carrying and facing a zone.
    if let (Some(v), Some(z)) = (f.carrying, zone_type(plan, c, e)) {
        let zl = zone_letter(z);
        let points = |t: u8| {
            if t == 3 {
                rules.critical_points
            } else {
                rules.regular_points
            }
        };
        return match v {
            1..=3 if v != z => (
                Refused(Refusal::WrongZone),
                format!(
                    "Space: wrong zone, this is {zl}; your victim is {}",
                    type_name(v)
                ),
            ),
            1..=3 => (
                Refused(Refusal::Nothing),
                "Space: nothing, the victim must be stabilized first".to_string(),
            ),
            4..=6 if v - 3 != z => (
                Refused(Refusal::WrongZone),
                format!(
                    "Space: wrong zone, this is {zl}; your victim is {}",
                    type_name(v)
                ),
            ),
            4..=6 => (
                Acts,
                format!("Space: evacuate the victim here (+{})", points(z)),
            ),
            7 => (
                Refused(if z == 3 {
                    Refusal::WrongZone
                } else {
                    Refusal::Nothing
                }),
                "Space: nothing, the victim must be stabilized first".to_string(),
            ),
            _ => (
                Depends,
                format!(
                    "Space: evacuate here, scores only if the victim is type {zl} (ask the medic)"
                ),
            ),
        };
    }
    let role = f.role;
    match e[OBJECT] {
        object::RUBBLE if role == Role::Engineer => (
            Acts,
            format!(
                "Space: clear rubble ({} left after)",
                e[STATE].saturating_sub(1)
            ),
        ),
        object::RUBBLE => (
            Refused(Refusal::WrongRole),
            "Space: only the engineer clears rubble".to_string(),
        ),
        object::VICTIM => {
            let code = e[STATE];
            if matches!(code, 4..=6 | 8) {
                return (
                    Refused(Refusal::Nothing),
                    "Space: nothing, already stabilized".to_string(),
                );
            }
            if role != Role::Medic {
                return (
                    Refused(Refusal::WrongRole),
                    "Space: only the medic stabilizes victims".to_string(),
                );
            }
            let presses = if rules.triage_toggles > 1 {
                format!(" ({} presses)", rules.triage_toggles)
            } else {
                String::new()
            };
            if code == 3 {
                let need = rules.critical_players.saturating_sub(1);
                if need == 0 {
                    return (Acts, format!("Space: stabilize critical victim{presses}"));
                }
                let near = teammates_near(f, plan, c, rules.critical_radius);
                let who = if need == 1 {
                    "a second player".to_string()
                } else {
                    format!("{need} more players")
                };
                let r = rules.critical_radius;
                return if near >= need {
                    (
                        Acts,
                        format!(
                            "Space: stabilize critical victim{presses} (teammate within {r} m)"
                        ),
                    )
                } else {
                    (
                        Depends,
                        format!("Space: stabilize critical victim, needs {who} within {r} m"),
                    )
                };
            }
            (Acts, format!("Space: stabilize victim{presses}"))
        }
        _ => (
            Refused(Refusal::Nothing),
            "Space: nothing to do here".to_string(),
        ),
    }
}

/// Teammates the participant sees within `radius` of the victim at `c`.
fn teammates_near(f: &PlayerFrame, plan: &Building, c: CellIdx, radius: u32) -> u32 {
    let (vr, vc) = plan.row_col(c);
    let r2 = (radius * radius) as i64;
    f.obs
        .cells
        .iter()
        .zip(&f.obs.contents)
        .filter(|&(&o, e)| {
            let (r, col) = plan.row_col(o);
            let (dr, dc) = (r as i64 - vr as i64, col as i64 - vc as i64);
            e[AGENT] != 0 && o != f.cell && dr * dr + dc * dc <= r2
        })
        .count() as u32
}

fn pick(f: &PlayerFrame, plan: &Building, e: &[u8; CHANNELS]) -> (Outcome, String) {
    use Outcome::*;
    let front = facing(plan, f.cell, f.dir as u8);
    if f.carrying.is_some() {
        let walkable = front.is_some_and(|c| plan.cell(c).walkable());
        let free =
            walkable && e[AGENT] == 0 && !matches!(e[OBJECT], object::RUBBLE | object::VICTIM);
        return if free {
            (Acts, "E: put the victim down here".to_string())
        } else {
            (
                Refused(Refusal::Nothing),
                "E: no room to put the victim down here".to_string(),
            )
        };
    }
    if e[OBJECT] != object::VICTIM {
        return (
            Refused(Refusal::Nothing),
            "E: nothing to pick up".to_string(),
        );
    }
    match e[STATE] {
        4..=6 | 8 => (Acts, "E: pick up stabilized victim".to_string()),
        3 => (
            Refused(Refusal::WrongRole),
            "E: a critical victim moves only once stabilized".to_string(),
        ),
        _ if f.role == Role::Medic => (Acts, "E: pick up untreated victim".to_string()),
        _ => (
            Refused(Refusal::WrongRole),
            "E: only the medic moves an untreated victim".to_string(),
        ),
    }
}

/// Why the participant's last action did nothing, from the frame's own
/// events (`None` when nothing was refused).
pub fn refusal(f: &PlayerFrame) -> Option<String> {
    f.events.iter().find_map(|e| match e {
        OwnEvent::Refused { action, reason } => Some(refusal_text(*action, *reason)),
        _ => None,
    })
}

/// A refused action, in words.
pub fn refusal_text(action: Action, reason: Refusal) -> String {
    let what = match action {
        Action::Toggle => "Space",
        Action::PickUp => "E",
        Action::Still => "The marker",
        Action::TurnLeft | Action::TurnRight => "Turning",
        Action::Forward1 | Action::Forward2 | Action::Forward3 => "Moving",
        _ => "That",
    };
    let why = match reason {
        Refusal::WrongRole => "your role cannot do that here",
        Refusal::NeedsTeammate => "a critical victim needs a second player nearby",
        Refusal::WrongZone => "wrong zone for this victim's type",
        Refusal::Nothing => "nothing to act on, or no room",
        Refusal::NotAllowed => "not allowed now",
    };
    format!("{what} did nothing: {why}")
}

/// Whether cell `c` of `plan` is one a player can stand on (for tests).
#[cfg(test)]
fn standable(plan: &Building, c: CellIdx) -> bool {
    use usar_core::map::Cell;
    matches!(plan.cell(c), Cell::Floor | Cell::Door)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spectate;
    use usar_core::grid::{AgentInput, Dir, EventKind, GridSim, N_AGENTS};

    fn sim_for(role: Role) -> GridSim {
        let others: Vec<Role> = Role::ALL.into_iter().filter(|&r| r != role).collect();
        let config = GridConfig {
            mission: "training".into(),
            roles: [role, others[0], others[1]],
            ..GridConfig::default()
        };
        GridSim::new(config, 3).unwrap()
    }

    /// What the simulator did with agent 0's `action`: acted or refused.
    fn simulate(sim: &GridSim, action: Action) -> Outcome {
        let mut s = sim.clone();
        let mut inputs = [AgentInput::default(); N_AGENTS];
        inputs[0] = action.into();
        s.step(&inputs);
        s.events()
            .iter()
            .find_map(|e| match e.kind {
                EventKind::Refused { action: a, reason } if e.agent == Some(0) && a == action => {
                    Some(Outcome::Refused(reason))
                }
                _ => None,
            })
            .unwrap_or(Outcome::Acts)
    }

    fn frame(sim: &GridSim) -> PlayerFrame {
        let mut f = PlayerFrame::default();
        let vis = spectate::visibility(sim);
        spectate::agent_frame(sim, &vis, 0, &mut f);
        f
    }

    /// `said` agrees with what the simulator did: the same outcome, or
    /// `Depends` on something out of view.
    fn agrees(said: Outcome, did: Outcome) -> bool {
        said == did || said == Outcome::Depends
    }

    /// Puts agent 0 on each free neighbour of every cell of interest,
    /// facing it, and compares the line with the simulator.
    fn check_all(sim: &mut GridSim, rules: &Rules, checked: &mut usize) {
        let plan = sim.building().clone();
        let interesting: Vec<CellIdx> = (0..plan.len() as CellIdx)
            .filter(|&c| {
                sim.victim_at(c).is_some()
                    || sim.rubble()[c as usize] > 0
                    || sim.zone_type(c).is_some()
                    || plan.cell(c) == usar_core::map::Cell::Door
            })
            .collect();
        for c in interesting {
            for d in 0..4u8 {
                let dir = [Dir::North, Dir::East, Dir::South, Dir::West][d as usize];
                let back = [2u8, 3, 0, 1][d as usize];
                let Some(from) = facing(&plan, c, back) else {
                    continue;
                };
                if !standable(&plan, from) || !sim.enterable(from) {
                    continue;
                }
                let mut s = sim.clone();
                if s.set_agent_pose(0, from, dir).is_err() {
                    continue;
                }
                let f = frame(&s);
                let t = target(&f, &plan, rules);
                for (said, action) in [
                    (t.space.clone(), Action::Toggle),
                    (t.e.clone(), Action::PickUp),
                ] {
                    let did = simulate(&s, action);
                    assert!(
                        agrees(said.0, did),
                        "{:?} at {c} facing {d} as {:?} carrying {:?}: the line says {:?} ({}), the simulator {:?}",
                        action,
                        f.role,
                        f.carrying,
                        said.0,
                        said.1,
                        did
                    );
                    *checked += 1;
                }
            }
        }
    }

    #[test]
    fn the_line_agrees_with_the_simulator_in_every_role() {
        let rules = Rules::default();
        let mut checked = 0;
        for role in Role::ALL {
            let mut sim = sim_for(role);
            check_all(&mut sim, &rules, &mut checked);
        }
        assert!(checked > 200, "{checked} cases");
    }

    /// Carrying (a regular victim the medic picked up untreated, then the
    /// same victim stabilized) in front of every zone, victim and door.
    #[test]
    fn the_line_agrees_with_the_simulator_while_carrying() {
        let rules = Rules::default();
        let mut checked = 0;
        for stabilize in [false, true] {
            let mut sim = sim_for(Role::Medic);
            let plan = sim.building().clone();
            // A regular victim with a free cell beside it.
            let (v, from, dir) = (0..sim.victims().len() as u16)
                .find_map(|v| {
                    let vs = &sim.victims()[v as usize];
                    if vs.victim_type.is_critical() {
                        return None;
                    }
                    let c = vs.cell?;
                    (0..4u8).find_map(|d| {
                        let from = facing(&plan, c, [2u8, 3, 0, 1][d as usize])?;
                        (standable(&plan, from) && sim.enterable(from)).then_some((v, from, d))
                    })
                })
                .unwrap();
            let dir = [Dir::North, Dir::East, Dir::South, Dir::West][dir as usize];
            sim.set_agent_pose(0, from, dir).unwrap();
            let mut inputs = [AgentInput::default(); N_AGENTS];
            if stabilize {
                inputs[0] = Action::Toggle.into();
                for _ in 0..sim.config().triage_toggles {
                    sim.step(&inputs);
                }
            }
            inputs[0] = Action::PickUp.into();
            sim.step(&inputs);
            assert!(sim.agents()[0].carrying == Some(v), "picked up");
            check_all(&mut sim, &rules, &mut checked);
        }
        assert!(checked > 100, "{checked} cases");
    }

    #[test]
    fn the_lines_read_as_the_issue_asks() {
        let mut f = PlayerFrame {
            phase: Phase::Mission,
            role: Role::Medic,
            ..PlayerFrame::default()
        };
        let plan = sim_for(Role::Medic).building().clone();
        // Somewhere in the middle of the plan, facing north.
        f.cell = plan.idx(10, 10);
        let front = facing(&plan, f.cell, 0).unwrap();
        let mut e = [0u8; CHANNELS];
        e[OBJECT] = object::VICTIM;
        e[STATE] = 3;
        f.obs.cells = vec![f.cell, front];
        f.obs.contents = vec![[0; CHANNELS], e];
        let t = target(&f, &plan, &Rules::default());
        assert_eq!(t.object, "victim");
        assert_eq!(
            t.space.1,
            "Space: stabilize critical victim, needs a second player within 2 m"
        );
        f.obs.contents[1][STATE] = 6;
        let t = target(&f, &plan, &Rules::default());
        assert_eq!(t.e.1, "E: pick up stabilized victim");
        f.role = Role::Engineer;
        f.obs.contents[1][STATE] = 7;
        let t = target(&f, &plan, &Rules::default());
        assert_eq!(t.space.1, "Space: only the medic stabilizes victims");
        assert_eq!(
            refusal_text(Action::Toggle, Refusal::WrongZone),
            "Space did nothing: wrong zone for this victim's type"
        );
    }
}
