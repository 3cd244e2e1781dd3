//! State and observation encodings.
//!
//! # Channel layout of a cell (`[u8; 6]`, the thesis's (ROW, COL, 6))
//! | channel | meaning |
//! |---|---|
//! | 0 `OBJECT` | 0 not seen, 1 floor, 2 wall, 3 tall furniture, 4 low furniture, 5 glass, 6 door, 7 rubble, 8 victim, 9 evacuation zone, 10 threat plate, 11 signal plate |
//! | 1 `STATE` | rubble: height 1–3; victim: [`victim code`](victim_code); zone: its victim type 1 A, 2 B, 3 C; else 0 |
//! | 2 `AGENT` | agent standing here: 0 none, 1 medic, 2 engineer, 3 transporter |
//! | 3 `DIR` | that agent's heading: 0 none, 1 north, 2 east, 3 south, 4 west |
//! | 4 `CARRIED` | victim code of what that agent carries, 0 none |
//! | 5 `MARKER` | marker: kind 1–8 in the low 4 bits, placer's agent index + 1 in the high 4 bits; 0 none |
//!
//! An object shadows the ones below it: victim > rubble > threat plate > signal
//! plate > zone > the static cell. Observations are the state masked by the
//! agent's visibility; markers are visible to everyone regardless of the field
//! of view (except during a blackout), as on the Study 3 client map.

use super::event::{Action, EventKind, Refusal, SignalResult};
use super::sim::{GridSim, N_AGENTS, VictimState};
use crate::map::{AreaIdx, Cell, CellIdx};
use crate::role::Role;
use serde::{Deserialize, Serialize};

pub const CHANNELS: usize = 6;
pub const OBJECT: usize = 0;
pub const STATE: usize = 1;
pub const AGENT: usize = 2;
pub const DIR: usize = 3;
pub const CARRIED: usize = 4;
pub const MARKER: usize = 5;

pub mod object {
    pub const UNSEEN: u8 = 0;
    pub const FLOOR: u8 = 1;
    pub const WALL: u8 = 2;
    pub const TALL_FURNITURE: u8 = 3;
    pub const LOW_FURNITURE: u8 = 4;
    pub const GLASS: u8 = 5;
    pub const DOOR: u8 = 6;
    pub const RUBBLE: u8 = 7;
    pub const VICTIM: u8 = 8;
    pub const ZONE: u8 = 9;
    pub const THREAT_PLATE: u8 = 10;
    pub const SIGNAL_PLATE: u8 = 11;
}

/// Largest value of each channel, for normalizing to [0, 1].
pub const CHANNEL_MAX: [u8; CHANNELS] = [11, 8, 3, 4, 8, 0x3f];

/// Victim codes (channel 1 of a victim, channel 4 of a carrier):
/// 1 A, 2 B, 3 C unstabilized; 4 A, 5 B, 6 C stabilized; 7 regular of unknown
/// type (A or B); 8 stabilized of unknown type. Under task-based visibility
/// (thesis 5.1.3) non-medics see 7 for an unstabilized regular victim and 8
/// for any stabilized one; the medic sees every type. `viewer: None` is the
/// true state.
pub fn victim_code(sim: &GridSim, v: u16, viewer: Option<Role>) -> u8 {
    let victim = &sim.victims()[v as usize];
    let t = victim.victim_type.index() as u8;
    let hidden =
        sim.config().features.task_visibility && viewer.is_some() && viewer != Some(Role::Medic);
    match victim.state {
        VictimState::Unstabilized => {
            if hidden && !victim.victim_type.is_critical() {
                7
            } else {
                1 + t
            }
        }
        _ => {
            if hidden {
                8
            } else {
                4 + t
            }
        }
    }
}

/// Encodes one cell as `viewer` sees it (`None`: the true state).
pub fn encode_cell(sim: &GridSim, c: CellIdx, viewer: Option<Role>) -> [u8; CHANNELS] {
    let mut e = [0u8; CHANNELS];
    let k = c as usize;
    let hide_plates = sim.config().features.task_visibility && viewer.is_some();
    if let Some(v) = sim.victim_at(c) {
        e[OBJECT] = object::VICTIM;
        e[STATE] = victim_code(sim, v, viewer);
    } else if sim.rubble()[k] > 0 {
        e[OBJECT] = object::RUBBLE;
        e[STATE] = sim.rubble()[k];
    } else if !hide_plates && sim.threat_plate_at(c).is_some() {
        e[OBJECT] = object::THREAT_PLATE;
    } else if sim.signal_plate_at(c).is_some() {
        e[OBJECT] = object::SIGNAL_PLATE;
    } else if let Some(t) = sim.zone_type(c) {
        e[OBJECT] = object::ZONE;
        e[STATE] = t.index() as u8 + 1;
    } else {
        e[OBJECT] = match sim.building().cell(c) {
            Cell::Floor => object::FLOOR,
            Cell::Wall => object::WALL,
            Cell::TallFurniture => object::TALL_FURNITURE,
            Cell::LowFurniture => object::LOW_FURNITURE,
            Cell::Glass => object::GLASS,
            Cell::Door => object::DOOR,
        };
    }
    if let Some(a) = sim.agent_at(c) {
        let agent = &sim.agents()[a as usize];
        e[AGENT] = agent.role as u8 + 1;
        e[DIR] = agent.dir as u8 + 1;
        e[CARRIED] = agent.carrying.map_or(0, |v| victim_code(sim, v, viewer));
    }
    e[MARKER] = sim.marker_code(c);
    e
}

/// The compact observation of one agent: the cells it sees and their
/// contents, plus every marker (the shared map).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CompactObs {
    pub cells: Vec<CellIdx>,
    pub contents: Vec<[u8; CHANNELS]>,
    /// (cell, marker code) of every marker; empty during a blackout.
    pub markers: Vec<(CellIdx, u8)>,
}

/// An event of the last step that the agent itself experienced: the part of
/// [`GridSim::events`] a player may know without seeing it (what is seen is in
/// the observation). AI teammates and human participants get the same list.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum OwnEvent {
    /// The agent's action did nothing, and why.
    Refused { action: Action, reason: Refusal },
    /// The agent stepped on a threat plate at `cell` and the doorway collapsed
    /// (it feels the plate under its feet and sees the rubble fall).
    Collapse { cell: CellIdx },
    /// The agent (transporter) stepped on a signal plate reporting on `rooms`.
    Signal {
        cell: CellIdx,
        rooms: Vec<AreaIdx>,
        result: SignalResult,
    },
}

/// Fills `out` with agent `i`'s [`OwnEvent`]s of the last step.
pub fn own_events(sim: &GridSim, i: usize, out: &mut Vec<OwnEvent>) {
    out.clear();
    for e in sim.events() {
        if e.agent != Some(i as u8) {
            continue;
        }
        match &e.kind {
            EventKind::Refused { action, reason } => out.push(OwnEvent::Refused {
                action: *action,
                reason: *reason,
            }),
            EventKind::Collapse { .. } => out.push(OwnEvent::Collapse { cell: e.cell }),
            EventKind::Signal { plate, result } => {
                // Which rooms a plate reports on is written on the plate.
                let rooms = sim
                    .mission()
                    .signal_plates
                    .get(*plate as usize)
                    .map(|p| p.rooms.clone())
                    .unwrap_or_default();
                out.push(OwnEvent::Signal {
                    cell: e.cell,
                    rooms,
                    result: *result,
                });
            }
            _ => {}
        }
    }
}

impl GridSim {
    /// Fills `out` with agent `i`'s compact observation, reusing its buffers.
    pub fn compact_obs(&mut self, i: usize, out: &mut CompactObs) {
        let (cell, dir) = (self.agents()[i].cell, self.agents()[i].dir);
        out.cells.clear();
        out.cells.extend_from_slice(self.visible_from(cell, dir));
        let role = Some(self.agents()[i].role);
        out.contents.clear();
        out.contents
            .extend(out.cells.iter().map(|&c| encode_cell(self, c, role)));
        out.markers.clear();
        if !self.blackout() {
            out.markers.extend(
                self.marker_cells()
                    .iter()
                    .map(|&c| (c, self.marker_code(c))),
            );
        }
    }

    /// Writes the true state, (ROW, COL, 6) row-major, into `out`.
    pub fn encode_state(&self, out: &mut [u8]) {
        assert_eq!(out.len(), self.building().len() * CHANNELS);
        for (c, chunk) in out.chunks_exact_mut(CHANNELS).enumerate() {
            chunk.copy_from_slice(&encode_cell(self, c as CellIdx, None));
        }
    }
}

/// Dense (ROW, COL, 6) observations of the three agents, kept up to date
/// incrementally: each update clears the cells written last time and writes the
/// cells now in view, so its cost follows the view, not the map.
#[derive(Clone, Debug)]
pub struct DenseObs {
    len: usize,
    data: Vec<u8>,
    written: [Vec<CellIdx>; N_AGENTS],
    compact: CompactObs,
}

impl DenseObs {
    pub fn new(sim: &GridSim) -> DenseObs {
        let len = sim.building().len() * CHANNELS;
        DenseObs {
            len,
            data: vec![0; len * N_AGENTS],
            written: Default::default(),
            compact: CompactObs::default(),
        }
    }

    /// Brings every agent's tensor up to date with the simulator.
    pub fn update(&mut self, sim: &mut GridSim) {
        for i in 0..N_AGENTS {
            sim.compact_obs(i, &mut self.compact);
            let t = &mut self.data[i * self.len..(i + 1) * self.len];
            for &c in &self.written[i] {
                let k = c as usize * CHANNELS;
                t[k..k + CHANNELS].fill(0);
            }
            self.written[i].clear();
            for (&c, e) in self.compact.cells.iter().zip(&self.compact.contents) {
                let k = c as usize * CHANNELS;
                t[k..k + CHANNELS].copy_from_slice(e);
                self.written[i].push(c);
            }
            for &(c, m) in &self.compact.markers {
                t[c as usize * CHANNELS + MARKER] = m;
                self.written[i].push(c);
            }
        }
    }

    /// Agent `i`'s tensor, (ROW, COL, 6) row-major.
    pub fn agent(&self, i: usize) -> &[u8] {
        &self.data[i * self.len..(i + 1) * self.len]
    }

    /// Agent `i`'s tensor normalized channel-wise to [0, 1].
    pub fn agent_f32(&self, i: usize, out: &mut [f32]) {
        assert_eq!(out.len(), self.len);
        for (o, (k, &v)) in out.iter_mut().zip(self.agent(i).iter().enumerate()) {
            *o = v as f32 / CHANNEL_MAX[k % CHANNELS] as f32;
        }
    }
}
