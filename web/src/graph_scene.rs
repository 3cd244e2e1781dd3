//! What graph mode draws: the room graph over the building plan, node contents
//! as small glyphs and the agents on their nodes. Pure Rust (tested natively).

use crate::scene::{Instance, role_colour, victim_colour};
use usar_core::graph::{GraphEnv, GraphMap, NodeKind};
use usar_core::map::{Building, Cell, CellIdx};
use usar_core::role::Role;

/// Role colour code (as in [`role_colour`]) of a graph role.
pub fn role_code(r: Role) -> u8 {
    match r {
        Role::Medic => 1,
        Role::Engineer => 2,
        Role::Transporter => 3,
    }
}

/// Where each node is drawn, in cell coordinates of `b` (x east, z south):
/// the centre of its walkable cells' bounding box.
pub fn layout(b: &Building, map: &GraphMap) -> Vec<(f32, f32)> {
    map.nodes()
        .iter()
        .map(|n| {
            let col = (n.x - b.origin_x) as f32 + 0.5;
            let row = (n.z - b.origin_z) as f32 + 0.5;
            (col, row)
        })
        .collect()
}

fn tile(x: f32, z: f32, layer: f32, s: f32, c: [f32; 3]) -> Instance {
    Instance {
        center: [x, layer, z],
        size: [s, 0.01, s],
        color: [c[0], c[1], c[2], 1.0],
    }
}

const PLAN: [f32; 3] = [0.26, 0.26, 0.30];
const EDGE: [f32; 3] = [0.75, 0.75, 0.80];
const RUBBLE: [f32; 3] = [0.55, 0.50, 0.45];

fn node_colour(k: NodeKind) -> [f32; 3] {
    match k {
        NodeKind::Room => [0.35, 0.45, 0.60],
        NodeKind::Bathroom => [0.35, 0.55, 0.55],
        NodeKind::Hallway => [0.45, 0.45, 0.45],
        NodeKind::Zone => [0.60, 0.55, 0.30],
    }
}

/// The building's walls (static; build once).
pub fn plan(b: &Building, out: &mut Vec<Instance>) {
    out.clear();
    for (k, &cell) in b.cells().iter().enumerate() {
        if matches!(cell, Cell::Wall | Cell::TallFurniture | Cell::Glass) {
            let (r, c) = b.row_col(k as CellIdx);
            out.push(tile(c as f32 + 0.5, r as f32 + 0.5, 0.0, 1.0, PLAN));
        }
    }
}

/// Nodes, edges, contents and agents of `env`, appended to `out`.
pub fn graph(env: &GraphEnv, pos: &[(f32, f32)], out: &mut Vec<Instance>) {
    let map = env.map();
    for &(u, v) in map.edges() {
        let (a, b) = (pos[u as usize], pos[v as usize]);
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        let n = (len / 1.2).ceil().max(1.0) as usize;
        for k in 1..n {
            let t = k as f32 / n as f32;
            out.push(tile(
                a.0 + (b.0 - a.0) * t,
                a.1 + (b.1 - a.1) * t,
                0.1,
                0.35,
                EDGE,
            ));
        }
    }
    for (i, node) in map.nodes().iter().enumerate() {
        let (x, z) = pos[i];
        let n = i as usar_core::graph::NodeIdx;
        let zones = env.zones(n);
        if zones.iter().any(|&z| z > 0) {
            let t = zones.iter().position(|&z| z > 0).unwrap_or(0) as u8 + 1;
            let c = victim_colour(t).map(|v| v * 0.6);
            out.push(tile(x, z, 0.15, 3.0, c));
        }
        out.push(tile(x, z, 0.2, 2.0, node_colour(node.kind)));
        // Glyphs: unstabilized victims (type colour), stabilized (teal) above; rubble below.
        let mut k = 0.0;
        for (t, &cnt) in env.unstabilized(n).iter().enumerate() {
            for _ in 0..cnt {
                out.push(tile(
                    x - 1.0 + k,
                    z - 1.8,
                    0.3,
                    0.8,
                    victim_colour(t as u8 + 1),
                ));
                k += 1.0;
            }
        }
        for &cnt in env.stabilized(n).iter() {
            for _ in 0..cnt {
                out.push(tile(x - 1.0 + k, z - 1.8, 0.3, 0.8, victim_colour(8)));
                k += 1.0;
            }
        }
        for r in 0..env.rubble(n) {
            out.push(tile(x - 1.0 + r as f32, z + 1.8, 0.3, 0.8, RUBBLE));
        }
    }
    let mut stacked = vec![0u8; map.n_nodes()];
    for a in 0..env.n_agents() {
        let n = env.agent_node(a) as usize;
        let (x, z) = pos[n];
        let k = stacked[n] as f32;
        stacked[n] += 1;
        let c = role_colour(role_code(env.role(a)));
        out.push(tile(x + 1.7 + k * 1.3, z, 0.4, 1.5, [1.0, 1.0, 1.0]));
        out.push(tile(x + 1.7 + k * 1.3, z, 0.41, 1.1, c));
        if let Some(t) = env.carrying(a) {
            out.push(tile(
                x + 1.7 + k * 1.3,
                z,
                0.42,
                0.5,
                victim_colour(t.index() as u8 + 1),
            ));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use usar_core::catalog::Catalog;
    use usar_core::graph::policy::{GreedyPolicy, Knowledge, TeamPolicy};
    use usar_core::graph::{BuildOptions, EnvConfig};

    #[test]
    fn the_right_region_graph_is_drawn_inside_the_building_and_the_team_moves() {
        let cat = Catalog::shared();
        let map = GraphMap::build(cat, "saturn-a", "right", &BuildOptions::default()).unwrap();
        let b = &cat.building;
        let pos = layout(b, &map);
        for &(x, z) in &pos {
            assert!(x > 0.0 && x < b.width as f32 && z > 0.0 && z < b.height as f32);
        }
        let mut env = GraphEnv::new(Arc::new(map), EnvConfig::default(), 3).unwrap();
        let mut pol = GreedyPolicy::new(Knowledge::Observed);
        pol.reset(&env);
        let start: Vec<_> = (0..env.n_agents()).map(|a| env.agent_node(a)).collect();
        let mut actions = vec![0; env.n_agents()];
        for _ in 0..10 {
            pol.act(&env, &mut actions);
            env.step(&actions).unwrap();
        }
        let now: Vec<_> = (0..env.n_agents()).map(|a| env.agent_node(a)).collect();
        assert_ne!(start, now, "nobody moved in 10 steps");
        let mut out = Vec::new();
        graph(&env, &pos, &mut out);
        assert!(out.len() > env.n_nodes() + env.map().n_edges());
    }
}
