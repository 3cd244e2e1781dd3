//! An agent's belief: what it has seen, been told, or read from markers.

use super::comms::{Message, MsgId, MsgKind, RoomStatus};
use super::plan_map::PlanMap;
use super::view::AgentView;
use crate::grid::layout::{AGENT, CARRIED, OBJECT, STATE, object};
use crate::grid::{MarkerKind, N_AGENTS, OwnEvent, SignalResult};
use crate::map::{AreaIdx, CellIdx, VictimType};
use crate::role::Role;
use std::collections::BTreeMap;

/// What an agent believes about one victim (keyed by the cell it lies on).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VictimInfo {
    /// Type, when known (the medic sees it; others learn it from markers or chat).
    pub vtype: Option<VictimType>,
    /// Known to be a regular (A or B) victim.
    pub regular: bool,
    pub stabilized: bool,
    /// Step of the last confirmation.
    pub seen: u32,
    /// Confirmed by the agent's own eyes (not only reported).
    pub direct: bool,
}

impl VictimInfo {
    pub fn critical(&self) -> bool {
        self.vtype == Some(VictimType::C)
    }
}

/// Where a teammate was last seen or said to be.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Mate {
    pub cell: Option<CellIdx>,
    pub step: u32,
    pub carrying: bool,
}

/// Belief about one room.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RoomBelief {
    /// Walkable cells never seen.
    pub unseen: u32,
    /// Step + 1 of the last completed search (0: never).
    pub searched: u32,
    /// Last signal-plate reading or report, and the step it was first heard
    /// (a repeated reading of the same status is no news).
    pub signal: Option<(RoomStatus, u32)>,
    /// Known to hold a threat plate.
    pub threat: bool,
    /// A "critical victim" marker was seen in the room (step + 1).
    pub critical_mark: u32,
    /// A "regular victim" marker was seen in the room (step + 1).
    pub regular_mark: u32,
    /// The engineer has put a threat marker at its door.
    pub threat_marked: bool,
    /// A teammate said it would search the room (agent, step).
    pub heading: Option<(u8, u32)>,
}

/// What an agent believes about one room, summed up (for displays and logs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RoomSummary {
    /// Unstabilized victims believed in the room, by type (A, B, C); regular
    /// victims of unknown type count in `unknown_regular`.
    pub unstabilized: [u32; 3],
    pub unknown_regular: u32,
    /// Stabilized victims waiting in the room.
    pub stabilized: u32,
    /// Cells with rubble last seen.
    pub rubble_cells: u32,
    /// Walkable cells never seen.
    pub unseen_cells: u32,
    /// Visited: searched at least once (by the agent, or a teammate said so).
    pub searched: bool,
    pub threat: bool,
}

/// Changes worth reconsidering the current task for.
#[derive(Clone, Debug, Default)]
pub struct News {
    pub new_victim: bool,
    pub victim_changed: bool,
    /// Cells of victims seen for the first time this step.
    pub found: Vec<CellIdx>,
}

#[derive(Clone, Debug)]
pub struct Belief {
    pub me: usize,
    pub role: Role,
    /// Step + 1 at which each cell was last seen (0: never).
    pub seen: Vec<u32>,
    /// Rubble height as last seen.
    pub rubble: Vec<u8>,
    /// Opacity as the agent believes it (plan plus rubble of two blocks or more).
    pub opaque: Vec<bool>,
    plan_opaque: Vec<bool>,
    /// Believed zone type per cell: 0 none, 1 + type index, 4 unknown type.
    pub zone: Vec<u8>,
    /// Threat plates known (seen, stepped on, or told about).
    pub threat: Vec<bool>,
    /// Threat plates known to have collapsed, and when.
    pub collapsed: BTreeMap<CellIdx, u32>,
    /// Signal plates seen.
    pub signal: Vec<bool>,
    pub victims: BTreeMap<CellIdx, VictimInfo>,
    /// Cells holding a believed victim (mirror of `victims` for fast lookups).
    pub occupied: Vec<bool>,
    /// Victim types learned from markers or chat, by cell.
    pub hints: BTreeMap<CellIdx, VictimType>,
    /// Markers on the shared map as last seen (cell, code).
    pub markers: Vec<(CellIdx, u8)>,
    pub mates: [Mate; N_AGENTS],
    pub rooms: Vec<RoomBelief>,
    /// SOS markers not placed by the agent (cell, placer).
    pub sos: Vec<(CellIdx, u8)>,
    /// Rubble markers not placed by the agent (cell, placer): a teammate
    /// asks the engineer to clear there.
    pub rubble_marks: Vec<(CellIdx, u8)>,
    /// Step + 1 of each teammate's last sign of life: a message, a move
    /// seen, a marker it placed (0: none yet).
    pub active: [u32; N_AGENTS],
    /// Teammates that said they are trapped (the request), until they say
    /// they are free.
    pub trapped: [Option<MsgId>; N_AGENTS],
    /// Bumped whenever a blocking element appears or disappears.
    pub version: u32,
    /// The code of what the agent carries, as its own cell shows it.
    pub carried_code: u8,
}

impl Belief {
    pub fn new(plan: &PlanMap, me: usize) -> Belief {
        let n = plan.len();
        let mut rooms = vec![RoomBelief::default(); plan.area_ids.len()];
        for &r in &plan.rooms {
            rooms[r as usize].unseen = plan.area_cells[r as usize].len() as u32;
        }
        Belief {
            me,
            role: plan.roles[me],
            seen: vec![0; n],
            rubble: vec![0; n],
            opaque: plan.opaque.clone(),
            plan_opaque: plan.opaque.clone(),
            zone: plan.zone_prior.clone(),
            threat: vec![false; n],
            collapsed: BTreeMap::new(),
            signal: vec![false; n],
            victims: BTreeMap::new(),
            occupied: vec![false; n],
            hints: BTreeMap::new(),
            markers: Vec::new(),
            mates: [Mate::default(); N_AGENTS],
            rooms,
            sos: Vec::new(),
            rubble_marks: Vec::new(),
            active: [0; N_AGENTS],
            trapped: [None; N_AGENTS],
            version: 0,
            carried_code: 0,
        }
    }

    /// Can a non-engineer walk through `c` as far as the agent knows?
    #[inline]
    pub fn free(&self, plan: &PlanMap, c: CellIdx) -> bool {
        let i = c as usize;
        plan.walk[i] && self.rubble[i] == 0 && !self.occupied[i]
    }

    /// Updates the belief from the agent's view.
    pub fn observe(&mut self, plan: &PlanMap, view: &AgentView) -> News {
        let mut news = News::default();
        let step = view.step;
        let obs = view.obs;
        for (k, &c) in obs.cells.iter().enumerate() {
            let e = obs.contents[k];
            let i = c as usize;
            if self.seen[i] == 0
                && plan.walk[i]
                && let Some(r) = plan.room_of(c)
            {
                let rb = &mut self.rooms[r as usize];
                rb.unseen = rb.unseen.saturating_sub(1);
            }
            self.seen[i] = step + 1;
            match e[OBJECT] {
                object::VICTIM => {
                    self.set_rubble(c, 0);
                    self.see_victim(c, e[STATE], step, &mut news);
                }
                object::RUBBLE => {
                    self.set_rubble(c, e[STATE]);
                    self.victim_gone(c);
                }
                o => {
                    self.set_rubble(c, 0);
                    if self.victims.contains_key(&c) {
                        self.victim_gone(c);
                        news.victim_changed = true;
                    }
                    match o {
                        object::ZONE => self.zone[i] = e[STATE],
                        object::THREAT_PLATE => self.threat[i] = true,
                        object::SIGNAL_PLATE => self.signal[i] = true,
                        _ => {}
                    }
                }
            }
            if c == view.cell {
                self.carried_code = e[CARRIED];
            } else if e[AGENT] != 0 {
                let role = e[AGENT] - 1;
                if let Some(j) = self.identify(plan, role, c) {
                    if self.mates[j].cell.is_some_and(|old| old != c) {
                        // Seen somewhere else than before: it moves.
                        self.active[j] = step + 1;
                    }
                    self.mates[j] = Mate {
                        cell: Some(c),
                        step,
                        carrying: e[CARRIED] != 0,
                    };
                }
            }
        }
        if !view.blackout && obs.markers != self.markers {
            self.read_markers(plan, &obs.markers, step);
        }
        for &r in view.threat_rooms {
            if let Some(rb) = self.rooms.get_mut(r as usize) {
                rb.threat = true;
            }
        }
        for ev in view.events {
            if let OwnEvent::Collapse { cell } = ev {
                self.threat[*cell as usize] = true;
                self.collapsed.insert(*cell, step);
                if let Some(r) = plan.room_near(*cell) {
                    self.rooms[r as usize].threat = true;
                }
            }
            if let OwnEvent::Signal { rooms, result, .. } = ev {
                let status = match result {
                    SignalResult::NoVictim => RoomStatus::Clear,
                    SignalResult::RegularVictim => RoomStatus::Regular,
                    SignalResult::CriticalVictim => RoomStatus::Critical,
                };
                for &r in rooms {
                    if let Some(rb) = self.rooms.get_mut(r as usize)
                        && rb.signal.map(|(s, _)| s) != Some(status)
                    {
                        rb.signal = Some((status, step));
                    }
                }
            }
        }
        news
    }

    /// Which teammate with `role` stands on `c` (the nearest to where it was seen last).
    fn identify(&self, plan: &PlanMap, role: u8, c: CellIdx) -> Option<usize> {
        let mut best: Option<(u32, usize)> = None;
        for j in 0..N_AGENTS {
            if j == self.me || plan.roles[j] as u8 != role {
                continue;
            }
            let d = self.mates[j]
                .cell
                .map_or(u32::MAX - 1, |m| plan.manhattan(m, c));
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, j));
            }
        }
        best.map(|(_, j)| j)
    }

    fn set_rubble(&mut self, c: CellIdx, h: u8) {
        let i = c as usize;
        if (self.rubble[i] == 0) != (h == 0) {
            self.version = self.version.wrapping_add(1);
        }
        if (self.rubble[i] >= 2) != (h >= 2) {
            self.opaque[i] = h >= 2 || self.static_opaque(i);
        }
        self.rubble[i] = h;
    }

    /// A teammate said the rubble on `c` is gone.
    pub fn told_cleared(&mut self, c: CellIdx) {
        self.set_rubble(c, 0);
    }

    /// Opaque on the plan (walls never change; rubble is tracked separately).
    fn static_opaque(&self, i: usize) -> bool {
        self.plan_opaque[i]
    }

    /// Forgets the victim at `c` (gone, picked up, evacuated).
    pub fn victim_gone(&mut self, c: CellIdx) -> Option<VictimInfo> {
        let v = self.victims.remove(&c);
        if v.is_some() {
            self.occupied[c as usize] = false;
            self.version = self.version.wrapping_add(1);
        }
        v
    }

    fn insert_victim(&mut self, c: CellIdx, info: VictimInfo) {
        self.occupied[c as usize] = true;
        self.victims.insert(c, info);
    }

    fn see_victim(&mut self, c: CellIdx, code: u8, step: u32, news: &mut News) {
        let (vtype, regular, stabilized) = match code {
            1 => (Some(VictimType::A), true, false),
            2 => (Some(VictimType::B), true, false),
            3 => (Some(VictimType::C), false, false),
            4 => (Some(VictimType::A), true, true),
            5 => (Some(VictimType::B), true, true),
            6 => (Some(VictimType::C), false, true),
            7 => (None, true, false),
            _ => (None, false, true),
        };
        let prev = self.victims.get(&c).copied();
        let hint = self.hints.get(&c).copied();
        let mut info = VictimInfo {
            vtype,
            regular,
            stabilized,
            seen: step,
            direct: true,
        };
        if let Some(p) = prev {
            if info.vtype.is_none() {
                info.vtype = p.vtype;
            }
            info.regular |= p.regular;
            if p.stabilized != stabilized || !p.direct {
                news.victim_changed = true;
            }
        } else {
            news.new_victim = true;
            news.found.push(c);
            self.version = self.version.wrapping_add(1);
        }
        if info.vtype.is_none()
            && let Some(h) = hint
            && (!info.regular || !h.is_critical())
        {
            info.vtype = Some(h);
        }
        if info.vtype.is_some_and(|t| !t.is_critical()) {
            info.regular = true;
        }
        self.insert_victim(c, info);
    }

    /// A victim reported by a teammate or a marker (kept unless seen more recently).
    pub fn report_victim(
        &mut self,
        c: CellIdx,
        vtype: Option<VictimType>,
        critical: bool,
        stabilized: bool,
        step: u32,
    ) -> bool {
        if self.seen[c as usize] > step + 1 {
            return false;
        }
        let vtype = if critical { Some(VictimType::C) } else { vtype };
        match self.victims.get_mut(&c) {
            Some(v) => {
                if v.vtype.is_none() {
                    v.vtype = vtype;
                }
                if stabilized && !v.stabilized {
                    v.stabilized = true;
                }
                v.regular |= vtype.is_some_and(|t| !t.is_critical());
                false
            }
            None => {
                if self.seen[c as usize] == step + 1 {
                    // Seen this very step without a victim.
                    return false;
                }
                self.insert_victim(
                    c,
                    VictimInfo {
                        vtype,
                        regular: vtype.is_some_and(|t| !t.is_critical()),
                        stabilized,
                        seen: step,
                        direct: false,
                    },
                );
                self.version = self.version.wrapping_add(1);
                true
            }
        }
    }

    fn read_markers(&mut self, plan: &PlanMap, now: &[(CellIdx, u8)], step: u32) {
        let old: BTreeMap<CellIdx, u8> = self.markers.iter().copied().collect();
        let new: BTreeMap<CellIdx, u8> = now.iter().copied().collect();
        for (&c, &code) in &old {
            if new.get(&c) != Some(&code) {
                let kind = MarkerKind::from_code(code & 0x0f);
                if matches!(
                    kind,
                    Some(
                        MarkerKind::Abrasion | MarkerKind::BoneDamage | MarkerKind::CriticalVictim
                    )
                ) {
                    self.hints.remove(&c);
                }
                if kind == Some(MarkerKind::Sos) {
                    self.sos.retain(|&(s, _)| s != c);
                }
                if kind == Some(MarkerKind::Rubble) {
                    self.rubble_marks.retain(|&(s, _)| s != c);
                }
            }
        }
        for (&c, &code) in &new {
            if old.get(&c) == Some(&code) {
                continue;
            }
            let placer = (code >> 4).saturating_sub(1);
            let Some(kind) = MarkerKind::from_code(code & 0x0f) else {
                continue;
            };
            if (placer as usize) < N_AGENTS && placer as usize != self.me {
                // A teammate placed (or replaced) a marker.
                self.active[placer as usize] = step + 1;
            }
            let room = plan.room_near(c);
            match kind {
                MarkerKind::Abrasion | MarkerKind::BoneDamage => {
                    let t = if kind == MarkerKind::Abrasion {
                        VictimType::A
                    } else {
                        VictimType::B
                    };
                    self.hints.insert(c, t);
                    if let Some(v) = self.victims.get_mut(&c) {
                        v.vtype = Some(t);
                        v.regular = true;
                    }
                }
                MarkerKind::CriticalVictim => {
                    self.hints.insert(c, VictimType::C);
                    if let Some(r) = room {
                        self.rooms[r as usize].critical_mark = step + 1;
                    }
                    if let Some(v) = self.victims.get_mut(&c) {
                        v.vtype = Some(VictimType::C);
                    } else if placer as usize != self.me {
                        self.report_victim(c, Some(VictimType::C), true, false, step);
                    }
                }
                MarkerKind::RegularVictim => {
                    if let Some(r) = room {
                        self.rooms[r as usize].regular_mark = step + 1;
                    }
                    if placer as usize != self.me
                        && self.report_victim(c, None, false, false, step)
                        && let Some(v) = self.victims.get_mut(&c)
                    {
                        v.regular = true;
                    }
                }
                MarkerKind::NoVictim => {
                    if let Some(r) = room
                        && placer as usize != self.me
                    {
                        let rb = &mut self.rooms[r as usize];
                        rb.searched = rb.searched.max(step + 1);
                    }
                }
                MarkerKind::Threat => {
                    if let Some(r) = room {
                        self.rooms[r as usize].threat = true;
                        self.rooms[r as usize].threat_marked = true;
                    }
                }
                MarkerKind::Sos => {
                    if placer as usize != self.me {
                        self.sos.push((c, placer));
                    }
                }
                MarkerKind::Rubble => {
                    if placer as usize != self.me && !self.rubble_marks.iter().any(|&(m, _)| m == c)
                    {
                        self.rubble_marks.push((c, placer));
                    }
                }
            }
        }
        self.markers.clear();
        self.markers.extend_from_slice(now);
    }

    /// Updates the belief from a teammate's message.
    pub fn hear(&mut self, plan: &PlanMap, m: &Message) {
        if m.from as usize == self.me {
            return;
        }
        let step = m.step;
        if let Some(a) = self.active.get_mut(m.from as usize) {
            *a = (*a).max(step + 1);
        }
        match &m.kind {
            MsgKind::Gather { victim, .. } => {
                self.report_victim(*victim, Some(VictimType::C), true, false, step);
            }
            MsgKind::MoveVictim {
                victim,
                victim_type,
                ..
            } => {
                if let Some(t) = victim_type {
                    self.hints.insert(*victim, *t);
                }
                self.report_victim(
                    *victim,
                    *victim_type,
                    victim_type.is_some_and(|t| t.is_critical()),
                    true,
                    step,
                );
            }
            MsgKind::VictimFound {
                victim,
                victim_type,
                critical,
                ..
            } => {
                self.report_victim(*victim, *victim_type, *critical, false, step);
            }
            MsgKind::Room { room, status } => {
                if let Some(rb) = self.rooms.get_mut(*room as usize) {
                    if *status == RoomStatus::Clear {
                        rb.searched = rb.searched.max(step + 1);
                    } else {
                        if rb.signal.map(|(s, _)| s) != Some(*status) {
                            rb.signal = Some((*status, step));
                        }
                    }
                }
            }
            MsgKind::ThreatPlate { cell, room } => {
                self.threat[*cell as usize] = true;
                self.collapsed.insert(*cell, step);
                if let Some(rb) = self.rooms.get_mut(*room as usize) {
                    rb.threat = true;
                }
            }
            MsgKind::ThreatRooms { rooms } => {
                for &r in rooms {
                    if let Some(rb) = self.rooms.get_mut(r as usize) {
                        rb.threat = true;
                    }
                }
            }
            MsgKind::Heading { room } => {
                if let Some(rb) = self.rooms.get_mut(*room as usize) {
                    rb.heading = Some((m.from, step));
                }
                // Roughly where the speaker will be.
                let mate = &mut self.mates[m.from as usize];
                if mate.step <= step
                    && let Some(&c) = plan.centre.get(*room as usize)
                {
                    mate.cell = Some(c);
                    mate.step = step;
                }
            }
            MsgKind::Trapped { cell, .. } => {
                // (Its rubble list is for the engineer's digging.)
                self.mates[m.from as usize].cell = Some(*cell);
                self.mates[m.from as usize].step = step;
                self.trapped[m.from as usize] = Some(m.id);
            }
            MsgKind::Done { request } if self.trapped[m.from as usize] == Some(*request) => {
                // It is free again.
                self.trapped[m.from as usize] = None;
            }
            MsgKind::NeedMedic {
                victim, critical, ..
            } => {
                if self.report_victim(*victim, None, *critical, false, step)
                    && !*critical
                    && let Some(v) = self.victims.get_mut(victim)
                {
                    v.regular = true;
                }
                // The caller waits by the victim.
                let mate = &mut self.mates[m.from as usize];
                if mate.step <= step {
                    mate.cell = Some(*victim);
                    mate.step = step;
                }
            }
            MsgKind::Evacuating => self.mates[m.from as usize].carrying = true,
            _ => {}
        }
    }

    /// The belief about room `r` in numbers.
    pub fn room_summary(&self, plan: &PlanMap, r: AreaIdx) -> RoomSummary {
        let mut s = RoomSummary::default();
        for (&c, v) in &self.victims {
            if plan.area[c as usize] != r {
                continue;
            }
            if v.stabilized {
                s.stabilized += 1;
            } else {
                match v.vtype {
                    Some(t) => s.unstabilized[t.index()] += 1,
                    None => s.unknown_regular += 1,
                }
            }
        }
        if let Some(cells) = plan.area_cells.get(r as usize) {
            s.rubble_cells = cells
                .iter()
                .filter(|&&c| self.rubble[c as usize] > 0)
                .count() as u32;
        }
        if let Some(rb) = self.rooms.get(r as usize) {
            s.unseen_cells = rb.unseen;
            s.searched = rb.searched > 0;
            s.threat = rb.threat;
        }
        s
    }

    /// Unstabilized victims believed to be in room `r`: (regular, critical).
    pub fn open_victims_in(&self, plan: &PlanMap, r: AreaIdx) -> (u32, u32) {
        let mut out = (0, 0);
        for (&c, v) in &self.victims {
            if !v.stabilized && plan.area[c as usize] == r {
                if v.critical() {
                    out.1 += 1;
                } else {
                    out.0 += 1;
                }
            }
        }
        out
    }
}
