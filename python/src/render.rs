//! RGB pictures for `render()`: the grid's true state cell by cell, and the
//! graph's region plan with each node's contents. Drawing only; what is drawn
//! comes from the core's encodings and accessors.

use usar_core::catalog::Catalog;
use usar_core::graph::GraphEnv;
use usar_core::grid::layout::{AGENT, DIR, OBJECT, STATE, object};
use usar_core::grid::{GridSim, encode_cell};
use usar_core::map::{AreaIdx, Cell};

type Rgb = [u8; 3];

const UNSEEN: Rgb = [0, 0, 0];
const FLOOR: Rgb = [226, 222, 210];
const WALL: Rgb = [60, 60, 66];
const TALL: Rgb = [120, 96, 72];
const LOW: Rgb = [170, 140, 110];
const GLASS: Rgb = [150, 200, 230];
const DOOR: Rgb = [200, 170, 90];
const RUBBLE: Rgb = [130, 100, 60];
const THREAT: Rgb = [230, 120, 30];
const SIGNAL: Rgb = [90, 160, 220];
/// Victims A, B, C unstabilized; stabilized is drawn lighter.
const VICTIM: [Rgb; 3] = [[40, 150, 60], [230, 200, 0], [220, 30, 30]];
const VICTIM_UNKNOWN: Rgb = [160, 160, 160];
/// Zones by type A, B, C.
const ZONE: [Rgb; 3] = [[170, 225, 170], [240, 230, 160], [240, 170, 170]];
/// Agents by role index (medic, engineer, transporter), as on the web client.
const ROLE: [Rgb; 3] = [[210, 40, 40], [40, 80, 220], [30, 160, 60]];

fn lighter(c: Rgb) -> Rgb {
    c.map(|v| v + (255 - v) / 2)
}

fn victim_colour(code: u8) -> Rgb {
    match code {
        1..=3 => VICTIM[code as usize - 1],
        4..=6 => lighter(VICTIM[code as usize - 4]),
        _ => VICTIM_UNKNOWN,
    }
}

struct Canvas {
    w: usize,
    h: usize,
    px: Vec<u8>,
}

impl Canvas {
    fn new(w: usize, h: usize) -> Canvas {
        Canvas {
            w,
            h,
            px: vec![0; w * h * 3],
        }
    }

    fn rect(&mut self, x0: usize, y0: usize, w: usize, h: usize, c: Rgb) {
        for y in y0..(y0 + h).min(self.h) {
            for x in x0..(x0 + w).min(self.w) {
                let k = (y * self.w + x) * 3;
                self.px[k..k + 3].copy_from_slice(&c);
            }
        }
    }
}

/// The grid's true state, `scale` pixels per cell, row-major RGB.
pub fn grid(sim: &GridSim, scale: usize) -> Vec<u8> {
    let b = sim.building();
    let mut cv = Canvas::new(b.width * scale, b.height * scale);
    for c in 0..b.len() {
        let (r, col) = b.row_col(c as _);
        let e = encode_cell(sim, c as _, None);
        let bg = match e[OBJECT] {
            object::UNSEEN => UNSEEN,
            object::FLOOR => FLOOR,
            object::WALL => WALL,
            object::TALL_FURNITURE => TALL,
            object::LOW_FURNITURE => LOW,
            object::GLASS => GLASS,
            object::DOOR => DOOR,
            object::RUBBLE => RUBBLE,
            object::VICTIM => victim_colour(e[STATE]),
            object::ZONE => ZONE[(e[STATE].clamp(1, 3) - 1) as usize],
            object::THREAT_PLATE => THREAT,
            object::SIGNAL_PLATE => SIGNAL,
            _ => UNSEEN,
        };
        let (x0, y0) = (col * scale, r * scale);
        cv.rect(x0, y0, scale, scale, bg);
        if e[AGENT] > 0 {
            let fg = ROLE[(e[AGENT] - 1).min(2) as usize];
            let m = scale / 6;
            cv.rect(x0 + m, y0 + m, scale - 2 * m, scale - 2 * m, fg);
            // A dark tick on the side the agent faces (1 N, 2 E, 3 S, 4 W).
            let t = (scale / 4).max(1);
            let mid = scale / 2 - t / 2;
            let (tx, ty, tw, th) = match e[DIR] {
                1 => (mid, 0, t, t),
                2 => (scale - t, mid, t, t),
                3 => (mid, scale - t, t, t),
                _ => (0, mid, t, t),
            };
            cv.rect(x0 + tx, y0 + ty, tw, th, [0, 0, 0]);
        }
    }
    cv.px
}

/// The graph's region: the cells of the graph's areas (other cells black),
/// tinted by each node's contents, with a mark per victim and a square per
/// agent at its node's centre. Returns (pixels, height, width).
pub fn graph(env: &GraphEnv, scale: usize) -> (Vec<u8>, usize, usize) {
    let b = &Catalog::shared().building;
    let map = env.map();
    let nodes = map.nodes();
    let mut node_of_area: Vec<Option<usize>> = vec![None; b.areas.len()];
    for (i, n) in nodes.iter().enumerate() {
        if let Some(slot) = node_of_area.get_mut(n.area as usize) {
            slot.get_or_insert(i);
        }
    }
    let area_node = |a: AreaIdx| node_of_area.get(a as usize).copied().flatten();
    // Bounding box of the graph's cells.
    let (mut r0, mut r1, mut c0, mut c1) = (usize::MAX, 0, usize::MAX, 0);
    for c in 0..b.len() {
        if area_node(b.area_of(c as _)).is_some() {
            let (r, col) = b.row_col(c as _);
            r0 = r0.min(r);
            r1 = r1.max(r);
            c0 = c0.min(col);
            c1 = c1.max(col);
        }
    }
    if r0 > r1 {
        return (vec![0; scale * scale * 3], scale, scale);
    }
    // Walls around the areas.
    let (r0, c0) = (r0.saturating_sub(1), c0.saturating_sub(1));
    let (r1, c1) = ((r1 + 1).min(b.height - 1), (c1 + 1).min(b.width - 1));
    let (h, w) = ((r1 - r0 + 1) * scale, (c1 - c0 + 1) * scale);
    let mut cv = Canvas::new(w, h);
    for r in r0..=r1 {
        for col in c0..=c1 {
            let c = b.idx(r, col);
            let colour = match (b.cell(c), area_node(b.area_of(c))) {
                (Cell::Wall, _) => WALL,
                (_, None) => UNSEEN,
                (Cell::Door, _) => DOOR,
                (Cell::TallFurniture | Cell::LowFurniture, _) => LOW,
                (_, Some(n)) => {
                    let n = n as u16;
                    let z = env.zones(n);
                    if let Some(t) = (0..3).find(|&t| z[t] > 0) {
                        ZONE[t]
                    } else if env.rubble(n) > 0 {
                        lighter(RUBBLE)
                    } else {
                        FLOOR
                    }
                }
            };
            cv.rect((col - c0) * scale, (r - r0) * scale, scale, scale, colour);
        }
    }
    // Victims (unstabilized, then stabilized lighter) and agents near each node's centre.
    let s = scale;
    let mut agents_at = vec![0usize; nodes.len()];
    for (i, n) in nodes.iter().enumerate() {
        let Some(cell) = b.cell_at(n.x, n.z) else {
            continue;
        };
        let (r, col) = b.row_col(cell);
        if r < r0 || col < c0 || r > r1 || col > c1 {
            continue;
        }
        let (x, y) = ((col - c0) * s, (r - r0) * s);
        let (u, st) = (env.unstabilized(i as u16), env.stabilized(i as u16));
        let mut k = 0;
        for t in 0..3 {
            for (count, colour) in [(u[t], VICTIM[t]), (st[t], lighter(VICTIM[t]))] {
                for _ in 0..count {
                    cv.rect(x + k * s, y + s, s, s, colour);
                    k += 1;
                }
            }
        }
    }
    for a in 0..env.n_agents() {
        let n = env.agent_node(a) as usize;
        let Some(cell) = b.cell_at(nodes[n].x, nodes[n].z) else {
            continue;
        };
        let (r, col) = b.row_col(cell);
        if r < r0 || col < c0 || r > r1 || col > c1 {
            continue;
        }
        let k = agents_at[n];
        agents_at[n] += 1;
        let (x, y) = ((col - c0 + k) * s, (r - r0).saturating_sub(1) * s);
        cv.rect(x, y, s, s, ROLE[env.role(a).index()]);
    }
    (cv.px, h, w)
}
