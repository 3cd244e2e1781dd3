//! What one agent is given each step, and nothing more.
//!
//! [`Observer`] is the only code of the agents that reads a [`GridSim`]. It
//! builds an [`AgentView`] from the agent's own observation (the cells in its
//! field of view as its role sees them, and the shared marker map), its own
//! pose and whether it carries something, its own refusals and signal-plate
//! readings, the engineer's threat-room knowledge, and the team's messages.
//! Policies receive the view and the public [`PlanMap`](super::PlanMap) only,
//! so they cannot read victims or rubble outside their view by construction.

use super::comms::{Message, Request};
use crate::grid::{
    CompactObs, Dir, GridSim, N_AGENTS, OwnEvent, Phase, Visibility, encode_cell, own_events,
};
use crate::map::{AreaIdx, CellIdx};
use crate::role::Role;

/// Everything a policy may use in one step.
#[derive(Clone, Copy, Debug)]
pub struct AgentView<'a> {
    pub agent: usize,
    pub role: Role,
    /// Steps taken so far (the mission clock everyone sees).
    pub step: u32,
    pub phase: Phase,
    pub blackout: bool,
    pub cell: CellIdx,
    pub dir: Dir,
    pub carrying: bool,
    /// The agent's own observation (own cell first).
    pub obs: &'a CompactObs,
    /// The agent's refusals and signal readings of the last step.
    pub events: &'a [OwnEvent],
    /// Threat rooms, for the engineer under task-based visibility (else empty).
    pub threat_rooms: &'a [AreaIdx],
    /// Team messages delivered this step (everyone hears every message).
    pub messages: &'a [Message],
    /// The team's open requests (the shared priority queue), highest priority first.
    pub requests: &'a [Request],
}

/// Builds observations from a simulator without mutating it: its own
/// field-of-view memo follows the simulator's opacity.
#[derive(Clone, Debug)]
pub struct Observer {
    pub(crate) vis: Visibility,
    opaque: Vec<bool>,
    step: Option<u32>,
    pub(crate) obs: [CompactObs; N_AGENTS],
    pub(crate) events: [Vec<OwnEvent>; N_AGENTS],
    pub(crate) threat_rooms: Vec<AreaIdx>,
}

impl Observer {
    pub fn new(sim: &GridSim) -> Observer {
        let b = sim.building();
        let cfg = sim.config();
        let threat_rooms = if cfg.features.task_visibility {
            sim.threat_rooms()
        } else {
            Vec::new()
        };
        Observer {
            vis: Visibility::new(b.width, b.height, cfg.fov),
            opaque: sim.opaque().to_vec(),
            step: None,
            obs: Default::default(),
            events: Default::default(),
            threat_rooms,
        }
    }

    /// Brings the field-of-view memo up to date with the simulator's opacity.
    pub fn sync(&mut self, sim: &GridSim) {
        let now = sim.opaque();
        if self.step.is_some_and(|s| s > sim.step_count()) {
            // Another episode: start over.
            self.opaque.clear();
        }
        self.step = Some(sim.step_count());
        if now == &self.opaque[..] {
            return;
        }
        if now.len() != self.opaque.len() {
            self.opaque = now.to_vec();
            self.vis.invalidate();
            return;
        }
        let changed = now.iter().zip(&self.opaque).filter(|(a, b)| a != b).count();
        if changed > 64 {
            self.vis.invalidate();
        } else {
            for (c, (a, b)) in now.iter().zip(&self.opaque).enumerate() {
                if a != b {
                    self.vis.invalidate_near(c as CellIdx);
                }
            }
        }
        self.opaque.copy_from_slice(now);
    }

    /// Fills agent `i`'s observation and own events (call [`Observer::sync`] first).
    /// Equal to [`GridSim::compact_obs`].
    pub fn observe(&mut self, sim: &GridSim, i: usize) {
        let a = &sim.agents()[i];
        let role = Some(a.role);
        let out = &mut self.obs[i];
        out.cells.clear();
        out.cells
            .extend_from_slice(self.vis.visible(&self.opaque, a.cell, a.dir));
        out.contents.clear();
        out.contents
            .extend(out.cells.iter().map(|&c| encode_cell(sim, c, role)));
        out.markers.clear();
        if !sim.blackout() {
            out.markers.extend(sim.marker_cells().iter().map(|&c| {
                let code = sim
                    .marker_at(c)
                    .map_or(0, |(k, placer)| k as u8 | ((placer + 1) << 4));
                (c, code)
            }));
        }
        own_events(sim, i, &mut self.events[i]);
    }

    /// The view of agent `i` after [`Observer::observe`].
    pub fn view<'a>(
        &'a self,
        sim: &GridSim,
        i: usize,
        messages: &'a [Message],
        requests: &'a [Request],
    ) -> AgentView<'a> {
        let a = &sim.agents()[i];
        AgentView {
            agent: i,
            role: a.role,
            step: sim.step_count(),
            phase: sim.phase(),
            blackout: sim.blackout(),
            cell: a.cell,
            dir: a.dir,
            carrying: a.carrying.is_some(),
            obs: &self.obs[i],
            events: &self.events[i],
            threat_rooms: if a.role == Role::Engineer {
                &self.threat_rooms
            } else {
                &[]
            },
            messages,
            requests,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{Action, AgentInput, GridConfig};
    use crate::seed::rng;
    use rand::RngExt;

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn observer_equals_the_simulators_compact_observation() {
        let config = GridConfig {
            planning: false,
            mission_steps: Some(400),
            ..GridConfig::default()
        };
        let mut sim = GridSim::new(config, 3).unwrap();
        let mut ob = Observer::new(&sim);
        let mut reference = CompactObs::default();
        let mut r = rng(8);
        while !sim.done() {
            let inputs: [AgentInput; N_AGENTS] = std::array::from_fn(|_| {
                Action::BASIC[r.random_range(0..Action::BASIC.len())].into()
            });
            sim.step(&inputs);
            ob.sync(&sim);
            for i in 0..N_AGENTS {
                ob.observe(&sim, i);
                sim.compact_obs(i, &mut reference);
                assert_eq!(ob.obs[i], reference, "step {} agent {i}", sim.step_count());
            }
        }
    }
}
