//! Grid path planning: A* over (cell, heading) states with turning costs, and
//! Dijkstra distance fields for task valuation.
//!
//! Costs are in centisteps (1/100 of a simulator step): a turn costs one step,
//! a cell forward costs `100 / v` for a speed of `v` cells per step, and for the
//! engineer a rubble cell adds one step per block it must clear.

use super::plan_map::PlanMap;
use crate::grid::Dir;
use crate::map::CellIdx;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Marks a cell the agent cannot (or will not) enter.
pub const BLOCKED: u32 = u32::MAX;

/// How the goal of a plan is reached.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GoalKind {
    /// Stand on one of the cells.
    Stand,
    /// Stand next to one of the cells, facing it.
    Face,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Goal {
    pub kind: GoalKind,
    pub cells: Vec<CellIdx>,
}

impl Goal {
    pub fn stand(cells: Vec<CellIdx>) -> Goal {
        Goal {
            kind: GoalKind::Stand,
            cells,
        }
    }
    pub fn face(cells: Vec<CellIdx>) -> Goal {
        Goal {
            kind: GoalKind::Face,
            cells,
        }
    }
    /// Does the pose `(cell, dir)` satisfy the goal?
    pub fn reached(&self, plan: &PlanMap, cell: CellIdx, dir: Dir) -> bool {
        match self.kind {
            GoalKind::Stand => self.cells.contains(&cell),
            GoalKind::Face => plan
                .step(cell, dir)
                .is_some_and(|f| self.cells.contains(&f)),
        }
    }
}

/// Scratch buffers for planning, reused across calls and agents.
#[derive(Clone, Debug)]
pub struct Planner {
    n: usize,
    g: Vec<u32>,
    parent: Vec<u32>,
    stamp: Vec<u32>,
    closed: Vec<u32>,
    generation: u32,
    heap: BinaryHeap<Reverse<(u32, u32)>>,
    mask: Vec<u32>,
    mask_gen: u32,
    dist: Vec<u32>,
    dist_stamp: Vec<u32>,
    dist_gen: u32,
    /// States expanded by the last search (for profiling).
    pub expanded: usize,
}

impl Planner {
    pub fn new(plan: &PlanMap) -> Planner {
        let n = plan.len();
        Planner {
            n,
            g: vec![0; n * 4],
            parent: vec![0; n * 4],
            stamp: vec![0; n * 4],
            closed: vec![0; n * 4],
            generation: 0,
            heap: BinaryHeap::new(),
            mask: vec![0; n],
            mask_gen: 0,
            dist: vec![BLOCKED; n],
            dist_stamp: vec![0; n],
            dist_gen: 0,
            expanded: 0,
        }
    }

    fn next_generation(&mut self) {
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.stamp.fill(0);
            self.closed.fill(0);
            self.generation = 1;
        }
    }

    fn set_mask(&mut self, cells: &[CellIdx]) {
        self.mask_gen = self.mask_gen.wrapping_add(1);
        if self.mask_gen == 0 {
            self.mask.fill(0);
            self.mask_gen = 1;
        }
        for &c in cells {
            self.mask[c as usize] = self.mask_gen;
        }
    }

    #[inline]
    fn in_mask(&self, c: CellIdx) -> bool {
        self.mask[c as usize] == self.mask_gen
    }

    /// A* from `(start, dir)` to `goal`. `cost(c)` is the cost of entering `c`
    /// ([`BLOCKED`] if it cannot be entered); `turn` the cost of a turn;
    /// `min_cost` a lower bound of `cost` (for the heuristic). Writes the poses
    /// from start to goal into `path`; false if the goal cannot be reached within
    /// `max_expansions`.
    #[allow(clippy::too_many_arguments)]
    pub fn astar(
        &mut self,
        plan: &PlanMap,
        start: CellIdx,
        dir: Dir,
        goal: &Goal,
        turn: u32,
        min_cost: u32,
        max_expansions: usize,
        cost: impl Fn(CellIdx) -> u32,
        path: &mut Vec<(CellIdx, Dir)>,
    ) -> bool {
        path.clear();
        self.expanded = 0;
        if goal.cells.is_empty() {
            return false;
        }
        self.set_mask(&goal.cells);
        self.next_generation();
        let w = plan.width;
        let (mut r0, mut r1, mut c0, mut c1) = (usize::MAX, 0, usize::MAX, 0);
        for &c in &goal.cells {
            let (r, col) = plan.row_col(c);
            r0 = r0.min(r);
            r1 = r1.max(r);
            c0 = c0.min(col);
            c1 = c1.max(col);
        }
        let face = goal.kind == GoalKind::Face;
        let h = |c: CellIdx| -> u32 {
            let (r, col) = (c as usize / w, c as usize % w);
            let dr = if r < r0 { r0 - r } else { r.saturating_sub(r1) };
            let dc = if col < c0 {
                c0 - col
            } else {
                col.saturating_sub(c1)
            };
            let d = (dr + dc) as u32;
            let d = if face { d.saturating_sub(1) } else { d };
            d * min_cost
        };
        let s0 = start * 4 + dir as u32;
        let gen_ = self.generation;
        self.g[s0 as usize] = 0;
        self.stamp[s0 as usize] = gen_;
        self.parent[s0 as usize] = s0;
        self.heap.clear();
        self.heap.push(Reverse((h(start), s0)));
        let mut found = None;
        while let Some(Reverse((_, s))) = self.heap.pop() {
            let si = s as usize;
            if self.closed[si] == gen_ {
                continue;
            }
            self.closed[si] = gen_;
            let cell = s / 4;
            let d = Dir::ALL[(s % 4) as usize];
            let reached = match goal.kind {
                GoalKind::Stand => self.in_mask(cell),
                GoalKind::Face => plan.step(cell, d).is_some_and(|f| self.in_mask(f)),
            };
            if reached {
                found = Some(s);
                break;
            }
            self.expanded += 1;
            if self.expanded > max_expansions {
                break;
            }
            let g = self.g[si];
            let relax = |ns: u32, ng: u32, hh: u32, this: &mut Planner| {
                let ni = ns as usize;
                if this.closed[ni] == gen_ {
                    return;
                }
                if this.stamp[ni] != gen_ || ng < this.g[ni] {
                    this.stamp[ni] = gen_;
                    this.g[ni] = ng;
                    this.parent[ni] = s;
                    this.heap.push(Reverse((ng + hh, ns)));
                }
            };
            let hc = h(cell);
            relax(cell * 4 + d.left() as u32, g + turn, hc, self);
            relax(cell * 4 + d.right() as u32, g + turn, hc, self);
            if let Some(nc) = plan.step(cell, d) {
                let k = cost(nc);
                if k != BLOCKED {
                    relax(nc * 4 + d as u32, g + k, h(nc), self);
                }
            }
        }
        let Some(mut s) = found else {
            return false;
        };
        loop {
            path.push((s / 4, Dir::ALL[(s % 4) as usize]));
            let p = self.parent[s as usize];
            if p == s {
                break;
            }
            s = p;
        }
        path.reverse();
        true
    }

    /// Dijkstra distances (without turning costs) from `start` to every cell;
    /// [`BLOCKED`] where unreachable. The start cell is always entered at cost 0.
    pub fn distances(
        &mut self,
        plan: &PlanMap,
        start: CellIdx,
        cost: impl Fn(CellIdx) -> u32,
    ) -> &[u32] {
        self.dist_field(plan, start, &cost, |_| false);
        &self.dist
    }

    /// The nearest cell satisfying `pred` by Dijkstra distance, with its distance.
    pub fn nearest(
        &mut self,
        plan: &PlanMap,
        start: CellIdx,
        cost: impl Fn(CellIdx) -> u32,
        pred: impl Fn(CellIdx) -> bool,
    ) -> Option<(CellIdx, u32)> {
        self.dist_field(plan, start, &cost, pred)
    }

    /// The last distance field computed by [`Planner::distances`].
    pub fn dist(&self) -> &[u32] {
        &self.dist
    }

    fn dist_field(
        &mut self,
        plan: &PlanMap,
        start: CellIdx,
        cost: &impl Fn(CellIdx) -> u32,
        stop: impl Fn(CellIdx) -> bool,
    ) -> Option<(CellIdx, u32)> {
        debug_assert_eq!(self.n, plan.len());
        self.dist.fill(BLOCKED);
        self.dist_gen = self.dist_gen.wrapping_add(1);
        if self.dist_gen == 0 {
            self.dist_stamp.fill(0);
            self.dist_gen = 1;
        }
        let gen_ = self.dist_gen;
        self.heap.clear();
        self.dist[start as usize] = 0;
        self.heap.push(Reverse((0, start)));
        while let Some(Reverse((d, c))) = self.heap.pop() {
            let ci = c as usize;
            if self.dist_stamp[ci] == gen_ {
                continue;
            }
            self.dist_stamp[ci] = gen_;
            if stop(c) {
                self.heap.clear();
                return Some((c, d));
            }
            for dir in Dir::ALL {
                let Some(nc) = plan.step(c, dir) else {
                    continue;
                };
                let k = cost(nc);
                if k == BLOCKED {
                    continue;
                }
                let nd = d + k;
                if nd < self.dist[nc as usize] {
                    self.dist[nc as usize] = nd;
                    self.heap.push(Reverse((nd, nc)));
                }
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{GridConfig, GridSim, ascii};

    fn plan(rows: &[&str]) -> PlanMap {
        let config = GridConfig {
            planning: false,
            ..GridConfig::default()
        };
        let sim = GridSim::with_scenario(ascii::scenario(rows).unwrap(), config, 1).unwrap();
        PlanMap::new(&sim)
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn astar_goes_around_walls_and_faces_the_target() {
        let p = plan(&["#######", "#.....#", "#.###.#", "#.....#", "#######"]);
        let mut planner = Planner::new(&p);
        let cost = |c: CellIdx| if p.walk[c as usize] { 100 } else { BLOCKED };
        let (start, target) = (p.idx(1, 1), p.idx(3, 5));
        let mut path = Vec::new();
        let goal = Goal::face(vec![target]);
        assert!(planner.astar(&p, start, Dir::East, &goal, 100, 100, 1000, cost, &mut path));
        let &(end, dir) = path.last().unwrap();
        assert!(goal.reached(&p, end, dir));
        assert!(path.iter().all(|&(c, _)| p.walk[c as usize]));
        // Consecutive poses differ by one turn or one cell forward.
        for w in path.windows(2) {
            let ((c0, d0), (c1, d1)) = (w[0], w[1]);
            assert!(
                (c0 == c1 && (d1 == d0.left() || d1 == d0.right()))
                    || (d0 == d1 && p.step(c0, d0) == Some(c1))
            );
        }
        // A sealed target cannot be reached.
        let blocked = |c: CellIdx| {
            if c == p.idx(3, 4) || c == p.idx(2, 5) {
                BLOCKED
            } else {
                cost(c)
            }
        };
        assert!(!planner.astar(
            &p,
            start,
            Dir::East,
            &goal,
            100,
            100,
            1000,
            blocked,
            &mut path
        ));
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn turning_costs_prefer_straight_routes() {
        // Two equally long routes from (1,1) to (3,5): with turns costing a
        // step, the route with fewer turns wins.
        let p = plan(&["#######", "#.....#", "#.....#", "#.....#", "#######"]);
        let mut planner = Planner::new(&p);
        let cost = |c: CellIdx| if p.walk[c as usize] { 100 } else { BLOCKED };
        let mut path = Vec::new();
        let goal = Goal::stand(vec![p.idx(3, 5)]);
        assert!(planner.astar(
            &p,
            p.idx(1, 1),
            Dir::East,
            &goal,
            100,
            100,
            1000,
            cost,
            &mut path
        ));
        let turns = path.windows(2).filter(|w| w[0].0 == w[1].0).count();
        assert_eq!(turns, 1, "east along the row, one turn, south: {path:?}");
        let d = planner.distances(&p, p.idx(1, 1), cost);
        assert_eq!(d[p.idx(3, 5) as usize], 600);
        assert_eq!(d[0], BLOCKED);
        let near = planner.nearest(&p, p.idx(1, 1), cost, |c| c == p.idx(2, 2));
        assert_eq!(near, Some((p.idx(2, 2), 200)));
    }
}
