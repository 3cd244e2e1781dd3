//! What to draw, as coloured boxes: the first-person view and the top-down map.
//!
//! Pure Rust (no GPU), so it is tested natively.
//!
//! A participant's views ([`first_person`], [`map`]) are built from a
//! [`PlayerFrame`] (what the participant may know now) plus the page's
//! [`Memory`] of earlier frames and the public building plan, never from the
//! simulator: nothing the participant cannot see reaches the GPU, and a page
//! fed frames by a server draws with the same code. Only the spectator's map
//! ([`watch_map`]) and the event ticker read the whole `GridSim`.

use usar_core::grid::layout::{AGENT, CARRIED, CHANNELS, MARKER, OBJECT, STATE, object};
use usar_core::grid::{GridSim, HZ, N_AGENTS, Phase, encode_cell};
use usar_core::map::{Building, Cell, CellIdx};
use usar_core::role::Role;
use usar_core::trial::PlayerFrame;

/// One box: centre, full size, colour (linear RGB + unused alpha).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Instance {
    pub center: [f32; 3],
    pub size: [f32; 3],
    pub color: [f32; 4],
}

pub const INSTANCE_FLOATS: usize = 10;

impl Instance {
    pub fn write(&self, out: &mut Vec<u8>) {
        for v in self.center.iter().chain(&self.size).chain(&self.color) {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
}

pub const WALL_HEIGHT: f32 = 3.0;
pub const EYE_HEIGHT: f32 = 1.6;

pub const WALL: [f32; 3] = [0.80, 0.74, 0.62];
pub const FLOOR: [f32; 3] = [0.30, 0.34, 0.40];
pub const SKY: [f64; 3] = [0.02, 0.02, 0.04];
const REMEMBERED_FLOOR: [f32; 3] = [0.16, 0.17, 0.19];
const TALL_FURNITURE: [f32; 3] = [0.45, 0.30, 0.20];
const LOW_FURNITURE: [f32; 3] = [0.55, 0.42, 0.28];
const GLASS: [f32; 3] = [0.55, 0.75, 0.85];
const DOOR: [f32; 3] = [0.50, 0.32, 0.15];
const RUBBLE: [f32; 3] = [0.45, 0.42, 0.40];
const THREAT: [f32; 3] = [0.55, 0.05, 0.05];
const SIGNAL: [f32; 3] = [0.55, 0.25, 0.65];

/// Colour of a role (agent code 1 medic, 2 engineer, 3 transporter): red, blue, green.
pub fn role_colour(code: u8) -> [f32; 3] {
    match code {
        1 => [0.90, 0.15, 0.15],
        2 => [0.20, 0.40, 0.95],
        3 => [0.15, 0.80, 0.25],
        _ => [1.0, 1.0, 1.0],
    }
}

/// Colour of a role.
pub fn colour_of(role: Role) -> [f32; 3] {
    role_colour(role as u8 + 1)
}

/// Colour of a marker code (kind in the low 4 bits, placing seat + 1 in the
/// high 4): the placer's role, from the seats' roles `roles`.
pub fn marker_colour(roles: &[Role; N_AGENTS], code: u8) -> [f32; 3] {
    match ((code >> 4) as usize).checked_sub(1) {
        Some(seat) if seat < N_AGENTS => colour_of(roles[seat]),
        _ => role_colour(0),
    }
}

/// Colour of a victim code (see [`usar_core::grid::victim_code`]).
pub fn victim_colour(code: u8) -> [f32; 3] {
    match code {
        1 => [0.98, 0.85, 0.15], // A abrasion
        2 => [0.98, 0.50, 0.10], // B bone damage
        3 => [0.95, 0.10, 0.60], // C critical
        7 => [0.95, 0.95, 0.95], // regular, type unknown to this role
        // Stabilized: teal, tinted with the type's colour when this role
        // knows it (the medic, under task-based visibility).
        4 => [0.59, 0.85, 0.48],
        5 => [0.59, 0.68, 0.45],
        6 => [0.58, 0.48, 0.70],
        8 => [0.20, 0.85, 0.80], // stabilized, type unknown to this role
        _ => [1.0, 0.0, 1.0],
    }
}

fn zone_colour(t: u8) -> [f32; 3] {
    let v = victim_colour(t);
    [v[0] * 0.45, v[1] * 0.45, v[2] * 0.45]
}

fn rgba(c: [f32; 3]) -> [f32; 4] {
    [c[0], c[1], c[2], 1.0]
}

fn grey(c: [f32; 3]) -> [f32; 3] {
    let l = 0.3 * c[0] + 0.59 * c[1] + 0.11 * c[2];
    let g = 0.15 + 0.45 * l;
    [g, g, g]
}

/// What a page remembers of a participant's earlier frames: the object code
/// of each cell when last seen (0 never), whether it is in view now, and the
/// pose before the last step (for smooth camera motion); plus the public
/// facts of the trial it was made for (plan width, every seat's role).
#[derive(Clone, Debug)]
pub struct Memory {
    pub width: usize,
    /// The role of every seat (public: the team is introduced at the start).
    pub roles: [Role; N_AGENTS],
    pub last: Vec<[u8; 2]>,
    pub in_view: Vec<bool>,
    /// Cell and direction index of the frame before the latest one.
    pub prev_pose: (CellIdx, u8),
    /// Cell and direction index of the latest frame.
    pub pose: (CellIdx, u8),
    view_list: Vec<CellIdx>,
    seen_frame: bool,
}

impl Memory {
    pub fn new(b: &Building, roles: [Role; N_AGENTS]) -> Memory {
        Memory {
            width: b.width,
            roles,
            last: vec![[0, 0]; b.len()],
            in_view: vec![false; b.len()],
            prev_pose: (0, 0),
            pose: (0, 0),
            view_list: Vec::new(),
            seen_frame: false,
        }
    }

    /// Takes in the next frame: what is in view now, and the pose.
    pub fn update(&mut self, f: &PlayerFrame) {
        let pose = (f.cell, f.dir as u8);
        self.prev_pose = if self.seen_frame { self.pose } else { pose };
        self.pose = pose;
        self.seen_frame = true;
        for &c in &self.view_list {
            self.in_view[c as usize] = false;
        }
        self.view_list.clear();
        let o = &f.obs;
        for (&c, e) in o.cells.iter().zip(&o.contents) {
            self.last[c as usize] = [e[OBJECT], e[STATE]];
            self.in_view[c as usize] = true;
            self.view_list.push(c);
        }
    }

    /// Restores what was seen before a reconnection (a server's
    /// `ServerMsg::Recall`: the object and state channels of each cell when
    /// last seen). Cells outside the plan are ignored; nothing is in view
    /// until the next frame.
    pub fn recall(&mut self, cells: &[(CellIdx, [u8; 2])]) {
        for &(c, v) in cells {
            if let Some(slot) = self.last.get_mut(c as usize) {
                *slot = v;
            }
        }
    }

    pub fn seen_cells(&self) -> usize {
        self.last.iter().filter(|l| l[0] != 0).count()
    }
}

fn cell_xz(width: usize, c: CellIdx) -> (f32, f32) {
    let (r, col) = (c as usize / width, c as usize % width);
    (col as f32 + 0.5, r as f32 + 0.5)
}

fn block(x: f32, z: f32, y0: f32, h: f32, s: f32, c: [f32; 3]) -> Instance {
    Instance {
        center: [x, y0 + h / 2.0, z],
        size: [s, h, s],
        color: rgba(c),
    }
}

fn push_static(out: &mut Vec<Instance>, x: f32, z: f32, obj: u8, floor: [f32; 3]) {
    match obj {
        object::WALL => out.push(block(x, z, 0.0, WALL_HEIGHT, 1.0, WALL)),
        object::TALL_FURNITURE => out.push(block(x, z, 0.0, 2.2, 0.9, TALL_FURNITURE)),
        object::LOW_FURNITURE => {
            out.push(block(x, z, -0.1, 0.1, 1.0, floor));
            out.push(block(x, z, 0.0, 0.8, 0.9, LOW_FURNITURE));
        }
        object::GLASS => out.push(block(x, z, 0.0, WALL_HEIGHT, 0.35, GLASS)),
        object::DOOR => out.push(block(x, z, -0.1, 0.1, 1.0, DOOR)),
        _ => out.push(block(x, z, -0.1, 0.1, 1.0, floor)),
    }
}

/// Boxes of the first-person view from the participant's frame `f` (what is
/// in view now) and its memory (static cells seen earlier, drawn dimmed).
pub fn first_person(mem: &Memory, f: &PlayerFrame, out: &mut Vec<Instance>) {
    out.clear();
    let w = mem.width;
    let o = &f.obs;
    // Remembered static structure outside the current view.
    for (k, l) in mem.last.iter().enumerate() {
        if l[0] == 0 || mem.in_view[k] {
            continue;
        }
        let (x, z) = cell_xz(w, k as CellIdx);
        match l[0] {
            object::WALL | object::TALL_FURNITURE | object::GLASS | object::DOOR => {
                push_static(out, x, z, l[0], REMEMBERED_FLOOR)
            }
            _ => out.push(block(x, z, -0.1, 0.1, 1.0, REMEMBERED_FLOOR)),
        }
    }
    for (&c, e) in o.cells.iter().zip(&o.contents) {
        let (x, z) = cell_xz(w, c);
        push_cell(out, &mem.roles, x, z, e, c == f.cell);
    }
    // Markers are on the shared map even outside the view; in 3D only those in view.
    for &(c, m) in &o.markers {
        if mem.in_view[c as usize] {
            let (x, z) = cell_xz(w, c);
            out.push(block(x, z, 0.0, 0.06, 0.5, marker_colour(&mem.roles, m)));
        }
    }
}

fn push_cell(
    out: &mut Vec<Instance>,
    roles: &[Role; N_AGENTS],
    x: f32,
    z: f32,
    e: &[u8; CHANNELS],
    is_me: bool,
) {
    match e[OBJECT] {
        object::RUBBLE => {
            out.push(block(x, z, -0.1, 0.1, 1.0, FLOOR));
            let h = e[STATE].clamp(1, 3) as f32;
            out.push(block(x, z, 0.0, h, 1.0, RUBBLE));
        }
        object::VICTIM => {
            out.push(block(x, z, -0.1, 0.1, 1.0, FLOOR));
            out.push(block(x, z, 0.0, 0.45, 0.8, victim_colour(e[STATE])));
        }
        object::ZONE => out.push(block(x, z, -0.1, 0.12, 1.0, zone_colour(e[STATE]))),
        object::THREAT_PLATE => {
            out.push(block(x, z, -0.1, 0.1, 1.0, FLOOR));
            out.push(block(x, z, 0.0, 0.05, 0.8, THREAT));
        }
        object::SIGNAL_PLATE => {
            out.push(block(x, z, -0.1, 0.1, 1.0, FLOOR));
            out.push(block(x, z, 0.0, 0.05, 0.8, SIGNAL));
        }
        o => push_static(out, x, z, o, FLOOR),
    }
    if e[AGENT] != 0 && !is_me {
        out.push(block(x, z, 0.0, 1.8, 0.6, role_colour(e[AGENT])));
        if e[CARRIED] != 0 {
            out.push(block(x, z, 1.8, 0.3, 0.5, victim_colour(e[CARRIED])));
        }
    }
    if e[MARKER] != 0 {
        out.push(block(x, z, 0.0, 0.06, 0.5, marker_colour(roles, e[MARKER])));
    }
}

/// Layers of the map (drawn top-down, higher = on top).
const L_PLAN: f32 = 0.0;
const L_SEEN: f32 = 0.1;
const L_MARK: f32 = 0.2;
const L_SELF: f32 = 0.3;
/// Size of a teammate's tile on the map.
pub const TEAMMATE_TILE: f32 = 1.2;

fn tile(x: f32, z: f32, layer: f32, s: f32, c: [f32; 3]) -> Instance {
    Instance {
        center: [x, layer, z],
        size: [s, 0.01, s],
        color: rgba(c),
    }
}

/// Boxes of the top-down map: the building plan `b`, what the participant
/// has seen (greyed when out of view), the markers of the shared map in the
/// frame `f` (coloured by their placer's role), the teammates in view now
/// (the frame's agent channel, in their role's colour) and the
/// participant's pose.
pub fn map(b: &Building, mem: &Memory, f: &PlayerFrame, out: &mut Vec<Instance>) {
    out.clear();
    let w = b.width;
    for (k, &cell) in b.cells().iter().enumerate() {
        let (x, z) = cell_xz(w, k as CellIdx);
        let l = mem.last[k];
        if l[0] != 0 {
            let c = match l[0] {
                object::WALL => WALL,
                object::TALL_FURNITURE => TALL_FURNITURE,
                object::LOW_FURNITURE => LOW_FURNITURE,
                object::GLASS => GLASS,
                object::DOOR => DOOR,
                object::RUBBLE => RUBBLE,
                object::VICTIM => victim_colour(l[1]),
                object::ZONE => zone_colour(l[1]),
                object::THREAT_PLATE => THREAT,
                object::SIGNAL_PLATE => SIGNAL,
                _ => FLOOR,
            };
            let c = if mem.in_view[k] { c } else { grey(c) };
            out.push(tile(x, z, L_SEEN, 1.0, c));
        } else if matches!(cell, Cell::Wall | Cell::TallFurniture | Cell::Glass) {
            out.push(tile(x, z, L_PLAN, 1.0, [0.26, 0.26, 0.30]));
        }
    }
    for &(c, m) in &f.obs.markers {
        let (x, z) = cell_xz(w, c);
        out.push(tile(x, z, L_MARK, 0.7, marker_colour(&mem.roles, m)));
    }
    for (&c, e) in f.obs.cells.iter().zip(&f.obs.contents) {
        if e[AGENT] != 0 && c != f.cell {
            let (x, z) = cell_xz(w, c);
            out.push(tile(x, z, L_SELF, TEAMMATE_TILE, role_colour(e[AGENT])));
        }
    }
    let (x, z) = cell_xz(w, f.cell);
    let (dr, dc) = f.dir.delta();
    out.push(tile(x, z, L_SELF, 1.6, [1.0, 1.0, 1.0]));
    out.push(tile(
        x + dc as f32 * 1.3,
        z + dr as f32 * 1.3,
        L_SELF,
        1.0,
        colour_of(f.role),
    ));
}

/// Room labels for the dynamic map: (name, x, z) at the centroid of each
/// room's cells, in cell coordinates (hallways are left unlabelled).
pub fn room_labels(b: &Building) -> Vec<(String, f32, f32)> {
    use usar_core::map::AreaKind;
    let mut sum = vec![(0.0f64, 0.0f64, 0u32); b.areas.len()];
    for k in 0..b.len() {
        let a = b.area_of(k as CellIdx) as usize;
        if let Some(s) = sum.get_mut(a)
            && b.cell(k as CellIdx).walkable()
        {
            let (x, z) = cell_xz(b.width, k as CellIdx);
            *s = (s.0 + x as f64, s.1 + z as f64, s.2 + 1);
        }
    }
    b.areas
        .iter()
        .zip(sum)
        .filter(|(a, s)| a.kind != AreaKind::Hallway && s.2 > 0 && !a.name.is_empty())
        .map(|(a, s)| {
            (
                a.name.clone(),
                (s.0 / s.2 as f64) as f32,
                (s.1 / s.2 as f64) as f32,
            )
        })
        .collect()
}

/// A room's label on the small map: its code (`C7` of `C7 Room 104`) when
/// the name starts with one, else the whole name.
pub fn short_name(name: &str) -> &str {
    let first = name.split(' ').next().unwrap_or(name);
    let letters = first.chars().take_while(|c| c.is_ascii_uppercase()).count();
    let is_code = (1..=2).contains(&letters)
        && first.len() > letters
        && first[letters..]
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_digit())
        && first.chars().all(|c| c.is_ascii_alphanumeric());
    if is_code { first } else { name }
}

/// Tint of an agent's field of view on the spectator map (role code as in [`role_colour`]).
pub fn fov_tint(base: [f32; 3], role_code: u8) -> [f32; 3] {
    let r = role_colour(role_code);
    [0, 1, 2].map(|k| base[k] * 0.45 + r[k] * 0.55)
}

/// The spectator's map: the whole building with its true contents, every
/// marker, all agents, and the cells each agent sees tinted by its role.
/// `views[i]` are the cells agent `i` sees.
pub fn watch_map(sim: &GridSim, views: &[&[CellIdx]], out: &mut Vec<Instance>) {
    out.clear();
    let b = sim.building();
    let roles: [Role; N_AGENTS] = std::array::from_fn(|i| sim.agents()[i].role);
    let w = b.width;
    // Cells seen by someone: tint with the first viewer's role (agent order).
    let mut seen_by = vec![0u8; b.len()];
    for (i, cells) in views.iter().enumerate() {
        let code = sim.agents()[i].role as u8 + 1;
        for &c in cells.iter() {
            if seen_by[c as usize] == 0 {
                seen_by[c as usize] = code;
            }
        }
    }
    for (k, &seen) in seen_by.iter().enumerate() {
        let c = k as CellIdx;
        let (x, z) = cell_xz(w, c);
        let e = encode_cell(sim, c, None);
        let col = match e[OBJECT] {
            object::WALL => WALL,
            object::TALL_FURNITURE => TALL_FURNITURE,
            object::LOW_FURNITURE => LOW_FURNITURE,
            object::GLASS => GLASS,
            object::DOOR => DOOR,
            object::RUBBLE => RUBBLE,
            object::VICTIM => victim_colour(e[STATE]),
            object::ZONE => zone_colour(e[STATE]),
            object::THREAT_PLATE => THREAT,
            object::SIGNAL_PLATE => SIGNAL,
            _ => FLOOR,
        };
        let col = match seen {
            0 => col,
            r => fov_tint(col, r),
        };
        out.push(tile(x, z, L_PLAN, 1.0, col));
        if e[MARKER] != 0 {
            out.push(tile(
                x,
                z,
                L_MARK,
                0.6,
                grey(marker_colour(&roles, e[MARKER])),
            ));
        }
    }
    for a in sim.agents() {
        let (x, z) = cell_xz(w, a.cell);
        let (dr, dc) = a.dir.delta();
        let rc = role_colour(a.role as u8 + 1);
        out.push(tile(x, z, L_SELF, 2.0, [1.0, 1.0, 1.0]));
        out.push(tile(x, z, L_SELF + 0.01, 1.4, rc));
        out.push(tile(
            x + dc as f32 * 1.4,
            z + dr as f32 * 1.4,
            L_SELF,
            0.9,
            rc,
        ));
    }
}

/// The phase's name as `#status` publishes it (`data-phase`).
pub fn phase_name(phase: Phase) -> &'static str {
    match phase {
        Phase::Planning => "planning",
        Phase::Mission => "mission",
        Phase::Ended => "ended",
    }
}

/// Steps left in the current stage (planning, or the whole mission) of the
/// spectator's simulator (a participant's page uses
/// [`PlayerFrame::stage_steps_left`]).
pub fn stage_steps_left(sim: &GridSim) -> u32 {
    let step = sim.step_count();
    match sim.phase() {
        Phase::Planning => sim.planning_steps().saturating_sub(step),
        _ => sim.total_steps().saturating_sub(step),
    }
}

/// `steps_left` steps as a countdown, "m:ss".
pub fn countdown(steps_left: u32) -> String {
    let left = steps_left / HZ;
    format!("{}:{:02}", left / 60, left % 60)
}

/// One line of the spectator's event ticker (`None` for events not worth a line).
pub fn event_text(sim: &GridSim, e: &usar_core::grid::Event) -> Option<String> {
    use usar_core::grid::EventKind as K;
    let who = e
        .agent
        .and_then(|a| sim.agents().get(a as usize))
        .map_or("—", |a| a.role.name());
    let t = |v: usar_core::map::VictimType| match v.index() {
        0 => "A",
        1 => "B",
        _ => "C",
    };
    let room = {
        let b = sim.building();
        let a = b.area_of(e.cell) as usize;
        b.areas
            .get(a)
            .map_or(String::new(), |a| format!(" in {}", a.name))
    };
    Some(match &e.kind {
        K::PhaseChanged { phase } => format!("phase: {phase:?}").to_lowercase(),
        K::RubbleCleared { remaining } => format!("{who} cleared rubble{room} ({remaining} left)"),
        K::TriageProgress { .. } | K::Refused { .. } => return None,
        K::VictimStabilized { victim_type, .. } => {
            format!("{who} stabilized a {} victim{room}", t(*victim_type))
        }
        K::VictimPickedUp { victim_type, .. } => {
            format!("{who} picked up a {} victim{room}", t(*victim_type))
        }
        K::VictimDropped { victim_type, .. } => {
            format!("{who} put down a {} victim{room}", t(*victim_type))
        }
        K::VictimEvacuated {
            victim_type,
            success,
            points,
            ..
        } => {
            if *success {
                format!("{who} evacuated a {} victim (+{points})", t(*victim_type))
            } else {
                format!(
                    "{who} brought a {} victim to the wrong zone",
                    t(*victim_type)
                )
            }
        }
        K::VictimSwapped { victim_type, .. } => {
            format!(
                "{who} swapped places with a {} victim{room}",
                t(*victim_type)
            )
        }
        K::VictimHandedOver { to, .. } => {
            let to = sim
                .agents()
                .get(*to as usize)
                .map_or("?", |a| a.role.name());
            format!("{who} handed a victim to {to}")
        }
        K::MarkerPlaced { marker } => format!("{who} placed a {marker:?} marker{room}"),
        K::MarkerRemoved { marker, .. } => format!("{who} removed a {marker:?} marker{room}"),
        K::Collapse { cells, .. } => format!("{who} triggered a collapse{room} ({cells} cells)"),
        K::Signal { result, .. } => format!("{who} read a signal{room}: {result:?}"),
        K::RubbleFell { cells } => format!("rubble fell ({cells} cells)"),
        K::BlackoutStarted => "blackout started".to_string(),
        K::BlackoutEnded => "blackout ended".to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use usar_core::grid::GridConfig;
    use usar_core::trial::{Seat, Trial, TrialConfig};

    /// The frame of seat 0 of a fresh trial on the default mission.
    fn first_frame() -> (Trial, PlayerFrame) {
        let seats = [Seat::human("you"), Seat::human("b"), Seat::human("c")];
        let mut t = Trial::new(TrialConfig::new(GridConfig::default(), 1, seats)).unwrap();
        let f = t.frame(0).unwrap();
        (t, f)
    }

    #[test]
    fn first_person_draws_only_what_is_observed() {
        let (t, f) = first_frame();
        let b = t.sim().building();
        let mut mem = Memory::new(b, t.sim().config().roles);
        mem.update(&f);
        let mut boxes = Vec::new();
        first_person(&mem, &f, &mut boxes);
        assert!(!boxes.is_empty());
        let w = b.width as f32;
        // Every box lies on an observed cell.
        for i in &boxes {
            let c = (i.center[2].floor() * w + i.center[0].floor()) as CellIdx;
            assert!(
                f.obs.cells.contains(&c),
                "box outside the view at {:?}",
                i.center
            );
        }
        map(b, &mem, &f, &mut boxes);
        assert!(boxes.len() > f.obs.cells.len());
    }

    #[test]
    fn memory_keeps_the_previous_pose() {
        let (t, mut f) = first_frame();
        let mut mem = Memory::new(t.sim().building(), t.sim().config().roles);
        mem.update(&f);
        assert_eq!(mem.prev_pose, mem.pose, "no earlier frame: no motion");
        let start = f.cell;
        f.cell += 1;
        mem.update(&f);
        assert_eq!((mem.prev_pose.0, mem.pose.0), (start, start + 1));
    }

    #[test]
    fn recall_restores_what_was_seen_and_ignores_foreign_cells() {
        let (t, f) = first_frame();
        let b = t.sim().building();
        let mut seen = Memory::new(b, t.sim().config().roles);
        seen.update(&f);
        let cells: Vec<(CellIdx, [u8; 2])> = (0..b.len())
            .filter(|&k| seen.last[k][0] != 0)
            .map(|k| (k as CellIdx, seen.last[k]))
            .chain([(CellIdx::MAX, [1, 1])])
            .collect();
        let mut fresh = Memory::new(b, t.sim().config().roles);
        fresh.recall(&cells);
        assert_eq!(fresh.last, seen.last);
        assert_eq!(fresh.seen_cells(), seen.seen_cells());
        assert!(fresh.in_view.iter().all(|&v| !v), "nothing is in view yet");
    }

    #[test]
    fn the_map_shows_teammates_in_view_only() {
        let (t, mut f) = first_frame();
        let b = t.sim().building();
        let mut mem = Memory::new(b, t.sim().config().roles);
        let teammate = |boxes: &[Instance]| {
            boxes
                .iter()
                .filter(|i| i.size[0] == TEAMMATE_TILE)
                .map(|i| (i.center, i.color))
                .collect::<Vec<_>>()
        };
        for e in &mut f.obs.contents {
            e[AGENT] = 0;
        }
        mem.update(&f);
        let mut boxes = Vec::new();
        map(b, &mem, &f, &mut boxes);
        assert!(teammate(&boxes).is_empty());
        // The engineer (agent code 2) stands on the last cell in view.
        let k = f.obs.cells.len() - 1;
        let c = f.obs.cells[k];
        assert_ne!(c, f.cell);
        f.obs.contents[k][AGENT] = 2;
        map(b, &mem, &f, &mut boxes);
        let (x, z) = cell_xz(b.width, c);
        assert_eq!(
            teammate(&boxes),
            [([x, L_SELF, z], rgba(role_colour(2)))],
            "one engineer-coloured tile on its cell"
        );
    }

    #[test]
    fn markers_take_their_placers_role_colour() {
        let roles = [Role::Transporter, Role::Medic, Role::Engineer];
        // Seat 0 (the transporter) placed it.
        assert_eq!(marker_colour(&roles, 0x11), colour_of(Role::Transporter));
        assert_eq!(marker_colour(&roles, 0x32), colour_of(Role::Engineer));
        assert_eq!(marker_colour(&roles, 0x02), role_colour(0));
    }

    #[test]
    fn watch_map_tints_each_agents_view_by_role() {
        let mut sim = GridSim::new(GridConfig::default(), 1).unwrap();
        let views: Vec<Vec<CellIdx>> = (0..3).map(|i| sim.visible(i).to_vec()).collect();
        let refs: Vec<&[CellIdx]> = views.iter().map(|v| v.as_slice()).collect();
        let mut boxes = Vec::new();
        watch_map(&sim, &refs, &mut boxes);
        let b = sim.building();
        assert!(boxes.len() >= b.len() + 9);
        // The plan tile of a cell agent 0 sees (and no earlier agent) is tinted by its role.
        let c = views[0][views[0].len() / 2];
        let code = sim.agents()[0].role as u8 + 1;
        let tile = boxes[c as usize];
        assert_eq!(tile.center[0], (c as usize % b.width) as f32 + 0.5);
        let mut plain = Vec::new();
        watch_map(&sim, &[], &mut plain);
        let p = plain[c as usize].color;
        let want = fov_tint([p[0], p[1], p[2]], code);
        assert_eq!(&tile.color[..3], &want[..]);
        // A cell nobody sees is not tinted.
        let unseen = (0..b.len())
            .find(|&k| {
                views.iter().all(|v| !v.contains(&(k as CellIdx)))
                    && b.cell(k as CellIdx) == Cell::Wall
            })
            .unwrap();
        assert_eq!(&boxes[unseen].color[..3], &WALL[..]);
    }

    #[test]
    fn status_text_counts_down_the_planning_stage() {
        let mut sim = GridSim::new(GridConfig::default(), 1).unwrap();
        assert_eq!(phase_name(sim.phase()), "planning");
        let left = stage_steps_left(&sim);
        assert_eq!(left, sim.planning_steps());
        let secs = left / HZ;
        assert_eq!(countdown(left), format!("{}:{:02}", secs / 60, secs % 60));
        sim.step(&Default::default());
        assert_eq!(stage_steps_left(&sim), left - 1);
        assert_eq!(countdown(61 * HZ), "1:01");
    }

    #[test]
    fn short_room_names() {
        assert_eq!(short_name("C7 Room 104"), "C7");
        assert_eq!(short_name("I2A Storage D"), "I2A");
        assert_eq!(short_name("Security Office"), "Security Office");
        assert_eq!(short_name("North Zone A Abrasion"), "North Zone A Abrasion");
    }

    #[test]
    fn room_labels_are_inside_the_building() {
        let sim = GridSim::new(GridConfig::default(), 1).unwrap();
        let b = sim.building();
        let labels = room_labels(b);
        assert!(labels.len() > 10, "{} labels", labels.len());
        for (name, x, z) in &labels {
            assert!(!name.is_empty());
            assert!(*x > 0.0 && *x < b.width as f32 && *z > 0.0 && *z < b.height as f32);
        }
    }
}
