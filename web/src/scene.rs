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

use usar_core::grid::layout::{AGENT, CARRIED, CHANNELS, DIR, MARKER, OBJECT, STATE, object};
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

/// FNV-1a over the bits of the instances' floats (centre, size, colour):
/// the scene tests compare instance buffers by it.
pub fn instances_hash<'a>(boxes: impl IntoIterator<Item = &'a Instance>) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in boxes {
        for v in b.center.iter().chain(&b.size).chain(&b.color) {
            for byte in v.to_bits().to_le_bytes() {
                h ^= byte as u64;
                h = h.wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
    h
}

pub const WALL_HEIGHT: f32 = 3.0;
pub const EYE_HEIGHT: f32 = 1.5;

pub const WALL: [f32; 3] = [0.80, 0.74, 0.62];
pub const FLOOR: [f32; 3] = [0.30, 0.34, 0.40];
pub const SKY: [f64; 3] = [0.055, 0.06, 0.075];
const REMEMBERED_FLOOR: [f32; 3] = [0.16, 0.17, 0.19];
const TALL_FURNITURE: [f32; 3] = [0.45, 0.30, 0.20];
const LOW_FURNITURE: [f32; 3] = [0.55, 0.42, 0.28];
const GLASS: [f32; 3] = [0.55, 0.75, 0.85];
const DOOR: [f32; 3] = [0.50, 0.32, 0.15];
const RUBBLE: [f32; 3] = [0.47, 0.44, 0.41];
const RUBBLE_DARK: [f32; 3] = [0.36, 0.34, 0.32];
const SKIN: [f32; 3] = [0.86, 0.66, 0.52];
const TROUSERS: [f32; 3] = [0.16, 0.17, 0.22];
const SHELF: [f32; 3] = [0.62, 0.48, 0.32];
const GLYPH: [f32; 3] = [0.95, 0.95, 0.90];
const THREAT: [f32; 3] = [0.55, 0.05, 0.05];
const SIGNAL: [f32; 3] = [0.55, 0.25, 0.65];

/// The colours a participant's views use: the standard set, or one that
/// people with red-green colour blindness tell apart (Okabe and Ito's
/// palette: vermillion, blue and yellow for the roles; sky blue, orange and
/// reddish purple for the victim types).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Palette {
    #[default]
    Standard,
    ColourBlind,
}

impl Palette {
    /// `standard` or `cb` (the `palette` config key).
    pub fn parse(s: &str) -> Option<Palette> {
        match s {
            "standard" => Some(Palette::Standard),
            "cb" => Some(Palette::ColourBlind),
            _ => None,
        }
    }

    /// Colour of a role code (1 medic, 2 engineer, 3 transporter).
    pub fn role(self, code: u8) -> [f32; 3] {
        match (self, code) {
            (Palette::ColourBlind, 1) => [0.84, 0.37, 0.0],
            (Palette::ColourBlind, 2) => [0.0, 0.45, 0.70],
            (Palette::ColourBlind, 3) => [0.94, 0.89, 0.26],
            _ => role_colour(code),
        }
    }

    /// Colour of a victim code (see [`victim_colour`]).
    pub fn victim(self, code: u8) -> [f32; 3] {
        match (self, code) {
            (Palette::ColourBlind, 1 | 4) => [0.34, 0.71, 0.91],
            (Palette::ColourBlind, 2 | 5) => [0.90, 0.62, 0.0],
            (Palette::ColourBlind, 3 | 6) => [0.80, 0.47, 0.65],
            (Palette::ColourBlind, 7) => [0.95, 0.95, 0.95],
            (Palette::ColourBlind, 8) => [0.60, 0.60, 0.60],
            _ => victim_colour(code),
        }
    }

    /// Colour of a marker by its placer (see [`marker_colour`]).
    pub fn marker(self, roles: &[Role; N_AGENTS], code: u8) -> [f32; 3] {
        match ((code >> 4) as usize).checked_sub(1) {
            Some(seat) if seat < N_AGENTS => self.role(roles[seat] as u8 + 1),
            _ => role_colour(0),
        }
    }

    /// The floor colour of an evacuation zone of type `t` (1 A, 2 B, 3 C).
    pub fn zone(self, t: u8) -> [f32; 3] {
        let v = self.victim(t);
        [v[0] * 0.55, v[1] * 0.55, v[2] * 0.55]
    }
}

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
    /// The step at which each cell was last seen.
    pub seen_step: Vec<u32>,
    /// The step of the latest frame.
    pub step: u32,
    /// The colours to draw with.
    pub palette: Palette,
    /// Cells of the plan that block the way (walls, tall furniture, glass):
    /// which way a door or a window runs.
    solid: Vec<bool>,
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
            seen_step: vec![0; b.len()],
            step: 0,
            palette: Palette::Standard,
            solid: b
                .cells()
                .iter()
                .map(|c| matches!(c, Cell::Wall | Cell::Glass | Cell::TallFurniture))
                .collect(),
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
        self.step = f.step;
        for &c in &self.view_list {
            self.in_view[c as usize] = false;
        }
        self.view_list.clear();
        let o = &f.obs;
        for (&c, e) in o.cells.iter().zip(&o.contents) {
            self.last[c as usize] = [e[OBJECT], e[STATE]];
            self.seen_step[c as usize] = f.step;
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

    /// Whether a door or window at cell `c` runs north–south (walls east
    /// and west of it) rather than east–west.
    fn runs_north_south(&self, c: CellIdx) -> bool {
        let k = c as usize;
        let solid = |j: Option<usize>| j.and_then(|j| self.solid.get(j)).copied().unwrap_or(false);
        let ew = solid(k.checked_sub(1)) as u8 + solid(Some(k + 1)) as u8;
        let ns = solid(k.checked_sub(self.width)) as u8 + solid(Some(k + self.width)) as u8;
        ew < ns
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

/// A box from its centre and full size.
fn cuboid(center: [f32; 3], size: [f32; 3], c: [f32; 3]) -> Instance {
    Instance {
        center,
        size,
        color: rgba(c),
    }
}

/// An emissive (unshaded) box: cues and glyphs that must read in any light.
fn glow(center: [f32; 3], size: [f32; 3], c: [f32; 3]) -> Instance {
    Instance {
        center,
        size,
        color: [c[0], c[1], c[2], 0.0],
    }
}

/// 3×5 bitmaps of the letters drawn in the world, top row first.
fn glyph_rows(ch: char) -> [u8; 5] {
    match ch {
        'A' => [0b010, 0b101, 0b111, 0b101, 0b101],
        'B' => [0b110, 0b101, 0b110, 0b101, 0b110],
        'C' => [0b011, 0b100, 0b100, 0b100, 0b011],
        'N' => [0b101, 0b111, 0b111, 0b111, 0b101],
        'R' => [0b110, 0b101, 0b110, 0b101, 0b101],
        'X' => [0b101, 0b101, 0b010, 0b101, 0b101],
        'T' => [0b111, 0b010, 0b010, 0b010, 0b010],
        'S' => [0b011, 0b100, 0b010, 0b001, 0b110],
        '!' => [0b010, 0b010, 0b010, 0b000, 0b010],
        '?' => [0b110, 0b001, 0b010, 0b000, 0b010],
        '+' => [0b000, 0b010, 0b111, 0b010, 0b000],
        _ => [0; 5],
    }
}

/// The letter `ch` lying flat centred on `at` (x, height, z), `px` metres a
/// pixel, its top pointing along `dir` (0 north … 3 west: away from a viewer
/// who faces that way, as road markings read).
fn floor_glyph(out: &mut Vec<Instance>, ch: char, at: [f32; 3], px: f32, dir: u8, c: [f32; 3]) {
    let [x, y, z] = at;
    let (fx, fz) = [(0.0, -1.0), (1.0, 0.0), (0.0, 1.0), (-1.0, 0.0)][dir as usize & 3];
    // Right of the reader: forward turned clockwise.
    let (rx, rz) = (-fz, fx);
    for (row, bits) in glyph_rows(ch).iter().enumerate() {
        for col in 0..3 {
            if bits & (0b100 >> col) == 0 {
                continue;
            }
            let u = (col as f32 - 1.0) * px;
            let v = (2.0 - row as f32) * px;
            out.push(glow(
                [x + rx * u + fx * v, y, z + rz * u + fz * v],
                [px * 0.92, 0.01, px * 0.92],
                c,
            ));
        }
    }
}

/// The letter a marker kind shows on its block.
fn marker_letter(code: u8) -> char {
    match code & 0x0f {
        1 => 'A',
        2 => 'B',
        3 => 'N',
        4 => 'R',
        5 => 'C',
        6 => 'X',
        7 => 'T',
        8 => 'S',
        _ => '?',
    }
}

/// A marker block (as the testbed's): a cube in its placer's colour in the
/// cell's north-west corner, the kind's letter on top.
fn push_marker(out: &mut Vec<Instance>, x: f32, z: f32, colour: [f32; 3], code: u8, dir: u8) {
    let (mx, mz) = (x - 0.27, z - 0.27);
    out.push(cuboid([mx, 0.2, mz], [0.4, 0.4, 0.4], colour));
    floor_glyph(out, marker_letter(code), [mx, 0.405, mz], 0.09, dir, GLYPH);
}

fn push_static(
    out: &mut Vec<Instance>,
    mem: &Memory,
    c: CellIdx,
    obj: u8,
    floor: [f32; 3],
    dim: bool,
) {
    let (x, z) = cell_xz(mem.width, c);
    let shade = |col: [f32; 3]| if dim { grey(col) } else { col };
    match obj {
        object::WALL => out.push(block(x, z, 0.0, WALL_HEIGHT, 1.0, shade(WALL))),
        object::TALL_FURNITURE => {
            out.push(block(x, z, 0.0, 2.2, 0.9, shade(TALL_FURNITURE)));
            if !dim {
                // Shelves: a bookcase, not a wall.
                for y in [0.55, 1.1, 1.65] {
                    out.push(cuboid([x, y, z], [0.94, 0.06, 0.94], SHELF));
                }
            }
        }
        object::LOW_FURNITURE => {
            out.push(block(x, z, -0.1, 0.1, 1.0, floor));
            // A table: top and four legs.
            out.push(cuboid(
                [x, 0.76, z],
                [0.92, 0.08, 0.92],
                shade(LOW_FURNITURE),
            ));
            if !dim {
                for (dx, dz) in [(-0.38, -0.38), (0.38, -0.38), (-0.38, 0.38), (0.38, 0.38)] {
                    out.push(cuboid(
                        [x + dx, 0.36, z + dz],
                        [0.08, 0.72, 0.08],
                        TALL_FURNITURE,
                    ));
                }
            }
        }
        object::GLASS => {
            // A window: sill and lintel of wall, a pale pane between.
            let ns = mem.runs_north_south(c);
            let pane = if ns { [0.1, 1.7, 1.0] } else { [1.0, 1.7, 0.1] };
            out.push(block(x, z, 0.0, 0.9, 1.0, shade(WALL)));
            out.push(cuboid([x, 1.75, z], pane, shade(GLASS)));
            out.push(block(x, z, 2.6, 0.4, 1.0, shade(WALL)));
        }
        object::DOOR => {
            // A doorway: wooden threshold, frame posts, lintel above, and the
            // open leaf against one post.
            out.push(block(x, z, -0.1, 0.1, 1.0, shade(DOOR)));
            out.push(block(x, z, 2.3, WALL_HEIGHT - 2.3, 1.0, shade(WALL)));
            if !dim {
                let ns = mem.runs_north_south(c);
                // The posts stand at the ends of the opening, against the
                // walls on either side (north and south of a doorway in a
                // wall that runs north–south).
                let post = |o: f32| {
                    if ns {
                        cuboid([x, 1.15, z + o], [1.0, 2.3, 0.1], DOOR)
                    } else {
                        cuboid([x + o, 1.15, z], [0.1, 2.3, 1.0], DOOR)
                    }
                };
                out.push(post(-0.45));
                out.push(post(0.45));
                // The leaf, swung open against the south (or east) post.
                let leaf = if ns {
                    cuboid([x - 0.2, 1.05, z + 0.36], [0.55, 2.1, 0.06], LOW_FURNITURE)
                } else {
                    cuboid([x + 0.36, 1.05, z - 0.2], [0.06, 2.1, 0.55], LOW_FURNITURE)
                };
                out.push(leaf);
            }
        }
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
        match l[0] {
            object::WALL | object::TALL_FURNITURE | object::GLASS | object::DOOR => {
                push_static(out, mem, k as CellIdx, l[0], REMEMBERED_FLOOR, true)
            }
            _ => {
                let (x, z) = cell_xz(w, k as CellIdx);
                out.push(block(x, z, -0.1, 0.1, 1.0, REMEMBERED_FLOOR))
            }
        }
    }
    let dir = f.dir as u8;
    for (&c, e) in o.cells.iter().zip(&o.contents) {
        push_cell(out, mem, c, e, c == f.cell, dir);
    }
    // Markers are on the shared map even outside the view; in 3D, those on
    // cells the participant has seen (the ones in view are drawn with their cell).
    for &(c, m) in &o.markers {
        let k = c as usize;
        if k < mem.last.len() && mem.last[k][0] != 0 && !mem.in_view[k] {
            let (x, z) = cell_xz(w, c);
            push_marker(out, x, z, grey(mem.palette.marker(&mem.roles, m)), m, dir);
        }
    }
}

/// A victim lying on the floor of (x, z), clothed in the colour of what
/// this role may know of its type: untreated with a red "!" above it,
/// stabilized with a bandage and a green cross.
fn push_victim(out: &mut Vec<Instance>, x: f32, z: f32, code: u8, palette: Palette) {
    let cloth = palette.victim(code);
    let stabilized = matches!(code, 4 | 5 | 6 | 8);
    // Lying east–west within the cell, head west: head, torso, two legs.
    out.push(cuboid([x - 0.36, 0.12, z], [0.2, 0.2, 0.2], SKIN));
    out.push(cuboid([x - 0.05, 0.13, z], [0.42, 0.26, 0.38], cloth));
    out.push(cuboid(
        [x + 0.3, 0.08, z - 0.1],
        [0.3, 0.16, 0.15],
        TROUSERS,
    ));
    out.push(cuboid(
        [x + 0.3, 0.08, z + 0.1],
        [0.3, 0.16, 0.15],
        TROUSERS,
    ));
    if stabilized {
        out.push(cuboid(
            [x - 0.05, 0.14, z],
            [0.12, 0.28, 0.40],
            [0.95, 0.95, 0.95],
        ));
        let g = [0.2, 0.9, 0.3];
        out.push(glow([x, 0.85, z], [0.32, 0.1, 0.1], g));
        out.push(glow([x, 0.85, z], [0.1, 0.32, 0.1], g));
    } else {
        let r = [1.0, 0.2, 0.15];
        out.push(glow([x, 0.95, z], [0.09, 0.26, 0.09], r));
        out.push(glow([x, 0.7, z], [0.09, 0.09, 0.09], r));
    }
}

/// A teammate standing on (x, z), facing direction code `d` (1 north … 4
/// west, 0 unknown), in its role's colour; carrying a victim across the
/// shoulders when `carried` is a victim code.
fn push_teammate(
    out: &mut Vec<Instance>,
    x: f32,
    z: f32,
    colour: [f32; 3],
    d: u8,
    carried: u8,
    palette: Palette,
) {
    // Across the body: east–west for someone facing north or south.
    let across_x = matches!(d, 0 | 1 | 3);
    let sz = |w: f32, h: f32, t: f32| if across_x { [w, h, t] } else { [t, h, w] };
    let at = |u: f32, y: f32| {
        if across_x {
            [x + u, y, z]
        } else {
            [x, y, z + u]
        }
    };
    out.push(cuboid(at(-0.11, 0.42), sz(0.16, 0.84, 0.18), TROUSERS));
    out.push(cuboid(at(0.11, 0.42), sz(0.16, 0.84, 0.18), TROUSERS));
    out.push(cuboid(at(0.0, 1.14), sz(0.46, 0.62, 0.26), colour));
    out.push(cuboid(at(-0.3, 1.12), sz(0.12, 0.6, 0.14), colour));
    out.push(cuboid(at(0.3, 1.12), sz(0.12, 0.6, 0.14), colour));
    out.push(cuboid(at(0.0, 1.6), [0.26, 0.28, 0.26], SKIN));
    if carried != 0 {
        let c = palette.victim(carried);
        out.push(cuboid(at(0.0, 1.52), sz(0.8, 0.22, 0.3), c));
    }
}

fn push_cell(
    out: &mut Vec<Instance>,
    mem: &Memory,
    c: CellIdx,
    e: &[u8; CHANNELS],
    is_me: bool,
    dir: u8,
) {
    let (x, z) = cell_xz(mem.width, c);
    let pal = mem.palette;
    match e[OBJECT] {
        object::RUBBLE => {
            out.push(block(x, z, -0.1, 0.1, 1.0, FLOOR));
            // Stacked blocks of gravel, one per unit of height.
            let h = e[STATE].clamp(1, 3);
            for k in 0..h {
                let col = if k % 2 == 0 { RUBBLE } else { RUBBLE_DARK };
                let j = 0.03 * ((c as usize + k as usize) % 3) as f32;
                out.push(cuboid(
                    [x + j - 0.03, k as f32 * 0.9 + 0.45, z - j + 0.03],
                    [0.94 - j, 0.9, 0.96],
                    col,
                ));
            }
            let top = h as f32 * 0.9;
            out.push(cuboid(
                [x - 0.2, top + 0.08, z + 0.15],
                [0.25, 0.16, 0.22],
                RUBBLE_DARK,
            ));
            out.push(cuboid(
                [x + 0.22, top + 0.06, z - 0.18],
                [0.2, 0.12, 0.2],
                RUBBLE,
            ));
        }
        object::VICTIM => {
            out.push(block(x, z, -0.1, 0.1, 1.0, FLOOR));
            push_victim(out, x, z, e[STATE], pal);
        }
        object::ZONE => {
            out.push(block(x, z, -0.1, 0.1, 1.0, pal.zone(e[STATE])));
            let letter = match e[STATE] {
                1 => 'A',
                2 => 'B',
                _ => 'C',
            };
            floor_glyph(out, letter, [x, 0.006, z], 0.15, dir, GLYPH);
        }
        object::THREAT_PLATE => {
            out.push(block(x, z, -0.1, 0.1, 1.0, FLOOR));
            out.push(block(x, z, 0.0, 0.05, 0.85, THREAT));
            floor_glyph(out, '!', [x, 0.056, z], 0.14, dir, [1.0, 0.85, 0.1]);
        }
        object::SIGNAL_PLATE => {
            out.push(block(x, z, -0.1, 0.1, 1.0, FLOOR));
            out.push(block(x, z, 0.0, 0.05, 0.8, SIGNAL));
            out.push(block(x, z, 0.05, 0.01, 0.4, [0.8, 0.6, 0.95]));
        }
        o => push_static(out, mem, c, o, FLOOR, false),
    }
    if e[AGENT] != 0 && !is_me {
        push_teammate(out, x, z, pal.role(e[AGENT]), e[DIR], e[CARRIED], pal);
    }
    if e[MARKER] != 0 {
        push_marker(out, x, z, pal.marker(&mem.roles, e[MARKER]), e[MARKER], dir);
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
    let pal = mem.palette;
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
                object::VICTIM => pal.victim(l[1]),
                object::ZONE => pal.zone(l[1]),
                object::THREAT_PLATE => THREAT,
                object::SIGNAL_PLATE => SIGNAL,
                _ => FLOOR,
            };
            let c = if mem.in_view[k] {
                c
            } else if l[0] == object::VICTIM {
                // A victim as last seen keeps its colour, a little darker.
                [c[0] * 0.75, c[1] * 0.75, c[2] * 0.75]
            } else {
                grey(c)
            };
            // Victims stand out over the floor around them.
            let size = if l[0] == object::VICTIM { 1.4 } else { 1.0 };
            let layer = if l[0] == object::VICTIM {
                L_SEEN + 0.05
            } else {
                L_SEEN
            };
            out.push(tile(x, z, layer, size, c));
        } else if matches!(cell, Cell::Wall | Cell::TallFurniture | Cell::Glass) {
            out.push(tile(x, z, L_PLAN, 1.0, [0.26, 0.26, 0.30]));
        } else if let Some(zone) = b.zone_of(k as CellIdx) {
            // The evacuation zones are on the plan (public).
            let t = b.zones[zone].victim_type.index() as u8 + 1;
            out.push(tile(x, z, L_PLAN, 1.0, grey(pal.zone(t))));
        }
    }
    for &(c, m) in &f.obs.markers {
        let (x, z) = cell_xz(w, c);
        out.push(tile(x, z, L_MARK, 0.7, pal.marker(&mem.roles, m)));
    }
    for (&c, e) in f.obs.cells.iter().zip(&f.obs.contents) {
        if e[AGENT] != 0 && c != f.cell {
            let (x, z) = cell_xz(w, c);
            out.push(tile(x, z, L_SELF, TEAMMATE_TILE, pal.role(e[AGENT])));
        }
    }
    // The participant: a white square and an arrow of their role's colour
    // pointing the way they face.
    let (x, z) = cell_xz(w, f.cell);
    let (dr, dc) = f.dir.delta();
    let me = pal.role(f.role as u8 + 1);
    out.push(tile(x, z, L_SELF, 1.8, [1.0, 1.0, 1.0]));
    out.push(tile(x, z, L_SELF + 0.01, 1.1, me));
    for (d, s) in [(1.3, 1.1), (2.1, 0.75), (2.7, 0.4)] {
        out.push(tile(
            x + dc as f32 * d,
            z + dr as f32 * d,
            L_SELF,
            s,
            [1.0, 1.0, 1.0],
        ));
    }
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
    use usar_core::grid::{Action, GridConfig};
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

    /// Both views' instance buffers of a participant in seat 0 of `sim`
    /// stepped with `inputs` (seat 0's), one hash per step.
    fn scene_hashes(mut sim: GridSim, inputs: &[Action]) -> (Vec<u64>, Vec<CellIdx>, u64) {
        let vis = crate::spectate::visibility(&sim);
        let b = sim.building().clone();
        let mut mem = Memory::new(&b, sim.config().roles);
        let (mut fp, mut mp) = (Vec::new(), Vec::new());
        let mut f = PlayerFrame::default();
        let mut hashes = Vec::new();
        let mut seen = Vec::new();
        for &a in inputs {
            let mut step = [usar_core::grid::AgentInput::default(); N_AGENTS];
            step[0] = a.into();
            sim.step(&step);
            crate::staging::frame(&sim, &vis, &mut f);
            mem.update(&f);
            first_person(&mem, &f, &mut fp);
            map(&b, &mem, &f, &mut mp);
            hashes.push(instances_hash(fp.iter().chain(&mp)));
            seen.extend(&f.obs.cells);
        }
        seen.sort_unstable();
        seen.dedup();
        (hashes, seen, sim.state_hash())
    }

    /// The test: nothing outside the participant's observation and
    /// memory reaches the scene. Two missions that differ only in cells the
    /// participant never sees (victims and rubble added there, a victim
    /// taken away, the teammates elsewhere) give equal instance buffers at
    /// every step of a walk, while the simulations differ.
    #[test]
    fn unseen_content_does_not_change_the_instance_buffers() {
        use usar_core::grid::Dir;
        use usar_core::map::{Victim, VictimType};
        let config = GridConfig {
            mission: "training".into(),
            planning: false,
            ..GridConfig::default()
        };
        let a = GridSim::new(config.clone(), 5).unwrap();
        let walk: Vec<Action> = [
            Action::Forward1,
            Action::TurnRight,
            Action::Forward1,
            Action::Forward1,
            Action::TurnLeft,
            Action::Forward2,
            Action::TurnLeft,
            Action::Forward1,
            Action::Still,
        ]
        .into_iter()
        .cycle()
        .take(40)
        .collect();
        let (hash_a, seen, state_a) = scene_hashes(a.clone(), &walk);
        assert!(seen.len() > 20, "the walk sees {} cells", seen.len());
        // Changes only where seat 0 never looks.
        let b = a.building();
        let unseen = |c: CellIdx| seen.binary_search(&c).is_err();
        let free: Vec<CellIdx> = (0..b.len() as CellIdx)
            .filter(|&c| {
                unseen(c)
                    && b.cell(c) == Cell::Floor
                    && a.victim_at(c).is_none()
                    && a.rubble()[c as usize] == 0
                    && a.zone_type(c).is_none()
                    && a.agent_at(c).is_none()
                    && a.signal_plate_at(c).is_none()
                    && a.threat_plate_at(c).is_none()
            })
            .collect();
        assert!(free.len() > 10);
        let mut scenario = a.scenario().clone();
        let m = &mut scenario.mission;
        let hidden_victim = m.victims.iter().position(|v| unseen(v.cell));
        if let Some(k) = hidden_victim {
            m.victims.remove(k);
        }
        m.victims.push(Victim {
            id: "unseen-1".into(),
            victim_type: VictimType::C,
            cell: free[0],
        });
        m.rubble[free[free.len() / 2] as usize] = 3;
        let mut other = GridSim::with_scenario(scenario, config, 5).unwrap();
        // The same start for seat 0; a teammate the walk never sees stands
        // elsewhere, out of view too.
        let pose = |i: usize| (a.agents()[i].cell, a.agents()[i].dir);
        let me = pose(0);
        let mut moved = 0;
        let mut poses = [me, pose(1), pose(2)];
        for (i, p) in poses.iter_mut().enumerate().skip(1) {
            if unseen(p.0) {
                *p = (free[2 + i], Dir::West);
                moved += 1;
            }
        }
        other.set_poses(poses).unwrap();
        assert!(moved > 0 || hidden_victim.is_some(), "nothing hidden moved");
        let (hash_b, _, state_b) = scene_hashes(other, &walk);
        assert_ne!(state_a, state_b, "the two missions differ");
        assert_eq!(hash_a, hash_b, "unseen content reached the scene");
        // And what the participant does see does reach it.
        let mut seen_change = a.clone();
        let near = seen
            .iter()
            .copied()
            .find(|&c| b.cell(c) == Cell::Floor && a.victim_at(c).is_none() && c != me.0)
            .unwrap();
        seen_change.set_agent_pose(1, near, Dir::North).unwrap();
        let (hash_c, _, _) = scene_hashes(seen_change, &walk);
        assert_ne!(hash_a, hash_c, "a teammate in view changes the scene");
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
