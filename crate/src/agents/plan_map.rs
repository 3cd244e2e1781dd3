//! What every player knows before the mission starts: the building plan
//! (walls, furniture, doors, rooms and hallways, where the evacuation zones
//! are), the rules (points, the critical-victim radius, role speeds) and the
//! team's composition. Nothing here comes from the hidden state of a mission.

use crate::grid::{Dir, GridSim, HZ, N_AGENTS, Randomization};
use crate::map::{AreaIdx, AreaKind, CellIdx, NO_AREA, VictimType};
use crate::role::Role;

/// Static, public knowledge shared by the whole team.
#[derive(Clone, Debug)]
pub struct PlanMap {
    pub width: usize,
    pub height: usize,
    /// Cell walkable on the plan (floor or door).
    pub walk: Vec<bool>,
    /// Cell opaque on the plan (walls, tall furniture).
    pub opaque: Vec<bool>,
    /// Door cells.
    pub door: Vec<bool>,
    /// Area of each cell ([`NO_AREA`] for walls).
    pub area: Vec<AreaIdx>,
    /// Area ids (`A4`, `M3`, …), by area index.
    pub area_ids: Vec<String>,
    /// Areas where victims may lie (rooms and bathrooms).
    pub explorable: Vec<bool>,
    /// Walkable cells of each area.
    pub area_cells: Vec<Vec<CellIdx>>,
    /// Explorable areas in index order.
    pub rooms: Vec<AreaIdx>,
    /// Walkable cells outside evacuation zones.
    pub walkable_cells: usize,
    /// Walkable cells of explorable areas.
    pub room_cells_total: usize,
    /// Hallway areas.
    pub hallway: Vec<bool>,
    /// A central walkable cell of each area (its cell nearest the centroid).
    pub centre: Vec<CellIdx>,
    /// Door cells by which each area is entered (in the area or next to it).
    pub doors: Vec<Vec<CellIdx>>,
    /// Every evacuation-zone cell of the plan.
    pub zone_cells: Vec<CellIdx>,
    /// Evacuation zone of a cell on the plan: 0 none, 1 + victim type index,
    /// or [`ZONE_UNKNOWN`] when the mission permutes zone types.
    pub zone_prior: Vec<u8>,
    /// Points per regular and per critical victim.
    pub points: [u32; 2],
    /// Victims of each type in the mission (A, B, C), as the briefing says.
    pub victim_counts: [usize; 3],
    pub critical_radius: u32,
    pub triage_toggles: u32,
    pub roles: [Role; N_AGENTS],
    /// Speed limits in cells per step (free, carrying) of each agent.
    pub speeds: [(f64, f64); N_AGENTS],
    pub task_visibility: bool,
    pub markers: bool,
    pub signals: bool,
    pub planning_steps: u32,
    /// Steps before a threat plate can collapse again (a rule of the mission).
    pub collapse_rearm_steps: u32,
    pub total_steps: u32,
    /// Sum of the points of every victim (the mission's maximum M1).
    pub max_score: u32,
    pub origin_x: i32,
    pub origin_z: i32,
}

/// `zone_prior` value of a zone cell whose type is not known in advance.
pub const ZONE_UNKNOWN: u8 = 4;

impl PlanMap {
    /// The plan of `sim`'s building and the rules of its config. Reads only
    /// public knowledge: the static building, the config, the mission's
    /// briefing (victim counts, points, timing).
    pub fn new(sim: &GridSim) -> PlanMap {
        let b = sim.building();
        let cfg = sim.config();
        let n = b.len();
        let walk: Vec<bool> = (0..n as CellIdx).map(|c| b.cell(c).walkable()).collect();
        let area: Vec<AreaIdx> = (0..n as CellIdx).map(|c| b.area_of(c)).collect();
        let opaque: Vec<bool> = (0..n as CellIdx).map(|c| b.cell(c).opaque()).collect();
        let door: Vec<bool> = (0..n as CellIdx)
            .map(|c| b.cell(c) == crate::map::Cell::Door)
            .collect();
        let explorable: Vec<bool> = b
            .areas
            .iter()
            .map(|a| matches!(a.kind, AreaKind::Room | AreaKind::Bathroom))
            .collect();
        let mut area_cells = vec![Vec::new(); b.areas.len()];
        for c in 0..n as CellIdx {
            let a = area[c as usize];
            if a != NO_AREA && walk[c as usize] && b.zone_of(c).is_none() {
                area_cells[a as usize].push(c);
            }
        }
        let walkable_cells = area_cells.iter().map(Vec::len).sum::<usize>();
        let rooms: Vec<AreaIdx> = (0..b.areas.len() as AreaIdx)
            .filter(|&a| explorable[a as usize] && !area_cells[a as usize].is_empty())
            .collect();
        let room_cells_total = rooms.iter().map(|&r| area_cells[r as usize].len()).sum();
        let centre = area_cells
            .iter()
            .map(|cells| {
                if cells.is_empty() {
                    return 0;
                }
                let (mut sr, mut sc) = (0usize, 0usize);
                for &c in cells {
                    sr += c as usize / b.width;
                    sc += c as usize % b.width;
                }
                let (mr, mc) = (sr / cells.len(), sc / cells.len());
                *cells
                    .iter()
                    .min_by_key(|&&c| {
                        (c as usize / b.width).abs_diff(mr) + (c as usize % b.width).abs_diff(mc)
                    })
                    .expect("non-empty")
            })
            .collect();
        let mut doors: Vec<Vec<CellIdx>> = vec![Vec::new(); b.areas.len()];
        for c in 0..n as CellIdx {
            if b.cell(c) != crate::map::Cell::Door {
                continue;
            }
            let (r, col) = (c as usize / b.width, c as usize % b.width);
            let mut near = vec![area[c as usize]];
            if r > 0 {
                near.push(area[c as usize - b.width]);
            }
            if r + 1 < b.height {
                near.push(area[c as usize + b.width]);
            }
            if col > 0 {
                near.push(area[c as usize - 1]);
            }
            if col + 1 < b.width {
                near.push(area[c as usize + 1]);
            }
            near.sort_unstable();
            near.dedup();
            for a in near {
                if a != NO_AREA {
                    doors[a as usize].push(c);
                }
            }
        }
        let hallway = b
            .areas
            .iter()
            .map(|a| a.kind == AreaKind::Hallway)
            .collect();
        let zone_cells = (0..n as CellIdx)
            .filter(|&c| b.zone_of(c).is_some())
            .collect();
        let permuted = cfg.randomization == Randomization::All;
        let zone_prior = (0..n as CellIdx)
            .map(|c| match b.zone_of(c) {
                None => 0,
                Some(_) if permuted => ZONE_UNKNOWN,
                Some(z) => b.zones[z].victim_type.index() as u8 + 1,
            })
            .collect();
        let m = sim.mission();
        let speeds = std::array::from_fn(|i| {
            let (f, c) = cfg.roles[i].speeds();
            (f / HZ as f64, c / HZ as f64)
        });
        PlanMap {
            width: b.width,
            height: b.height,
            walk,
            opaque,
            door,
            area,
            area_ids: b.areas.iter().map(|a| a.id.clone()).collect(),
            explorable,
            area_cells,
            rooms,
            walkable_cells,
            room_cells_total,
            hallway,
            centre,
            doors,
            zone_cells,
            zone_prior,
            points: [m.points.regular, m.points.critical],
            victim_counts: m.victim_counts(),
            critical_radius: cfg.critical_radius,
            triage_toggles: cfg.triage_toggles,
            roles: cfg.roles,
            speeds,
            task_visibility: cfg.features.task_visibility,
            markers: cfg.features.markers,
            signals: cfg.features.signals,
            planning_steps: sim.planning_steps(),
            collapse_rearm_steps: m.collapse_rearm_s * HZ,
            total_steps: sim.total_steps(),
            max_score: m.max_score(),
            origin_x: b.origin_x,
            origin_z: b.origin_z,
        }
    }

    #[inline]
    pub fn len(&self) -> usize {
        self.walk.len()
    }

    #[inline]
    pub fn is_empty(&self) -> bool {
        self.walk.is_empty()
    }

    #[inline]
    pub fn row_col(&self, c: CellIdx) -> (usize, usize) {
        (c as usize / self.width, c as usize % self.width)
    }

    #[inline]
    pub fn idx(&self, row: usize, col: usize) -> CellIdx {
        (row * self.width + col) as CellIdx
    }

    /// The neighbour of `c` in direction `d`, if inside the grid.
    #[inline]
    pub fn step(&self, c: CellIdx, d: Dir) -> Option<CellIdx> {
        let (r, col) = self.row_col(c);
        match d {
            Dir::North if r > 0 => Some(c - self.width as CellIdx),
            Dir::South if r + 1 < self.height => Some(c + self.width as CellIdx),
            Dir::West if col > 0 => Some(c - 1),
            Dir::East if col + 1 < self.width => Some(c + 1),
            _ => None,
        }
    }

    /// Squared Euclidean distance between two cells.
    #[inline]
    pub fn dist2(&self, a: CellIdx, b: CellIdx) -> u32 {
        let (ar, ac) = self.row_col(a);
        let (br, bc) = self.row_col(b);
        let dr = ar.abs_diff(br) as u32;
        let dc = ac.abs_diff(bc) as u32;
        dr * dr + dc * dc
    }

    /// Manhattan distance between two cells.
    #[inline]
    pub fn manhattan(&self, a: CellIdx, b: CellIdx) -> u32 {
        let (ar, ac) = self.row_col(a);
        let (br, bc) = self.row_col(b);
        (ar.abs_diff(br) + ac.abs_diff(bc)) as u32
    }

    /// The explorable area of a cell, or of a cell within two steps of it
    /// (markers are often put in doorways, which belong to the hallway).
    pub fn room_near(&self, c: CellIdx) -> Option<AreaIdx> {
        let own = self.area[c as usize];
        if own != NO_AREA && self.explorable[own as usize] {
            return Some(own);
        }
        for d in Dir::ALL {
            let Some(n1) = self.step(c, d) else { continue };
            let a = self.area[n1 as usize];
            if a != NO_AREA && self.explorable[a as usize] {
                return Some(a);
            }
        }
        for d in Dir::ALL {
            let Some(n2) = self.step(c, d).and_then(|n| self.step(n, d)) else {
                continue;
            };
            let a = self.area[n2 as usize];
            if a != NO_AREA && self.explorable[a as usize] {
                return Some(a);
            }
        }
        None
    }

    /// The explorable area of a cell.
    #[inline]
    pub fn room_of(&self, c: CellIdx) -> Option<AreaIdx> {
        let a = self.area[c as usize];
        (a != NO_AREA && self.explorable[a as usize]).then_some(a)
    }

    /// Display name of an area for chat (`M3`), or `the hallway`.
    pub fn area_name(&self, a: AreaIdx) -> &str {
        if a == NO_AREA {
            "the hallway"
        } else {
            &self.area_ids[a as usize]
        }
    }

    /// Points of a victim type.
    #[inline]
    pub fn points_of(&self, t: VictimType) -> u32 {
        if t.is_critical() {
            self.points[1]
        } else {
            self.points[0]
        }
    }

    /// Agent index of the (first) agent with `role`.
    pub fn agent_with(&self, role: Role) -> Option<usize> {
        self.roles.iter().position(|&r| r == role)
    }
}
