//! What an agent sees: a field-of-view cone with occlusion, on the grid of 1 m
//! cells (the thesis's ASIST-like agent view).
//!
//! # The rule
//!
//! Offsets are `(d_row, d_col)` from the viewer's cell; rows grow southwards.
//! For a heading `dir`, an offset is `a` cells ahead (along [`Dir::delta`]) and
//! `l` cells to the right (along `dir.right().delta()`). With half-angle `θ`
//! ([`FovParams::half_angle_deg`]) and range `R` ([`FovParams::range`]), a cell
//! `c` is **visible** from `(cell, dir)` when
//!
//! * it is the viewer's own cell: always visible, and it never blocks sight,
//!   even if opaque; or
//! * all of:
//!   1. **cone**: `a² + l² ≤ R²` (squared distance between the cell centres,
//!      in integers), and the angle between the heading and the vector to `c`'s
//!      centre is at most `θ`, decided as `a·sin θ − |l|·cos θ ≥
//!      −1e-9·(|a| + |l|)` (and `a > 0` when `θ < 90°`); the tolerance puts
//!      cells exactly on the boundary (the diagonals when `θ = 45°`) inside;
//!   2. `c` is inside the grid;
//!   3. **line of sight**: the straight segment from the centre of the
//!      viewer's cell to the centre of `c` passes through the interior of no
//!      opaque cell other than those two. Touching a cell's edge or corner
//!      does not count, so a segment along an edge between two cells is
//!      blocked by neither, and one through a corner shared by two opaque
//!      cells passes (sight slips between diagonal neighbours).
//!
//! This is exact geometry, not an approximation of it: the cells a segment
//! crosses (its "ray") are found with integer arithmetic. It follows that an
//! opaque cell hides what lies behind it and is itself visible (you see the
//! wall); every cone cell of a convex open area holding the viewer (a
//! corridor, a rectangular room) is visible; a wall across the view hides all
//! behind it; a doorway shows a wedge (a one-cell doorway `d` cells straight
//! ahead shows the cells behind it with `(2d + 1)·|l| ≤ a`); the rule is
//! symmetric under the grid's rotations and reflections, and line of sight is
//! mutual (A's segment to B is B's to A: only the cones differ). The segment
//! between two cells of the grid never leaves it, so cells outside the grid
//! can neither be seen nor block. Opacity is the caller's: in the simulator,
//! walls, tall furniture and rubble at least 2 blocks high.
//!
//! # Determinism
//!
//! All geometry is decided once, in [`Visibility::new`]: distances and rays
//! with exact integers, and the cone with `f64` using only `+ − × ÷` (a Taylor
//! series for `sin θ` and `cos θ`, not the platform's libm, which may differ
//! by an ulp between native and wasm32). IEEE 754 makes those operations
//! bit-identical on every target, so the cone, and every visible list, are
//! identical on native and wasm32. Computing a view uses no floating point.
//!
//! # Cost
//!
//! Per heading, the cone cells are numbered in output order and split into
//! blocks of 128. Each cell on some cone cell's ray (a "blocker") has a 128-bit
//! shadow mask: the cone cells of the block whose ray it is on. A view ORs the
//! shadows of the opaque blockers, read by increasing distance, stopping early
//! once every cone cell whose ray is not fully read yet is hidden (indoors most
//! views stop after a few metres); the cone cells neither hidden nor off the
//! grid (four masks picked by the viewer's distance to each edge) are the view,
//! already in output order. No trigonometry, no allocation beyond the output,
//! no branch per blocker but the early exit test every 8. With the default
//! parameters a cone has 111 cells (own cell included) and 115 blockers (18 of
//! them just outside the cone). Memory and [`Visibility::new`]'s time grow
//! about as `R³`: fine for the simulator's ranges (up to 64), not for hundreds.
//!
//! [`Visibility::visible`] memoizes the lists per `(cell, dir)` in an arena.
//! [`Visibility::invalidate`] (opacity changed anywhere, O(1)) or
//! [`Visibility::invalidate_near`] (opacity of one cell changed: only the poses
//! within range of it, by tiles of 8 x 8 cells) keep the memo right.

use super::geom::Dir;
use crate::map::CellIdx;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::sync::Arc;

/// Default half-angle of the cone (degrees): 51° in total.
pub const DEFAULT_HALF_ANGLE_DEG: f32 = 25.5;
/// Default range (cells, Euclidean between centres).
pub const DEFAULT_RANGE: u16 = 16;
/// Default bound of the memo arena, in cells (4 MiB); the full Saturn building
/// needs about 0.9 M for every pose.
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

/// Up to 128 consecutive cone cells and the cells that can hide them.
#[derive(Clone, Debug)]
struct Block {
    /// Blockers by distance, padded to a multiple of [`STRIDE`] with the own
    /// cell (empty shadow): `d_row * width + d_col`.
    lin: Vec<i32>,
    /// Bit `k` of `shadows[i]`: blocker `i` is on the ray of cone cell
    /// `128 * block + k`.
    shadows: Vec<u128>,
    /// `done[j]`: the cone cells whose ray is within the first
    /// `STRIDE * (j + 1)` blockers.
    done: Vec<u128>,
    /// The cone cells on the grid when the viewer has `k` (capped at the reach)
    /// rows above, rows below, columns left, columns right: `edges[e][k]`.
    edges: [Vec<u128>; 4],
}

/// Blockers between two checks for an early exit.
const STRIDE: usize = 8;

/// The precomputed cone of one heading.
#[derive(Clone, Debug)]
struct Cone {
    /// Cone cells in output order (own cell first, then by distance).
    offsets: Vec<(i16, i16)>,
    lin: Vec<i32>,
    blocks: Vec<Block>,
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
    /// When the entry was computed (0: never).
    time: u32,
    start: u32,
    len: u32,
}

/// Side of the square tiles that [`Visibility::invalidate_near`] marks.
const TILE: usize = 8;

/// The memo of visible lists.
///
/// Time counts invalidations. An entry computed at time `t` is valid while
/// `t > flushed` (the last [`Visibility::invalidate`]) and `t > tiles[tile]`
/// (the last [`Visibility::invalidate_near`] within reach of the pose's tile).
#[derive(Debug)]
struct Memo {
    /// One per `(cell, dir)`, at `cell * 4 + dir`; allocated on first use,
    /// with `tile_of` (per cell) and `tiles` (per tile).
    slots: Vec<Slot>,
    tile_of: Vec<u32>,
    tiles: Vec<u32>,
    arena: Vec<CellIdx>,
    flushed: u32,
    /// Stamp of the next entry, above every invalidation so far.
    now: u32,
}

impl Memo {
    fn new() -> Memo {
        Memo {
            slots: Vec::new(),
            tile_of: Vec::new(),
            tiles: Vec::new(),
            arena: Vec::new(),
            flushed: 0,
            now: 1,
        }
    }

    #[inline]
    fn get(&self, cell: CellIdx, dir: Dir) -> Option<&[CellIdx]> {
        let slot = self.slots.get(cell as usize * 4 + dir as usize)?;
        let tile = self.tiles[self.tile_of[cell as usize] as usize];
        (slot.time > self.flushed && slot.time > tile).then(|| {
            let start = slot.start as usize;
            &self.arena[start..start + slot.len as usize]
        })
    }

    /// Moves time past an invalidation stamped `now`.
    fn tick(&mut self) {
        self.now += 1;
        if self.now == u32::MAX {
            // Four billion invalidations: start over.
            self.slots.fill(Slot::default());
            self.tiles.fill(0);
            self.arena.clear();
            self.flushed = 0;
            self.now = 1;
        }
    }
}

/// Field-of-view computation for one grid size and cone shape, with a memo of
/// the visible lists.
///
/// Cloning shares the precomputed cones and starts with an empty memo (which
/// is only a memo: results are the same).
pub struct Visibility {
    t: Arc<Tables>,
    memo: Memo,
    limit: usize,
}

impl Clone for Visibility {
    fn clone(&self) -> Self {
        Visibility {
            t: Arc::clone(&self.t),
            memo: Memo::new(),
            limit: self.limit,
        }
    }
}

impl fmt::Debug for Visibility {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let cone = &self.t.cones[0];
        f.debug_struct("Visibility")
            .field("width", &self.t.width)
            .field("height", &self.t.height)
            .field("params", &self.t.params)
            .field("cone_cells", &cone.offsets.len())
            .field(
                "blockers",
                &(cone.blocks.iter())
                    .map(|b| b.shadows.iter().filter(|&&s| s != 0).count())
                    .sum::<usize>(),
            )
            .field("cached_cells", &self.memo.arena.len())
            .field("cache_limit", &self.limit)
            .finish()
    }
}

impl Visibility {
    /// Precomputes the cones of the four headings for a `width` x `height` grid
    /// (about 0.4 ms with the default parameters; clones share them).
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
        // huge ranges cheap, and capping both axes alike keeps the headings
        // rotations of each other.
        let reach = i32::from(params.range).min(width.max(height) as i32 - 1);
        let (sin, cos) = sin_cos_deg(f64::from(half));
        let shape = Shape {
            range2: i64::from(params.range).pow(2),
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
            memo: Memo::new(),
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
    /// first, left before right, ahead before behind). The same for every
    /// cell, before occlusion and clipping to the grid.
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
    /// on its next request. O(1).
    pub fn invalidate(&mut self) {
        self.memo.arena.clear();
        self.memo.flushed = self.memo.now;
        self.memo.tick();
    }

    /// Tells the memo that the opacity of `cell` changed: the poses within the
    /// range of it are recomputed on their next request (by tiles of 8 x 8
    /// cells: at most 36 writes for R = 16), the others stay memoized. Their
    /// stale lists stay in the arena until it is flushed.
    pub fn invalidate_near(&mut self, cell: CellIdx) {
        let m = &mut self.memo;
        if m.slots.is_empty() {
            return;
        }
        let (w, h) = (self.t.width, self.t.height);
        let (r, c) = (cell as usize / w, cell as usize % w);
        let k = self.t.reach as usize;
        let tiles_w = w.div_ceil(TILE);
        let cols = c.saturating_sub(k) / TILE..=(c + k).min(w - 1) / TILE;
        for tr in r.saturating_sub(k) / TILE..=(r + k).min(h - 1) / TILE {
            m.tiles[tr * tiles_w + cols.start()..=tr * tiles_w + cols.end()].fill(m.now);
        }
        m.tick();
    }

    /// Bounds the memo arena to about `cells` cells (4 bytes each, default
    /// [`DEFAULT_CACHE_LIMIT`]); when it is full the memo is flushed. The
    /// per-pose index (52 bytes per grid cell) is allocated by the first
    /// [`Visibility::visible`] call.
    pub fn set_cache_limit(&mut self, cells: usize) {
        self.limit = cells.min(u32::MAX as usize);
        if self.memo.arena.len() > self.limit {
            self.invalidate();
        }
    }

    /// Cells currently held by the memo arena.
    pub fn cached_cells(&self) -> usize {
        self.memo.arena.len()
    }

    /// Visible cells (own cell first, then by increasing distance) from `cell`
    /// facing `dir`, given `opaque[i]` for every cell `i` (`width * height`
    /// entries). Memoized per `(cell, dir)`: after changing `opaque`, call
    /// [`Visibility::invalidate`] or [`Visibility::invalidate_near`].
    pub fn visible(&mut self, opaque: &[bool], cell: CellIdx, dir: Dir) -> &[CellIdx] {
        let (w, h) = (self.t.width, self.t.height);
        if self.memo.slots.is_empty() {
            let m = &mut self.memo;
            m.slots = vec![Slot::default(); w * h * 4];
            let tiles_w = w.div_ceil(TILE);
            m.tile_of = (0..w * h)
                .map(|i| ((i / w / TILE) * tiles_w + i % w / TILE) as u32)
                .collect();
            m.tiles = vec![0; tiles_w * h.div_ceil(TILE)];
        }
        // (Looked up twice to please the borrow checker; the second is cheap.)
        if self.memo.get(cell, dir).is_some() {
            return self.memo.get(cell, dir).unwrap_or_default();
        }
        if self.memo.arena.len() + self.cone_len() > self.limit {
            self.invalidate();
        }
        let m = &mut self.memo;
        let start = m.arena.len();
        self.t.compute_append(opaque, cell, dir, &mut m.arena);
        m.slots[cell as usize * 4 + dir as usize] = Slot {
            time: m.now,
            start: start as u32,
            len: (m.arena.len() - start) as u32,
        };
        &m.arena[start..]
    }

    /// The memoized list of `(cell, dir)` under the current opacity, as the
    /// last [`Visibility::visible`] call for it returned; empty if there is
    /// none (a visible list is never empty: it holds the own cell).
    pub fn cached(&self, cell: CellIdx, dir: Dir) -> &[CellIdx] {
        self.memo.get(cell, dir).unwrap_or_default()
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
        let (r, c) = (cell as usize / w, cell as usize % w);
        // Room to each edge, capped at the reach: selects the on-grid masks.
        let k = self.reach as usize;
        let room = [r.min(k), (h - 1 - r).min(k), c.min(k), (w - 1 - c).min(k)];
        let base = (r * w + c) as i32;
        let last = opaque.len() - 1;
        out.reserve(cone.offsets.len());
        for (b, block) in cone.blocks.iter().enumerate() {
            let on_grid = (0..4).fold(u128::MAX, |m, e| m & block.edges[e][room[e]]);
            let mut hidden = 0u128;
            let strides = block
                .lin
                .chunks_exact(STRIDE)
                .zip(block.shadows.chunks_exact(STRIDE));
            for (j, (lins, shadows)) in strides.enumerate() {
                for i in 0..STRIDE {
                    // An off-grid blocker only shadows off-grid cells (a
                    // segment between two cells of the grid stays in it),
                    // which are not output: reading any cell for it is fine,
                    // so clamp the index instead of testing row and column.
                    let o = opaque[((base + lins[i]) as u32 as usize).min(last)];
                    hidden |= shadows[i] & 0u128.wrapping_sub(u128::from(o));
                }
                // Stop when every cell whose ray is not read yet is hidden.
                if !hidden & !block.done[j] & on_grid == 0 {
                    break;
                }
            }
            let lin = &cone.lin[b * 128..];
            let mut bits = !hidden & on_grid;
            while bits != 0 {
                out.push((base + lin[bits.trailing_zeros() as usize]) as CellIdx);
                bits &= bits - 1;
            }
        }
    }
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

/// `sin` and `cos` of `deg` degrees (`0..=180`) with only `+ − × ÷`, so that
/// the result is bit-identical on every IEEE 754 target (the platform's libm
/// may differ). Accurate to a few ulp, far below the cone test's tolerance.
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

/// The cells whose interior the open segment between the centres of `(0, 0)`
/// and `(dr, dc)` crosses, in order, without those two: a walk that steps
/// across whichever cell border (row or column) the segment meets first, and
/// diagonally when it meets both at once (a corner).
fn ray_between(dr: i32, dc: i32) -> Vec<(i32, i32)> {
    let (nr, nc) = (i64::from(dr.abs()), i64::from(dc.abs()));
    let (sr, sc) = (dr.signum(), dc.signum());
    let (mut i, mut j) = (0i64, 0i64);
    let mut cells = Vec::new();
    while i < nr || j < nc {
        // The next row border is at t = (2i + 1) / 2nr, the column one at
        // (2j + 1) / 2nc (never, for a zero component).
        let (tr, tc) = ((2 * i + 1) * nc, (2 * j + 1) * nr);
        if tr <= tc && i < nr {
            i += 1;
        }
        if tc <= tr && j < nc {
            j += 1;
        }
        cells.push((sr * i as i32, sc * j as i32));
    }
    cells.pop();
    cells
}

/// Offsets in heading frame: `(ahead, right)` of `(d_row, d_col)`.
fn frame(dir: Dir, dr: i32, dc: i32) -> (i32, i32) {
    let (fr, fc) = dir.delta();
    let (rr, rc) = dir.right().delta();
    (dr * fr + dc * fc, dr * rr + dc * rc)
}

/// Sort key of an offset: distance, then nearest the heading, then left
/// first, then ahead first.
fn rank(dir: Dir, off: (i32, i32)) -> (i32, i32, i32, i32) {
    let (a, l) = frame(dir, off.0, off.1);
    (a * a + l * l, l.abs(), l, -a)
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
        offsets.sort_by_cached_key(|&o| rank(dir, o));

        let lin_of = |(dr, dc): (i32, i32)| dr * width as i32 + dc;
        let blocks = offsets
            .chunks(128)
            .map(|chunk| {
                // Blockers with their shadows, by distance (the order of the reads).
                let mut pairs: Vec<_> = (chunk.iter().enumerate())
                    .flat_map(|(k, &(dr, dc))| ray_between(dr, dc).into_iter().map(move |x| (x, k)))
                    .collect();
                pairs.sort_by_cached_key(|&(x, k)| (rank(dir, x), k));
                let mut blockers: Vec<((i32, i32), u128)> = Vec::new();
                // The number of blockers each cone cell's ray needs read.
                let mut needs = vec![0; chunk.len()];
                for (x, k) in pairs {
                    match blockers.last_mut() {
                        Some((y, shadow)) if *y == x => *shadow |= 1 << k,
                        _ => blockers.push((x, 1 << k)),
                    }
                    needs[k] = blockers.len();
                }
                while !blockers.len().is_multiple_of(STRIDE) {
                    blockers.push(((0, 0), 0));
                }
                let mut done = vec![0u128; blockers.len() / STRIDE];
                for (k, &n) in needs.iter().enumerate() {
                    for d in &mut done[n.div_ceil(STRIDE).saturating_sub(1)..] {
                        *d |= 1 << k;
                    }
                }
                let edge = |keep: &dyn Fn(i32, (i32, i32)) -> bool| -> Vec<u128> {
                    (0..=reach)
                        .map(|k| {
                            let cells = chunk.iter().enumerate();
                            cells
                                .filter(|&(_, &o)| keep(k, o))
                                .fold(0, |m, (i, _)| m | 1 << i)
                        })
                        .collect()
                };
                Block {
                    lin: blockers.iter().map(|&(x, _)| lin_of(x)).collect(),
                    shadows: blockers.iter().map(|&(_, s)| s).collect(),
                    done,
                    edges: [
                        edge(&|k, (dr, _)| dr >= -k),
                        edge(&|k, (dr, _)| dr <= k),
                        edge(&|k, (_, dc)| dc >= -k),
                        edge(&|k, (_, dc)| dc <= k),
                    ],
                }
            })
            .collect();
        Cone {
            lin: offsets.iter().map(|&o| lin_of(o)).collect(),
            offsets: offsets
                .iter()
                .map(|&(dr, dc)| (dr as i16, dc as i16))
                .collect(),
            blocks,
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

    /// The module's rule, written directly: scan every cell of the grid, test
    /// the cone with `atan2` and the segment against every opaque cell with
    /// exact fractions. Sorted in output order.
    fn reference(p: FovParams, m: &Map, cell: CellIdx, dir: Dir) -> Vec<CellIdx> {
        let (r0, c0) = m.rc(cell);
        let half = f64::from(p.half_angle_deg.clamp(0.0, 180.0));
        let range2 = i32::from(p.range).pow(2);
        let mut found = vec![((0, 0, 0, 0), cell)];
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
                let blocked = (0..m.h as i32).any(|i| {
                    (0..m.w as i32).any(|j| {
                        (i, j) != (r0, c0)
                            && (i, j) != (r, c)
                            && m.opaque[m.idx(i, j) as usize]
                            && segment_hits(dr.into(), dc.into(), (i - r0).into(), (j - c0).into())
                    })
                });
                if !blocked {
                    found.push(((a * a + l * l, l.abs(), l, -a), m.idx(r, c)));
                }
            }
        }
        found.sort();
        found.into_iter().map(|(_, i)| i).collect()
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
            assert_eq!(cone.blocks.len(), 1);
            let shadows = &cone.blocks[0].shadows;
            assert_eq!(shadows.len(), 120);
            assert_eq!(shadows.iter().filter(|&&s| s != 0).count(), 115);
            let mut blockers: Vec<_> = v.cone(d).flat_map(|(dr, dc)| ray_between(dr, dc)).collect();
            blockers.sort_unstable();
            blockers.dedup();
            assert_eq!(blockers.len(), 115);
            let outside = blockers.iter().filter(|&&o| !v.cone(d).any(|c| c == o));
            assert_eq!(outside.count(), 18);
            // Every offset is in range and within the half-angle.
            for (dr, dc) in v.cone(d).skip(1) {
                let (a, l) = frame(d, dr, dc);
                assert!(a > 0 && a * a + l * l <= 256, "{d:?} {dr},{dc}");
                assert!(f64::from(l.abs()).atan2(f64::from(a)).to_degrees() <= 25.5);
            }
            // The farthest cell straight ahead is at the range.
            assert!(v.cone(d).any(|o| frame(d, o.0, o.1) == (16, 0)));
            assert!(!v.cone(d).any(|o| frame(d, o.0, o.1) == (17, 0)));
            // tan 25.5° = 0.477: (2, 1) is out, (14, 6) in, (13, 7) out.
            assert!(!v.cone(d).any(|o| frame(d, o.0, o.1) == (2, 1)));
            assert!(v.cone(d).any(|o| frame(d, o.0, o.1) == (14, 6)));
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
        // Up to the wall: the whole cone; behind it: the segments that stay
        // within the door's columns while crossing its row (4 ± 0.5 ahead):
        // 4.5·|l|/a ≤ 0.5, i.e. 9·|l| ≤ a.
        let expect: Vec<_> = v
            .cone(Dir::North)
            .map(|(dr, dc)| frame(Dir::North, dr, dc))
            .filter(|&(a, l)| a <= 4 || 9 * l.abs() <= a)
            .collect();
        assert_eq!(seen, expect);
        let behind: Vec<_> = seen.iter().filter(|&&(a, _)| a > 4).collect();
        assert!(
            behind.contains(&&(15, 1)) && behind.contains(&&(15, -1)) && behind.contains(&&(5, 0))
        );
        assert_eq!(behind.len(), 26);
        assert!(!behind.contains(&&(8, 1)));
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
    fn rays_are_the_crossed_cells_in_order() {
        assert_eq!(
            ray_between(4, 2),
            vec![(1, 0), (1, 1), (2, 1), (3, 1), (3, 2)]
        );
        assert_eq!(ray_between(2, 1), vec![(1, 0), (1, 1)]);
        assert_eq!(ray_between(-3, -3), vec![(-1, -1), (-2, -2)]);
        assert_eq!(ray_between(0, -3), vec![(0, -1), (0, -2)]);
        assert_eq!(ray_between(1, 1), vec![]);
        for dr in -12..=12i32 {
            for dc in -12..=12i32 {
                let ray = ray_between(dr, dc);
                // Exactly the cells the segment crosses (brute force).
                let mut crossed = Vec::new();
                for i in dr.min(0)..=dr.max(0) {
                    for j in dc.min(0)..=dc.max(0) {
                        if (i, j) != (0, 0)
                            && (i, j) != (dr, dc)
                            && segment_hits(dr.into(), dc.into(), i.into(), j.into())
                        {
                            crossed.push((i, j));
                        }
                    }
                }
                let mut sorted = ray.clone();
                sorted.sort_unstable();
                assert_eq!(sorted, crossed, "{dr},{dc}");
                // In order: each step moves to a neighbour (8-connected), away from the origin.
                let path: Vec<_> = std::iter::once((0, 0))
                    .chain(ray)
                    .chain(std::iter::once((dr, dc)))
                    .collect();
                if (dr, dc) != (0, 0) {
                    assert!(path.windows(2).all(|p| {
                        let (a, b) = (p[0], p[1]);
                        (a != b)
                            && (b.0 - a.0).abs() <= 1
                            && (b.1 - a.1).abs() <= 1
                            && b.0.abs() >= a.0.abs()
                            && b.1.abs() >= a.1.abs()
                    }));
                }
            }
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn line_of_sight_is_mutual() {
        // With a full disc (180°), A sees B exactly when B sees A.
        let mut rng = Pcg64::seed_from_u64(8);
        let v = Visibility::new(30, 30, params(180.0, 10));
        for density in [0.1, 0.3] {
            let m = Map::random(30, 30, density, &mut rng);
            let views: Vec<Vec<CellIdx>> =
                (0..900).map(|c| compute(&v, &m, c, Dir::North)).collect();
            let mut pairs = 0;
            for a in 0..900 {
                for &b in &views[a as usize] {
                    assert!(views[b as usize].contains(&a), "{a} sees {b}");
                    pairs += 1;
                }
            }
            assert!(pairs > 9000, "{pairs}");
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
                if step % 25 == 0 {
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
        let (w, h) = (60, 40);
        let mut m = Map::random(w, h, 0.15, &mut rng);
        let mut v = Visibility::new(w, h, FovParams::default());
        let n = (w * h) as CellIdx;
        for _ in 0..8 {
            // Fill the memo with every pose, change one cell, check every pose.
            for cell in 0..n {
                for d in Dir::ALL {
                    v.visible(&m.opaque, cell, d);
                }
            }
            // West of the middle, so that some poses are out of its reach.
            let k = m.idx(rng.random_range(0..40), rng.random_range(0..20));
            m.opaque[k as usize] ^= true;
            v.invalidate_near(k);
            let (kr, kc) = m.rc(k);
            let mut kept = 0;
            for cell in 0..n {
                let (r, c) = m.rc(cell);
                let far = (r - kr).abs().max((c - kc).abs()) > 16 + 2 * TILE as i32;
                for d in Dir::ALL {
                    // Poses out of reach of the change keep their entry.
                    if far {
                        assert!(!v.cached(cell, d).is_empty());
                        kept += 1;
                    }
                    let got = v.visible(&m.opaque, cell, d).to_vec();
                    assert_eq!(got, compute(&v, &m, cell, d));
                }
            }
            assert!(kept > 0);
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn memo_survives_the_clock_wrapping() {
        let mut rng = Pcg64::seed_from_u64(13);
        let mut m = Map::random(20, 20, 0.2, &mut rng);
        let mut v = Visibility::new(20, 20, FovParams::default());
        v.visible(&m.opaque, 0, Dir::East);
        v.memo.now = u32::MAX - 3;
        for step in 0..40 {
            let k = rng.random_range(0..400);
            m.opaque[k as usize] ^= true;
            if step % 2 == 0 {
                v.invalidate();
            } else {
                v.invalidate_near(k);
            }
            for _ in 0..10 {
                let (cell, d) = (rng.random_range(0..400), Dir::ALL[rng.random_range(0..4)]);
                let got = v.visible(&m.opaque, cell, d).to_vec();
                assert_eq!(got, compute(&v, &m, cell, d));
            }
        }
        assert!(v.memo.now < 100);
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
        assert_eq!(h, 0x7c73_6ff3_45d2_bb4b);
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
        assert_eq!(c.len(), 18); // The 29 cells within 3, less the 11 behind.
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
            format!("{:?}", Visibility::new(50, 50, FovParams::default()))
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
    }
}
