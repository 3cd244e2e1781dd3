//! What an agent sees: a field-of-view cone with occlusion, on the grid of 1 m
//! cells (the thesis's ASIST-like agent view).
//!
//! # The rule
//!
//! Offsets are `(d_row, d_col)` from the viewer's cell; rows grow southwards.
//! For a heading `dir`, write an offset in the heading's frame as `a` cells
//! ahead (along [`Dir::delta`]) and `l` cells to the right (along
//! `dir.right().delta()`). With half-angle `θ` ([`FovParams::half_angle_deg`])
//! and range `R` ([`FovParams::range`]), a cell `c` is **visible** from
//! `(cell, dir)` when:
//!
//! 1. it is the viewer's own cell (always visible, and never blocks sight, even
//!    if opaque); or
//! 2. it lies in the **cone**: `a² + l² ≤ R²` (squared distance between cell
//!    centres, exact integers) and the angle between the heading and the vector
//!    to its centre is at most `θ`, decided as `a·sin θ − |l|·cos θ ≥
//!    −1e-9·(|a| + |l|)` (plus `a > 0` when `θ < 90°`); the tolerance puts cells
//!    exactly on the boundary (e.g. the diagonal for `θ = 45°`) inside; and
//! 3. it is inside the grid; and
//! 4. its **ray** is clear: no cell strictly between the viewer and `c` on the
//!    discrete line from the viewer's centre to `c`'s centre is opaque or
//!    outside the grid. The line is the symmetric Bresenham line: with
//!    `m = max(|d_row|, |d_col|)`, its cells are
//!    `(round(d_row·i/m), round(d_col·i/m))` for `i = 0..=m`, rounding halves
//!    towards zero (towards the viewer's row/column). It makes one step per
//!    cell along the major axis and at most one sideways.
//!
//! An opaque cell therefore hides what lies behind it but is itself visible
//! (you see the wall). Consequences: every cone cell of a convex open area (a
//! corridor, a rectangular room) that contains the viewer is visible, because
//! the line stays in the bounding box of its two ends; a wall across the view
//! hides everything behind it; a doorway at `a = d` shows exactly the cells
//! behind it whose line crosses row `d` in the doorway (for a one-cell doorway
//! straight ahead: `8·|l| ≤ a` when `d = 4`, a wedge). As with any
//! Bresenham rule, sight passes diagonally between two opaque cells that touch
//! only at a corner, and it is not always symmetric (A sees B does not imply B
//! sees A). Opacity is the caller's: in the simulator it is walls, tall
//! furniture and rubble at least 2 blocks high.
//!
//! # Determinism
//!
//! All geometry is decided once, in [`Visibility::new`]: distances with exact
//! integers, lines with exact integer rounding, and the cone with `f64` using
//! only `+ − × ÷` (a Taylor series for `sin θ` and `cos θ`, not the platform's
//! libm, which may differ by an ulp between native and wasm32). IEEE 754 makes
//! those operations bit-identical on every target, so the cone, and every
//! visible list, are identical on native and wasm32. Computing a view uses no
//! floating point at all.
//!
//! # Cost
//!
//! Per heading, the lines to every cone cell are merged into a prefix tree
//! (a trie: cells shared by the starts of several lines are one node) stored
//! in depth-first order with, for each node, the index just after its subtree.
//! A computation is one pass over that array: an open node marks the cone cells
//! whose line ends right after it, an opaque or off-grid node skips its whole
//! subtree. No trigonometry, no allocation (beyond the output), no bounds
//! checks when the cone lies inside the grid. With the default parameters a cone
//! has 110 cells (own cell included) and the trie 272 nodes (271 besides
//! the root), of which indoors only a fraction are visited.
//!
//! [`Visibility::visible`] also memoizes the list per `(cell, dir)` in an arena;
//! [`Visibility::invalidate`] (opacity changed anywhere) or
//! [`Visibility::invalidate_near`] (opacity of one cell changed) keep it right.

use super::geom::Dir;
use crate::map::CellIdx;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::sync::Arc;

/// Default half-angle of the cone (degrees): 51° in total.
pub const DEFAULT_HALF_ANGLE_DEG: f32 = 25.5;
/// Default range (cells, Euclidean between centres).
pub const DEFAULT_RANGE: u16 = 16;
/// Default bound of the memo arena, in cells (4 MiB).
pub const DEFAULT_CACHE_LIMIT: usize = 1 << 20;

/// Shape of the view cone.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FovParams {
    /// Half of the cone's opening angle, in degrees. [`Visibility::new`] clamps
    /// it to `0..=180` (NaN counts as 0).
    pub half_angle_deg: f32,
    /// Range in cells: a cell is in range when the Euclidean distance between
    /// its centre and the viewer's is at most this.
    pub range: u16,
}

impl Default for FovParams {
    fn default() -> Self {
        FovParams {
            half_angle_deg: DEFAULT_HALF_ANGLE_DEG,
            range: DEFAULT_RANGE,
        }
    }
}

/// One node of a heading's line trie: a cell on the way to other cells.
#[derive(Clone, Copy, Debug)]
struct Node {
    /// `d_row * width + d_col`.
    lin: i32,
    d_row: i16,
    d_col: i16,
    /// Index of the first node after this node's subtree.
    skip: u32,
    /// End (exclusive) of this node's cone cells in `Cone::attached`; the start
    /// is the previous node's end.
    att_end: u32,
}

/// The precomputed cone of one heading.
#[derive(Clone, Debug)]
struct Cone {
    /// Cone cells in output order (own cell first, then by distance):
    /// `(d_row, d_col)` and `d_row * width + d_col`.
    offsets: Vec<(i16, i16)>,
    lin: Vec<i32>,
    /// Trie in depth-first order; node 0 is the viewer's cell.
    nodes: Vec<Node>,
    /// Cone-cell indices, grouped by the node their line passes last.
    attached: Vec<u32>,
    /// Bounding box of every offset (cells and nodes): min/max d_row, d_col.
    min_r: i32,
    max_r: i32,
    min_c: i32,
    max_c: i32,
}

/// The immutable part, shared between clones.
#[derive(Debug)]
struct Tables {
    width: usize,
    height: usize,
    params: FovParams,
    /// Effective range: `range` capped by the grid's size.
    reach: i32,
    cones: [Cone; 4],
}

#[derive(Clone, Copy, Debug, Default)]
struct Slot {
    /// Cache version the entry was computed under (0: none).
    version: u32,
    start: u32,
    len: u32,
}

/// Field-of-view computation for one grid size and cone shape, with a memo of
/// the visible lists.
///
/// Cloning shares the precomputed cones and starts with an empty memo (which
/// is only a memo: results are the same).
pub struct Visibility {
    t: Arc<Tables>,
    /// One slot per `(cell, dir)`, `cell * 4 + dir`; allocated on first use.
    slots: Vec<Slot>,
    arena: Vec<CellIdx>,
    version: u32,
    limit: usize,
}

impl Clone for Visibility {
    fn clone(&self) -> Self {
        Visibility {
            t: Arc::clone(&self.t),
            slots: Vec::new(),
            arena: Vec::new(),
            version: 1,
            limit: self.limit,
        }
    }
}

impl fmt::Debug for Visibility {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Visibility")
            .field("width", &self.t.width)
            .field("height", &self.t.height)
            .field("params", &self.t.params)
            .field("cone_cells", &self.t.cones[0].offsets.len())
            .field("trie_nodes", &self.t.cones[0].nodes.len())
            .field("cached_cells", &self.arena.len())
            .field("cache_limit", &self.limit)
            .finish()
    }
}

impl Visibility {
    /// Precomputes the cones of the four headings for a `width` x `height` grid.
    ///
    /// Panics unless both sides are in `1..=32767` (buildings have at most 4096).
    pub fn new(width: usize, height: usize, params: FovParams) -> Self {
        let side = 1..=i16::MAX as usize;
        assert!(
            side.contains(&width) && side.contains(&height),
            "grid {width}x{height}: sides must be in 1..=32767"
        );
        let half = if params.half_angle_deg.is_nan() {
            0.0
        } else {
            params.half_angle_deg.clamp(0.0, 180.0)
        };
        let params = FovParams {
            half_angle_deg: half,
            range: params.range,
        };
        // No offset beyond the grid's size can land on the grid; capping keeps
        // huge ranges cheap, and capping both axes alike keeps headings rotations
        // of each other.
        let reach = i32::from(params.range).min(width.max(height) as i32 - 1);
        let (sin, cos) = sin_cos_deg(f64::from(half));
        let shape = Shape {
            range2: i64::from(params.range) * i64::from(params.range),
            sin,
            cos,
            forward_only: half < 90.0,
        };
        let cones = Dir::ALL.map(|d| Cone::build(d, &shape, reach, width));
        Visibility {
            t: Arc::new(Tables {
                width,
                height,
                params,
                reach,
                cones,
            }),
            slots: Vec::new(),
            arena: Vec::new(),
            version: 1,
            limit: DEFAULT_CACHE_LIMIT,
        }
    }

    /// The cone shape (half-angle as clamped by [`Visibility::new`]).
    pub fn params(&self) -> FovParams {
        self.t.params
    }

    pub fn width(&self) -> usize {
        self.t.width
    }

    pub fn height(&self) -> usize {
        self.t.height
    }

    /// Offsets `(d_row, d_col)` of the cone of `dir`, in output order: own cell
    /// `(0, 0)` first, then by increasing distance (ties: nearest the heading
    /// first, left before right). The same for every cell, before occlusion and
    /// clipping to the grid.
    pub fn cone(&self, dir: Dir) -> impl ExactSizeIterator<Item = (i32, i32)> + '_ {
        self.t.cones[dir as usize]
            .offsets
            .iter()
            .map(|&(r, c)| (i32::from(r), i32::from(c)))
    }

    /// Number of cells of a cone: the most [`Visibility::visible`] can return.
    pub fn cone_len(&self) -> usize {
        self.t.cones[0].offsets.len()
    }

    /// Tells the memo that opacity changed somewhere: every list is recomputed
    /// on its next request.
    pub fn invalidate(&mut self) {
        self.arena.clear();
        if self.version == u32::MAX {
            self.slots.fill(Slot::default());
            self.version = 1;
        } else {
            self.version += 1;
        }
    }

    /// Tells the memo that the opacity of `cell` changed: only the poses that
    /// can see it (within the range, any heading) are recomputed. Cheaper than
    /// [`Visibility::invalidate`] when one rubble cell appears or goes, at the
    /// cost of some dead entries in the arena (it is flushed when full).
    pub fn invalidate_near(&mut self, cell: CellIdx) {
        if self.slots.is_empty() {
            return;
        }
        let (w, h) = (self.t.width, self.t.height);
        let (r, c) = (cell as usize / w, cell as usize % w);
        let k = self.t.reach as usize;
        let (c0, c1) = (c.saturating_sub(k), (c + k).min(w - 1));
        for row in r.saturating_sub(k)..=(r + k).min(h - 1) {
            let (a, b) = ((row * w + c0) * 4, (row * w + c1) * 4 + 4);
            self.slots[a..b].fill(Slot::default());
        }
    }

    /// Bounds the memo arena to about `cells` cells (4 bytes each); when it is
    /// full the memo is flushed. The per-pose index (12 bytes per cell and
    /// heading) is allocated on the first [`Visibility::visible`] call.
    pub fn set_cache_limit(&mut self, cells: usize) {
        self.limit = cells.min(u32::MAX as usize);
        if self.arena.len() > cells {
            self.invalidate();
        }
    }

    /// Cells currently held by the memo arena.
    pub fn cached_cells(&self) -> usize {
        self.arena.len()
    }

    /// Visible cells (own cell first, then by increasing distance) from `cell`
    /// facing `dir`, given `opaque[i]` for every cell `i` (`width * height`
    /// entries). Memoized per `(cell, dir)`: after changing `opaque`, call
    /// [`Visibility::invalidate`] or [`Visibility::invalidate_near`].
    pub fn visible(&mut self, opaque: &[bool], cell: CellIdx, dir: Dir) -> &[CellIdx] {
        if self.slots.is_empty() {
            self.slots = vec![Slot::default(); self.t.width * self.t.height * 4];
        }
        let s = cell as usize * 4 + dir as usize;
        let slot = self.slots[s];
        if slot.version == self.version {
            let start = slot.start as usize;
            return &self.arena[start..start + slot.len as usize];
        }
        if self.arena.len() + self.cone_len() > self.limit {
            self.invalidate();
        }
        let start = self.arena.len();
        self.t.compute_append(opaque, cell, dir, &mut self.arena);
        self.slots[s] = Slot {
            version: self.version,
            start: start as u32,
            len: (self.arena.len() - start) as u32,
        };
        &self.arena[start..]
    }

    /// The memoized list of `(cell, dir)` under the current opacity, as the last
    /// [`Visibility::visible`] call for it returned; empty if there is none
    /// (a visible list is never empty: it holds the own cell).
    pub fn cached(&self, cell: CellIdx, dir: Dir) -> &[CellIdx] {
        match self.slots.get(cell as usize * 4 + dir as usize) {
            Some(slot) if slot.version == self.version => {
                let start = slot.start as usize;
                &self.arena[start..start + slot.len as usize]
            }
            _ => &[],
        }
    }

    /// Uncached computation of [`Visibility::visible`] into `out` (cleared first).
    pub fn compute_into(&self, opaque: &[bool], cell: CellIdx, dir: Dir, out: &mut Vec<CellIdx>) {
        out.clear();
        self.t.compute_append(opaque, cell, dir, out);
    }
}

impl Tables {
    /// Appends the visible list of `(cell, dir)` to `out`.
    fn compute_append(&self, opaque: &[bool], cell: CellIdx, dir: Dir, out: &mut Vec<CellIdx>) {
        let (w, h) = (self.width, self.height);
        assert_eq!(
            opaque.len(),
            w * h,
            "opacity must have width * height entries"
        );
        assert!(
            (cell as usize) < w * h,
            "cell {cell} outside the {w}x{h} grid"
        );
        let cone = &self.cones[dir as usize];
        let (r, c) = ((cell as usize / w) as i32, (cell as usize % w) as i32);
        let inside = r + cone.min_r >= 0
            && r + cone.max_r < h as i32
            && c + cone.min_c >= 0
            && c + cone.max_c < w as i32;
        if inside {
            run::<false>(cone, opaque, w, h, r, c, out);
        } else {
            run::<true>(cone, opaque, w, h, r, c, out);
        }
    }
}

/// The pass over one cone's trie. `CLIP`: check each offset against the grid.
#[inline(always)]
fn run<const CLIP: bool>(
    cone: &Cone,
    opaque: &[bool],
    w: usize,
    h: usize,
    r: i32,
    c: i32,
    out: &mut Vec<CellIdx>,
) {
    let on_grid = |dr: i32, dc: i32| ((r + dr) as u32) < h as u32 && ((c + dc) as u32) < w as u32;
    let base = r * w as i32 + c;
    let start = out.len();
    let n = cone.lin.len();
    // Mark visible cone cells (by cone index) in place, then compact.
    out.resize(start + n, 0);
    let marks = &mut out[start..];
    marks[0] = 1;
    let nodes = &cone.nodes[..];
    let attached = &cone.attached[..];
    // The root (own cell) never blocks.
    for &k in &attached[..nodes[0].att_end as usize] {
        marks[k as usize] = 1;
    }
    let mut i = 1;
    while i < nodes.len() {
        let node = nodes[i];
        let open = (!CLIP || on_grid(i32::from(node.d_row), i32::from(node.d_col)))
            && !opaque[(base + node.lin) as usize];
        if open {
            let a = nodes[i - 1].att_end as usize;
            for &k in &attached[a..node.att_end as usize] {
                marks[k as usize] = 1;
            }
            i += 1;
        } else {
            i = node.skip as usize;
        }
    }
    // Compact: the write position never passes the read position.
    let mut wpos = start;
    for k in 0..n {
        let mut m = out[start + k];
        if CLIP && m != 0 {
            let (dr, dc) = cone.offsets[k];
            m = u32::from(on_grid(i32::from(dr), i32::from(dc)));
        }
        out[wpos] = (base + cone.lin[k]) as u32;
        wpos += m as usize;
    }
    out.truncate(wpos);
}

/// The cone test, decided once per offset.
struct Shape {
    range2: i64,
    sin: f64,
    cos: f64,
    forward_only: bool,
}

impl Shape {
    /// Is the offset `a` ahead, `l` to the side (not the own cell) in the cone?
    fn contains(&self, a: i64, l: i64) -> bool {
        if a * a + l * l > self.range2 || self.forward_only && a <= 0 {
            return false;
        }
        let (af, lf) = (a as f64, l.abs() as f64);
        af * self.sin - lf * self.cos >= -1e-9 * (af.abs() + lf)
    }
}

/// `sin` and `cos` of `deg` degrees (`0..=180`) with only `+ − × ÷`, so that the
/// result is bit-identical on every IEEE 754 target (the platform's libm may
/// differ). Accurate to a few ulp, far below the cone test's tolerance.
fn sin_cos_deg(deg: f64) -> (f64, f64) {
    let x = deg * (std::f64::consts::PI / 180.0);
    let x2 = x * x;
    let (mut sin, mut cos) = (0.0, 0.0);
    let (mut ts, mut tc) = (x, 1.0);
    // x ≤ π: the 30th terms are below 1e-40.
    for n in 0..30 {
        sin += ts;
        cos += tc;
        let k = f64::from(2 * n + 1);
        ts *= -x2 / ((k + 1.0) * (k + 2.0));
        tc *= -x2 / (k * (k + 1.0));
    }
    (sin, cos)
}

/// `p / q` rounded to the nearest integer, halves towards zero (`q > 0`).
fn div_round(p: i32, q: i32) -> i32 {
    let a = (2 * p.abs() + q - 1) / (2 * q);
    if p < 0 { -a } else { a }
}

/// The cells strictly between the origin and `(dr, dc)` on the line of the
/// module's rule.
fn line_between(dr: i32, dc: i32) -> impl Iterator<Item = (i32, i32)> {
    let m = dr.abs().max(dc.abs());
    (1..m).map(move |i| (div_round(dr * i, m), div_round(dc * i, m)))
}

/// Offsets in heading frame: `(ahead, right)` of `(d_row, d_col)`.
fn frame(dir: Dir, dr: i32, dc: i32) -> (i32, i32) {
    let (fr, fc) = dir.delta();
    let (rr, rc) = dir.right().delta();
    (dr * fr + dc * fc, dr * rr + dc * rc)
}

/// Sort key of an offset: distance, then nearest the heading, then left first.
fn rank(dir: Dir, off: (i32, i32)) -> (i32, i32, i32) {
    let (a, l) = frame(dir, off.0, off.1);
    (a * a + l * l, l.abs(), l)
}

struct TrieNode {
    off: (i32, i32),
    parent: usize,
    children: Vec<usize>,
    attached: Vec<u32>,
}

impl Cone {
    fn build(dir: Dir, shape: &Shape, reach: i32, width: usize) -> Cone {
        let mut offsets = vec![(0, 0)];
        for dr in -reach..=reach {
            for dc in -reach..=reach {
                let (a, l) = frame(dir, dr, dc);
                if (dr, dc) != (0, 0) && shape.contains(i64::from(a), i64::from(l)) {
                    offsets.push((dr, dc));
                }
            }
        }
        offsets.sort_by_key(|&o| rank(dir, o));

        // The trie of the lines' strict prefixes; node 0 is the origin.
        let mut trie = vec![TrieNode {
            off: (0, 0),
            parent: 0,
            children: Vec::new(),
            attached: Vec::new(),
        }];
        for (k, &(dr, dc)) in offsets.iter().enumerate().skip(1) {
            let mut at = 0;
            for off in line_between(dr, dc) {
                at = match trie[at].children.iter().find(|&&ch| trie[ch].off == off) {
                    Some(&ch) => ch,
                    None => {
                        trie.push(TrieNode {
                            off,
                            parent: at,
                            children: Vec::new(),
                            attached: Vec::new(),
                        });
                        let ch = trie.len() - 1;
                        trie[at].children.push(ch);
                        ch
                    }
                };
            }
            trie[at].attached.push(k as u32);
        }

        // Depth-first order, children by rank (iteratively: lines can be long).
        // Children are created after their parent, so a reverse sweep sums
        // subtree sizes.
        let mut size = vec![1u32; trie.len()];
        for k in (1..trie.len()).rev() {
            size[trie[k].parent] += size[k];
        }
        let mut nodes = Vec::with_capacity(trie.len());
        let mut attached = Vec::with_capacity(offsets.len());
        let mut stack = vec![0];
        while let Some(at) = stack.pop() {
            let node = &mut trie[at];
            let (dr, dc) = node.off;
            attached.extend_from_slice(&node.attached);
            nodes.push(Node {
                lin: dr * width as i32 + dc,
                d_row: dr as i16,
                d_col: dc as i16,
                skip: (nodes.len() as u32) + size[at],
                att_end: attached.len() as u32,
            });
            let mut children = std::mem::take(&mut node.children);
            children.sort_by_key(|&ch| std::cmp::Reverse(rank(dir, trie[ch].off)));
            stack.extend(children);
        }

        let all = offsets.iter().copied().chain(
            nodes
                .iter()
                .map(|n| (i32::from(n.d_row), i32::from(n.d_col))),
        );
        let (mut min_r, mut max_r, mut min_c, mut max_c) = (0, 0, 0, 0);
        for (dr, dc) in all {
            min_r = min_r.min(dr);
            max_r = max_r.max(dr);
            min_c = min_c.min(dc);
            max_c = max_c.max(dc);
        }
        Cone {
            lin: offsets
                .iter()
                .map(|&(dr, dc)| dr * width as i32 + dc)
                .collect(),
            offsets: offsets
                .iter()
                .map(|&(dr, dc)| (dr as i16, dc as i16))
                .collect(),
            nodes,
            attached,
            min_r,
            max_r,
            min_c,
            max_c,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_pcg::Pcg64;

    /// A test map: `opaque` row-major.
    #[derive(Clone)]
    struct Map {
        w: usize,
        h: usize,
        opaque: Vec<bool>,
    }

    impl Map {
        fn open(w: usize, h: usize) -> Map {
            Map {
                w,
                h,
                opaque: vec![false; w * h],
            }
        }

        fn random(w: usize, h: usize, density: f64, rng: &mut Pcg64) -> Map {
            let opaque = (0..w * h).map(|_| rng.random_bool(density)).collect();
            Map { w, h, opaque }
        }

        fn idx(&self, r: i32, c: i32) -> CellIdx {
            assert!(r >= 0 && c >= 0 && (r as usize) < self.h && (c as usize) < self.w);
            r as CellIdx * self.w as CellIdx + c as CellIdx
        }

        fn rc(&self, i: CellIdx) -> (i32, i32) {
            ((i as usize / self.w) as i32, (i as usize % self.w) as i32)
        }

        fn set(&mut self, r: i32, c: i32, o: bool) {
            let i = self.idx(r, c);
            self.opaque[i as usize] = o;
        }

        /// The map turned 90° clockwise (north becomes east).
        fn rotated(&self) -> Map {
            let mut m = Map::open(self.h, self.w);
            for r in 0..self.h as i32 {
                for c in 0..self.w as i32 {
                    m.set(
                        c,
                        self.h as i32 - 1 - r,
                        self.opaque[self.idx(r, c) as usize],
                    );
                }
            }
            m
        }
    }

    fn params(half_angle_deg: f32, range: u16) -> FovParams {
        FovParams {
            half_angle_deg,
            range,
        }
    }

    /// The offsets `(a, l)` in `dir`'s frame of a visible list.
    fn framed(m: &Map, cell: CellIdx, dir: Dir, list: &[CellIdx]) -> Vec<(i32, i32)> {
        let (r0, c0) = m.rc(cell);
        list.iter()
            .map(|&i| {
                let (r, c) = m.rc(i);
                frame(dir, r - r0, c - c0)
            })
            .collect()
    }

    fn compute(v: &Visibility, m: &Map, cell: CellIdx, dir: Dir) -> Vec<CellIdx> {
        let mut out = Vec::new();
        v.compute_into(&m.opaque, cell, dir, &mut out);
        out
    }

    /// Round half towards zero, in floating point (independent of `div_round`).
    fn round_tz(x: f64) -> i32 {
        let r = (x.abs() - 0.5).ceil();
        (if x < 0.0 { -r } else { r }) as i32
    }

    /// The module's rule, written directly: scan every cell of the grid, test the
    /// cone with `atan2`, walk the Bresenham line in `f64`. Sorted in output order.
    fn reference(p: FovParams, m: &Map, cell: CellIdx, dir: Dir) -> Vec<CellIdx> {
        let (r0, c0) = m.rc(cell);
        let half = f64::from(p.half_angle_deg.clamp(0.0, 180.0));
        let range2 = i32::from(p.range).pow(2);
        let mut found = vec![((0, 0, 0), cell)];
        for r in 0..m.h as i32 {
            for c in 0..m.w as i32 {
                let (dr, dc) = (r - r0, c - c0);
                if (dr, dc) == (0, 0) || dr * dr + dc * dc > range2 {
                    continue;
                }
                let (a, l) = frame(dir, dr, dc);
                if f64::from(l.abs()).atan2(f64::from(a)).to_degrees() > half + 1e-7 {
                    continue;
                }
                let n = dr.abs().max(dc.abs());
                let clear = (1..n).all(|i| {
                    let t = f64::from(i) / f64::from(n);
                    let (rr, cc) = (
                        r0 + round_tz(f64::from(dr) * t),
                        c0 + round_tz(f64::from(dc) * t),
                    );
                    rr >= 0
                        && cc >= 0
                        && (rr as usize) < m.h
                        && (cc as usize) < m.w
                        && !m.opaque[m.idx(rr, cc) as usize]
                });
                if clear {
                    found.push(((a * a + l * l, l.abs(), l), m.idx(r, c)));
                }
            }
        }
        found.sort();
        found.into_iter().map(|(_, i)| i).collect()
    }

    /// Does the open segment between the centres of the viewer (origin) and
    /// `(dr, dc)` cross the interior of cell `(i, j)`? Exact, with fractions.
    fn segment_hits(dr: i64, dc: i64, i: i64, j: i64) -> bool {
        // t-interval (num/den, den > 0) where the coordinate is strictly inside.
        fn interval(d: i64, k: i64) -> Option<((i64, i64), (i64, i64))> {
            match d.signum() {
                0 => (k == 0).then_some(((0, 1), (1, 1))),
                1 => Some(((2 * k - 1, 2 * d), (2 * k + 1, 2 * d))),
                _ => Some(((-2 * k - 1, -2 * d), (-2 * k + 1, -2 * d))),
            }
        }
        let lt = |a: (i64, i64), b: (i64, i64)| a.0 * b.1 < b.0 * a.1;
        let (Some(x), Some(y)) = (interval(dr, i), interval(dc, j)) else {
            return false;
        };
        let lo = [(0, 1), x.0, y.0]
            .into_iter()
            .reduce(|a, b| if lt(a, b) { b } else { a })
            .unwrap();
        let hi = [(1, 1), x.1, y.1]
            .into_iter()
            .reduce(|a, b| if lt(a, b) { a } else { b })
            .unwrap();
        lt(lo, hi)
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn default_cone_shape_is_pinned() {
        let v = Visibility::new(50, 50, FovParams::default());
        assert_eq!(v.params(), params(25.5, 16));
        assert_eq!(v.cone_len(), 111);
        for d in Dir::ALL {
            let cone = &v.t.cones[d as usize];
            assert_eq!(cone.offsets.len(), 111);
            assert_eq!(cone.nodes.len(), 272);
            assert_eq!(cone.attached.len(), 110);
            // Every offset is in range and within the half-angle.
            for (dr, dc) in v.cone(d).skip(1) {
                let (a, l) = frame(d, dr, dc);
                assert!(a > 0 && a * a + l * l <= 256, "{d:?} {dr},{dc}");
                assert!(f64::from(l.abs()).atan2(f64::from(a)).to_degrees() <= 25.5);
            }
            // The farthest cell straight ahead is at the range.
            assert!(v.cone(d).any(|o| frame(d, o.0, o.1) == (16, 0)));
            assert!(!v.cone(d).any(|o| frame(d, o.0, o.1) == (17, 0)));
            // tan 25.5° = 0.477: (2, 1) is out, (15, 7) in, (13, 7) out.
            assert!(!v.cone(d).any(|o| frame(d, o.0, o.1) == (2, 1)));
            assert!(v.cone(d).any(|o| frame(d, o.0, o.1) == (15, 7)));
            assert!(!v.cone(d).any(|o| frame(d, o.0, o.1) == (13, 7)));
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn own_cell_always_visible_and_first() {
        let v = Visibility::new(9, 9, FovParams::default());
        // Everything opaque, the own cell too: own cell and the wall in front.
        let m = Map {
            w: 9,
            h: 9,
            opaque: vec![true; 81],
        };
        let c = m.idx(4, 4);
        assert_eq!(compute(&v, &m, c, Dir::North), vec![c, m.idx(3, 4)]);
        assert_eq!(compute(&v, &m, c, Dir::West), vec![c, m.idx(4, 3)]);
        // An opaque own cell does not block sight.
        let mut m = Map::open(9, 9);
        let open = compute(&v, &m, c, Dir::South);
        m.set(4, 4, true);
        assert_eq!(compute(&v, &m, c, Dir::South), open);
        // Facing out of the grid from a corner: only the own cell.
        let m = Map::open(9, 9);
        assert_eq!(compute(&v, &m, 0, Dir::North), vec![0]);
        assert_eq!(compute(&v, &m, 0, Dir::West), vec![0]);
        assert_eq!(compute(&v, &m, 80, Dir::South), vec![80]);
        // A range of 0 sees only the own cell.
        let v0 = Visibility::new(9, 9, params(25.5, 0));
        assert_eq!(compute(&v0, &m, c, Dir::East), vec![c]);
        // A 1x1 grid.
        let v1 = Visibility::new(1, 1, FovParams::default());
        assert_eq!(compute(&v1, &Map::open(1, 1), 0, Dir::East), vec![0]);
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn narrow_corridor_is_visible_to_the_range() {
        // A one-cell corridor along row 3, walls everywhere else.
        let mut m = Map {
            w: 40,
            h: 7,
            opaque: vec![true; 280],
        };
        for c in 1..39 {
            m.set(3, c, false);
        }
        let v = Visibility::new(m.w, m.h, FovParams::default());
        let cell = m.idx(3, 2);
        let seen = compute(&v, &m, cell, Dir::East);
        // Exactly the corridor up to 16 cells ahead (the side walls at 45°
        // and beyond are out of the cone, the others hidden by nearer wall).
        let expect: Vec<_> = (2..=18).map(|c| m.idx(3, c)).collect();
        assert_eq!(seen, expect);
        // Facing west: the corridor's end wall at column 0, one cell away.
        assert_eq!(
            compute(&v, &m, cell, Dir::West),
            vec![cell, m.idx(3, 1), m.idx(3, 0)]
        );
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn wide_corridor_is_fully_visible_in_the_cone() {
        // Rows 2..=6 open (5 wide), walls at rows 1 and 7, columns 1..=58.
        let mut m = Map {
            w: 60,
            h: 9,
            opaque: vec![true; 540],
        };
        for r in 2..=6 {
            for c in 1..=58 {
                m.set(r, c, false);
            }
        }
        let v = Visibility::new(m.w, m.h, FovParams::default());
        for (r, c, dir) in [(4, 5, Dir::East), (2, 40, Dir::West), (6, 1, Dir::East)] {
            let cell = m.idx(r, c);
            let seen = compute(&v, &m, cell, dir);
            for (dr, dc) in v.cone(dir) {
                let (rr, cc) = (r + dr, c + dc);
                if (2..=6).contains(&rr) && (1..=58).contains(&cc) {
                    assert!(
                        seen.contains(&m.idx(rr, cc)),
                        "{r},{c} {dir:?}: {rr},{cc} hidden"
                    );
                }
            }
            // Straight ahead to the range and no further.
            let ahead = |k: i32| m.idx(r, c + k * dir.delta().1);
            assert!(seen.contains(&ahead(16)));
            assert!(!seen.contains(&ahead(17)));
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn wall_in_front_hides_what_is_behind() {
        let v = Visibility::new(40, 40, FovParams::default());
        let mut m = Map::open(40, 40);
        let cell = m.idx(20, 20);
        // A wall right in front: the own cell and that wall only.
        m.set(19, 20, true);
        assert_eq!(compute(&v, &m, cell, Dir::North), vec![cell, m.idx(19, 20)]);
        // A wall across the view three cells ahead: everything up to it,
        // including the wall cells in the cone, nothing behind.
        let mut m = Map::open(40, 40);
        for c in 0..40 {
            m.set(17, c, true);
        }
        let seen = framed(&m, cell, Dir::North, &compute(&v, &m, cell, Dir::North));
        let expect: Vec<_> = v
            .cone(Dir::North)
            .map(|(dr, dc)| frame(Dir::North, dr, dc))
            .filter(|&(a, _)| a <= 3)
            .collect();
        assert_eq!(seen, expect);
        assert!(seen.contains(&(3, 0)) && seen.contains(&(3, 1)) && seen.contains(&(3, -1)));
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn doorway_shows_a_wedge() {
        let v = Visibility::new(40, 40, FovParams::default());
        let mut m = Map::open(40, 40);
        // A wall across row 26 with a one-cell door at column 20; viewer 4 cells before it.
        for c in 0..40 {
            m.set(26, c, c != 20);
        }
        let cell = m.idx(30, 20);
        let seen = framed(&m, cell, Dir::North, &compute(&v, &m, cell, Dir::North));
        // Up to the wall: the whole cone; behind it: the lines that cross row
        // 26 in the door, round(4·l/a) = 0, i.e. 8·|l| ≤ a.
        let expect: Vec<_> = v
            .cone(Dir::North)
            .map(|(dr, dc)| frame(Dir::North, dr, dc))
            .filter(|&(a, l)| a <= 4 || 8 * l.abs() <= a)
            .collect();
        assert_eq!(seen, expect);
        let behind: Vec<_> = seen.iter().filter(|&&(a, _)| a > 4).collect();
        assert!(
            behind.contains(&&(16, 2)) && behind.contains(&&(16, -2)) && behind.contains(&&(5, 0))
        );
        assert!(behind.len() > 12 && !behind.contains(&&(7, 1)));
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn nothing_outside_the_cone_is_visible() {
        let v = Visibility::new(41, 41, FovParams::default());
        let m = Map::open(41, 41);
        let cell = m.idx(20, 20);
        for dir in Dir::ALL {
            let seen = compute(&v, &m, cell, dir);
            // In the open, exactly the cone.
            let cone: Vec<_> = v
                .cone(dir)
                .map(|(dr, dc)| m.idx(20 + dr, 20 + dc))
                .collect();
            assert_eq!(seen, cone);
            let f = framed(&m, cell, dir, &seen);
            for off in [
                (0, 1),
                (0, -1),
                (0, 5),
                (-1, 0),
                (-1, 1),
                (-5, 0),
                (1, 1),
                (1, -1),
                (2, 1),
                (10, 5),
            ] {
                assert!(!f.contains(&off), "{dir:?} sees {off:?}");
            }
            for &(a, l) in &f[1..] {
                assert!(a > 0 && a * a + l * l <= 256);
                assert!(f64::from(l.abs()).atan2(f64::from(a)).to_degrees() <= 25.5);
            }
            // Sorted by distance.
            assert!(
                f.windows(2)
                    .all(|p| p[0].0.pow(2) + p[0].1.pow(2) <= p[1].0.pow(2) + p[1].1.pow(2))
            );
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn equals_the_reference_on_random_maps() {
        let mut rng = Pcg64::seed_from_u64(11);
        let all = [
            FovParams::default(),
            params(45.0, 10),
            params(60.0, 8),
            params(90.0, 6),
            params(135.0, 5),
            params(180.0, 5),
            params(0.0, 12),
            params(10.0, 30),
            params(25.5, 1),
            params(25.5, 2),
        ];
        let mut poses = 0;
        for (k, &p) in all.iter().enumerate() {
            for density in [0.05, 0.2, 0.45] {
                // Non-square, sometimes smaller than the range.
                let (w, h) = if k % 3 == 0 { (13, 9) } else { (37, 23) };
                let m = Map::random(w, h, density, &mut rng);
                let v = Visibility::new(w, h, p);
                let corners = [0, w - 1, w * (h - 1), w * h - 1].map(|c| c as CellIdx);
                let cells = corners
                    .into_iter()
                    .chain((0..25).map(|_| rng.random_range(0..(w * h) as CellIdx)));
                for cell in cells {
                    for dir in Dir::ALL {
                        assert_eq!(
                            compute(&v, &m, cell, dir),
                            reference(p, &m, cell, dir),
                            "{p:?} {cell} {dir:?}"
                        );
                        poses += 1;
                    }
                }
            }
        }
        assert_eq!(poses, 10 * 3 * 29 * 4);
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn agrees_with_exact_segments_mostly() {
        // The discrete rule against exact geometry (the open segment between
        // centres crosses no opaque cell's interior), over the in-grid cone
        // cells of random poses: at least 95% agree at every density.
        let mut rng = Pcg64::seed_from_u64(5);
        let v = Visibility::new(48, 48, FovParams::default());
        for density in [0.05, 0.15, 0.3] {
            let m = Map::random(48, 48, density, &mut rng);
            let (mut total, mut agree) = (0u32, 0u32);
            for _ in 0..60 {
                let cell = rng.random_range(0..48 * 48);
                let dir = Dir::ALL[rng.random_range(0..4)];
                let seen = compute(&v, &m, cell, dir);
                let (r0, c0) = m.rc(cell);
                for (dr, dc) in v.cone(dir).skip(1) {
                    let (r, c) = (r0 + dr, c0 + dc);
                    if r < 0 || c < 0 || r >= 48 || c >= 48 {
                        continue;
                    }
                    let mut exact = true;
                    for i in dr.min(0)..=dr.max(0) {
                        for j in dc.min(0)..=dc.max(0) {
                            if (i, j) != (0, 0)
                                && (i, j) != (dr, dc)
                                && m.opaque[m.idx(r0 + i, c0 + j) as usize]
                                && segment_hits(dr.into(), dc.into(), i.into(), j.into())
                            {
                                exact = false;
                            }
                        }
                    }
                    total += 1;
                    agree += u32::from(exact == seen.contains(&m.idx(r, c)));
                }
            }
            assert!(
                f64::from(agree) >= 0.95 * f64::from(total),
                "density {density}: {agree}/{total}"
            );
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn headings_are_rotations_of_each_other() {
        let mut rng = Pcg64::seed_from_u64(3);
        for p in [FovParams::default(), params(60.0, 9), params(180.0, 4)] {
            let v = Visibility::new(31, 31, p);
            for d in Dir::ALL {
                let turned: Vec<_> = v.cone(d).map(|(dr, dc)| (dc, -dr)).collect();
                assert_eq!(v.cone(d.right()).collect::<Vec<_>>(), turned, "{p:?} {d:?}");
            }
            // The same view on a map turned 90°, in the same order.
            let m = Map::random(31, 31, 0.25, &mut rng);
            let t = m.rotated();
            let turn = |i: CellIdx| {
                let (r, c) = m.rc(i);
                t.idx(c, 30 - r)
            };
            for _ in 0..40 {
                let cell = rng.random_range(0..31 * 31);
                for d in Dir::ALL {
                    let turned: Vec<_> = compute(&v, &m, cell, d).into_iter().map(turn).collect();
                    assert_eq!(compute(&v, &t, turn(cell), d.right()), turned);
                }
            }
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn left_and_right_are_mirrors() {
        let mut rng = Pcg64::seed_from_u64(4);
        let v = Visibility::new(30, 20, FovParams::default());
        let m = Map::random(30, 20, 0.25, &mut rng);
        let mut mirror = m.clone();
        for r in 0..20 {
            for c in 0..30 {
                mirror.set(r, 29 - c, m.opaque[m.idx(r, c) as usize]);
            }
        }
        let flip = |i: CellIdx| {
            let (r, c) = m.rc(i);
            m.idx(r, 29 - c)
        };
        for _ in 0..60 {
            let cell = rng.random_range(0..600);
            for (d, e) in [
                (Dir::North, Dir::North),
                (Dir::South, Dir::South),
                (Dir::East, Dir::West),
            ] {
                let mut a: Vec<_> = compute(&v, &m, cell, d).into_iter().map(flip).collect();
                let mut b = compute(&v, &mirror, flip(cell), e);
                a.sort_unstable();
                b.sort_unstable();
                assert_eq!(a, b);
            }
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn cache_matches_uncached_across_changes() {
        let mut rng = Pcg64::seed_from_u64(9);
        for limit in [DEFAULT_CACHE_LIMIT, 500] {
            let mut m = Map::random(40, 30, 0.2, &mut rng);
            let mut v = Visibility::new(40, 30, FovParams::default());
            v.set_cache_limit(limit);
            // A small pool of poses so that lookups hit.
            let pool: Vec<(CellIdx, Dir)> = (0..30)
                .map(|_| (rng.random_range(0..1200), Dir::ALL[rng.random_range(0..4)]))
                .collect();
            assert!(v.cached(pool[0].0, pool[0].1).is_empty());
            let mut hits = 0;
            for step in 0..3000 {
                let (cell, dir) = pool[rng.random_range(0..pool.len())];
                let was = v.cached(cell, dir).to_vec();
                let got = v.visible(&m.opaque, cell, dir).to_vec();
                assert_eq!(got, compute(&v, &m, cell, dir), "step {step}");
                assert_eq!(v.cached(cell, dir), &got[..]);
                if !was.is_empty() {
                    assert_eq!(was, got);
                    hits += 1;
                }
                assert!(v.cached_cells() <= limit);
                if step % 7 == 0 {
                    // Rubble appears or goes near the pool.
                    let (r0, c0) = m.rc(pool[rng.random_range(0..pool.len())].0);
                    let (r, c) = (
                        (r0 + rng.random_range(-4..5)).clamp(0, 29),
                        (c0 + rng.random_range(-4..5)).clamp(0, 39),
                    );
                    let o = !m.opaque[m.idx(r, c) as usize];
                    m.set(r, c, o);
                    if step % 2 == 0 {
                        v.invalidate();
                    } else {
                        v.invalidate_near(m.idx(r, c));
                    }
                }
            }
            assert!(hits > 1000, "{hits}");
            // A clone shares the cones, not the memo.
            let (cell, dir) = pool[0];
            let mut c = v.clone();
            assert!(c.cached(cell, dir).is_empty());
            assert_eq!(c.visible(&m.opaque, cell, dir), compute(&v, &m, cell, dir));
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn invalidate_near_covers_every_affected_pose() {
        let mut rng = Pcg64::seed_from_u64(12);
        let mut m = Map::random(30, 25, 0.15, &mut rng);
        let mut v = Visibility::new(30, 25, FovParams::default());
        for _ in 0..20 {
            // Fill the memo with every pose, change one cell, check every pose.
            for cell in 0..750 {
                for d in Dir::ALL {
                    v.visible(&m.opaque, cell, d);
                }
            }
            let k = rng.random_range(0..750);
            m.opaque[k as usize] ^= true;
            v.invalidate_near(k);
            for cell in 0..750 {
                for d in Dir::ALL {
                    let got = v.visible(&m.opaque, cell, d).to_vec();
                    assert_eq!(got, compute(&v, &m, cell, d));
                }
            }
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn results_are_pinned() {
        // FNV-1a over cones of several shapes and the views of a seeded random
        // map: the same constant natively and on wasm32 proves identical output.
        fn fnv(h: &mut u64, x: i64) {
            for b in x.to_le_bytes() {
                *h = (*h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
            }
        }
        let mut h = 0xcbf2_9ce4_8422_2325;
        for p in [
            FovParams::default(),
            params(45.0, 10),
            params(33.3, 20),
            params(90.0, 7),
            params(170.0, 6),
        ] {
            let v = Visibility::new(64, 64, p);
            for d in Dir::ALL {
                for (dr, dc) in v.cone(d) {
                    fnv(&mut h, i64::from(dr) << 32 | i64::from(dc & 0xffff));
                }
            }
        }
        let mut rng = Pcg64::seed_from_u64(1);
        let m = Map::random(50, 40, 0.2, &mut rng);
        let v = Visibility::new(50, 40, FovParams::default());
        for cell in (0..2000).step_by(7) {
            for d in Dir::ALL {
                for i in compute(&v, &m, cell, d) {
                    fnv(&mut h, i.into());
                }
            }
        }
        assert_eq!(h, 0);
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn exact_boundaries_are_inside() {
        // 45°: the diagonals are in; 90°: the cells beside are in, behind out.
        let v = Visibility::new(21, 21, params(45.0, 3));
        let c: Vec<_> = v
            .cone(Dir::North)
            .map(|(dr, dc)| frame(Dir::North, dr, dc))
            .collect();
        assert!(c.contains(&(1, 1)) && c.contains(&(2, -2)) && !c.contains(&(1, 2)));
        let v = Visibility::new(21, 21, params(90.0, 3));
        let c: Vec<_> = v
            .cone(Dir::East)
            .map(|(dr, dc)| frame(Dir::East, dr, dc))
            .collect();
        assert!(c.contains(&(0, 3)) && c.contains(&(0, -1)) && !c.contains(&(-1, 0)));
        assert_eq!(c.len(), 1 + 14); // Half of the 29 cells within 3, minus the own cell's column behind.
        // 0°: the line straight ahead.
        let v = Visibility::new(21, 21, params(0.0, 5));
        let c: Vec<_> = v.cone(Dir::West).collect();
        assert_eq!(c, (0..=5).map(|k| (0, -k)).collect::<Vec<_>>());
        // 180°: the whole disc.
        let v = Visibility::new(21, 21, params(180.0, 3));
        assert_eq!(v.cone_len(), 29);
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn params_default_clamp_and_serde() {
        assert_eq!(FovParams::default(), params(25.5, 16));
        assert_eq!(
            Visibility::new(5, 5, params(200.0, 3)).params(),
            params(180.0, 3)
        );
        assert_eq!(
            Visibility::new(5, 5, params(-3.0, 3)).params(),
            params(0.0, 3)
        );
        assert_eq!(
            Visibility::new(5, 5, params(f32::NAN, 3)).params(),
            params(0.0, 3)
        );
        let p: FovParams = serde_json::from_str("{}").unwrap();
        assert_eq!(p, FovParams::default());
        let p: FovParams = serde_json::from_str(r#"{"range": 8}"#).unwrap();
        assert_eq!(p, params(25.5, 8));
        assert!(serde_json::from_str::<FovParams>(r#"{"rnage": 8}"#).is_err());
        let text = serde_json::to_string(&FovParams::default()).unwrap();
        assert_eq!(text, r#"{"half_angle_deg":25.5,"range":16}"#);
        assert!(
            format!("{:?}", Visibility::new(5, 5, FovParams::default()))
                .contains("cone_cells: 111")
        );
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn series_matches_libm() {
        for deg in [
            0.0, 1.0, 25.5, 30.0, 45.0, 60.0, 89.9, 90.0, 120.0, 179.0, 180.0,
        ] {
            let (s, c) = sin_cos_deg(deg);
            let x = deg.to_radians();
            assert!(
                (s - x.sin()).abs() < 1e-15 && (c - x.cos()).abs() < 1e-15,
                "{deg}"
            );
        }
        assert_eq!(div_round(1, 2), 0);
        assert_eq!(div_round(-1, 2), 0);
        assert_eq!(div_round(3, 2), 1);
        assert_eq!(div_round(-3, 2), -1);
        assert_eq!(div_round(2, 3), 1);
        assert_eq!(div_round(-5, 3), -2);
        assert_eq!(
            line_between(4, 2).collect::<Vec<_>>(),
            vec![(1, 0), (2, 1), (3, 1)]
        );
    }
}
