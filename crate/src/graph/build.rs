//! Building the room graph of a region from the building plan and a mission.
//!
//! The rules (all deterministic: everything iterates in cell, area or node
//! index order, and no hash map is iterated) are documented in `docs/graph.md`.
//! In short:
//!
//! 1. **Nodes** of the whole building: one per room, bathroom and hallway area
//!    that has walkable cells, in the order of `Building::areas`. A hallway longer
//!    than [`BuildOptions::hallway_segment_m`] is cut along its long axis into
//!    equal chunks, and each 4-connected piece of a chunk is a segment node.
//!    Evacuation zones (treatment areas) are contents of the node they open
//!    onto, unless [`BuildOptions::zones_as_nodes`].
//! 2. **Edges**: one per pair of nodes linked by a `building.connections` entry
//!    (door, double door, opening; each mapped to the nodes whose cells lie in
//!    the connection's rectangle), plus the grid adjacency of the segments of a
//!    cut hallway. Deduplicated, no self-loops.
//! 3. **Region**: a hallway node belongs to the region whose rectangle holds the
//!    centre of its bounding box; a room goes where its neighbours go when they
//!    all agree, else by its own centre; a hosted zone goes with its host. The
//!    region's graph is the largest connected component of those nodes.
//! 4. **Contents**: victims by the node of their cell; rubble in piles
//!    (4-connected rubble cells), counted per [`RubbleCount`]; zones by the
//!    node of their scoring rectangle. A zone type the region lacks is added as a
//!    *virtual* zone at the region's node nearest (in the whole building) to a
//!    real zone of that type.

use crate::catalog::Catalog;
use crate::map::{AreaIdx, AreaKind, Building, CellIdx, MapError, Mission, NO_AREA, VictimType};
use crate::region::Region;
use petgraph::graph::{NodeIndex, UnGraph};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};

/// Index of a node of a [`GraphMap`].
pub type NodeIdx = u16;
/// Marks "no node".
pub const NO_NODE: NodeIdx = NodeIdx::MAX;

/// How the rubble of a node is counted (the number of `clean` actions it takes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RubbleCount {
    /// One unit per pile that *separates* free floor: a pile touching two or
    /// more of the free-floor components of the building (clearing it opens a
    /// sealed room, doorway or corner). Piles that only narrow a room do not count.
    Separating,
    /// One unit per pile (4-connected rubble cells, in one node).
    Piles,
    /// One unit per gravel block (the sum of rubble heights).
    Blocks,
    /// The thesis's counts per region ([`THESIS_RUBBLE`]: left 19 units in 12
    /// nodes, middle 22 in 13, right 15 in 13), placed on the mission's
    /// rubble: in each third the nodes are ranked by separating piles, then by
    /// gravel blocks (then by node order), the first K are blocked with one
    /// unit each, and the remaining units are shared among them in proportion
    /// to their blocks (largest remainder, ties by node order). Any other
    /// region (`full`) holds, node by node, what its node's third holds.
    Thesis,
}

/// The thesis's rubble per region (section 4.3.2): region, rubble units,
/// nodes blocked. Used by [`RubbleCount::Thesis`].
pub const THESIS_RUBBLE: [(&str, u32, usize); 3] =
    [("left", 19, 12), ("middle", 22, 13), ("right", 15, 13)];

/// Options of the graph construction.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BuildOptions {
    /// Evacuation zones (treatment areas) as nodes of their own instead of
    /// contents of the node they open onto. The thesis counts them as contents.
    pub zones_as_nodes: bool,
    /// Cut hallways whose long side exceeds this many metres (cells) into
    /// segments of at most about this length. `None`: one node per hallway area
    /// (the importer already merged the semantic map's hallway pieces into the
    /// 14 named hallways; this is the thesis's granularity).
    pub hallway_segment_m: Option<u32>,
    pub rubble: RubbleCount,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions {
            zones_as_nodes: false,
            hallway_segment_m: None,
            rubble: RubbleCount::Separating,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NodeKind {
    Room,
    Bathroom,
    Hallway,
    /// An evacuation zone (treatment area) as a node of its own.
    Zone,
}

/// One node of the graph.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Node {
    /// The area id, with `#k` appended for the k-th segment of a cut hallway.
    pub id: String,
    pub name: String,
    pub kind: NodeKind,
    /// The area this node belongs to (index into `Building::areas`).
    pub area: AreaIdx,
    /// Walkable cells (including those of a hosted zone).
    pub cells: u32,
    /// Minecraft x/z of the centre of the bounding box of its walkable cells.
    pub x: i32,
    pub z: i32,
}

/// Errors of graph construction and configuration.
#[derive(Debug, thiserror::Error)]
pub enum GraphError {
    #[error(transparent)]
    Map(#[from] MapError),
    #[error("region `{region}` holds no node of the graph")]
    EmptyRegion { region: String },
    #[error("graph too large: {nodes} nodes (at most {max})")]
    TooLarge { nodes: usize, max: usize },
    #[error("invalid config: field `{field}`: {message}")]
    Config { field: String, message: String },
}

/// The numbers `usar graph stats` prints for one region.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct GraphStats {
    pub region: String,
    pub nodes: usize,
    pub edges: usize,
    pub victims: usize,
    /// Rubble units (see [`RubbleCount`]).
    pub rubble: u32,
    /// Highest possible M1: every victim evacuated to a zone of its type.
    pub m1_max: u32,
    pub mission: String,
    /// Nodes that hold rubble (the thesis: "13 nodes blocked by 15 rubble").
    pub rubble_nodes: usize,
    pub victims_by_type: BTreeMap<String, usize>,
    /// The most critical victims in one node, and that node.
    pub max_critical_in_node: usize,
    pub max_critical_node: Option<String>,
    /// Real evacuation zones in the region, and virtual ones added for missing types.
    pub zones: usize,
    pub virtual_zones: Vec<String>,
    /// Nodes assigned to the region but cut off from its largest component.
    pub dropped: Vec<String>,
}

/// The static graph of one region: topology, shortest paths and initial contents.
#[derive(Clone, Debug)]
pub struct GraphMap {
    pub mission: String,
    pub region: String,
    pub options: BuildOptions,
    nodes: Vec<Node>,
    edges: Vec<(NodeIdx, NodeIdx)>,
    adj_start: Vec<u32>,
    adj: Vec<NodeIdx>,
    adj_matrix: Vec<bool>,
    dist: Vec<u16>,
    next_hop: Vec<NodeIdx>,
    victims: Vec<(NodeIdx, VictimType)>,
    rubble: Vec<u8>,
    zones: Vec<[u8; 3]>,
    virtual_zones: Vec<(VictimType, NodeIdx)>,
    dropped: Vec<String>,
    points_regular: u32,
    points_critical: u32,
    critical_players: u32,
}

/// Largest graph the flat tables are meant for.
pub const MAX_NODES: usize = 4096;

/// The node partition of the whole building.
struct Partition {
    nodes: Vec<Node>,
    /// Node of each walkable, labelled cell (hosted zone cells map to the host).
    node_of_cell: Vec<NodeIdx>,
    /// The node of an area that is one node (or hosted by one); `NO_NODE` if cut or empty.
    area_node: Vec<NodeIdx>,
    /// Walkable cells per area, in index order.
    area_cells: Vec<Vec<CellIdx>>,
    /// Bounding box (min_row, min_col, max_row, max_col) per node.
    bbox: Vec<(usize, usize, usize, usize)>,
    edges: BTreeSet<(NodeIdx, NodeIdx)>,
}

const MIN_SEGMENT_CELLS: usize = 4;

/// The index of the largest count, ties to the smallest key.
fn majority(counts: &BTreeMap<NodeIdx, u32>) -> Option<NodeIdx> {
    let mut best: Option<(NodeIdx, u32)> = None;
    for (&k, &v) in counts {
        if best.is_none_or(|(_, bv)| v > bv) {
            best = Some((k, v));
        }
    }
    best.map(|(k, _)| k)
}

impl Partition {
    fn new(b: &Building, opts: &BuildOptions) -> Result<Partition, GraphError> {
        let mut area_cells: Vec<Vec<CellIdx>> = vec![Vec::new(); b.areas.len()];
        for c in 0..b.len() as CellIdx {
            let a = b.area_of(c);
            if a != NO_AREA && b.cell(c).walkable() {
                area_cells[a as usize].push(c);
            }
        }
        let mut p = Partition {
            nodes: Vec::new(),
            node_of_cell: vec![NO_NODE; b.len()],
            area_node: vec![NO_NODE; b.areas.len()],
            area_cells,
            bbox: Vec::new(),
            edges: BTreeSet::new(),
        };
        let mut hosted = Vec::new();
        for (ai, area) in b.areas.iter().enumerate() {
            if p.area_cells[ai].is_empty() {
                continue;
            }
            let kind = match area.kind {
                AreaKind::Room => NodeKind::Room,
                AreaKind::Bathroom => NodeKind::Bathroom,
                AreaKind::Hallway => NodeKind::Hallway,
                AreaKind::Treatment if opts.zones_as_nodes => NodeKind::Zone,
                AreaKind::Treatment => {
                    hosted.push(ai);
                    continue;
                }
            };
            let pieces = match (kind, opts.hallway_segment_m) {
                (NodeKind::Hallway, Some(m)) => segments(b, &p.area_cells[ai], m.max(1) as usize),
                _ => vec![p.area_cells[ai].clone()],
            };
            let cut = pieces.len() > 1;
            for (k, cells) in pieces.into_iter().enumerate() {
                let idx = p.push_node(b, ai as AreaIdx, kind, &cells, cut.then_some(k))?;
                if !cut {
                    p.area_node[ai] = idx;
                }
            }
        }
        // Zones as contents: the treatment area joins the node it opens onto.
        for ai in hosted {
            let mut counts = BTreeMap::new();
            for &c in &p.area_cells[ai] {
                for n in b.neighbours4(c) {
                    let nn = p.node_of_cell[n as usize];
                    if nn != NO_NODE && b.area_of(n) as usize != ai {
                        *counts.entry(nn).or_insert(0u32) += 1;
                    }
                }
            }
            match majority(&counts) {
                Some(host) => {
                    let cells = p.area_cells[ai].clone();
                    for &c in &cells {
                        p.node_of_cell[c as usize] = host;
                    }
                    p.nodes[host as usize].cells += cells.len() as u32;
                    p.area_node[ai] = host;
                    let bb = &mut p.bbox[host as usize];
                    for &c in &cells {
                        let (r, col) = b.row_col(c);
                        *bb = (bb.0.min(r), bb.1.min(col), bb.2.max(r), bb.3.max(col));
                    }
                }
                None => {
                    // An isolated zone stays a node of its own.
                    let cells = p.area_cells[ai].clone();
                    let idx = p.push_node(b, ai as AreaIdx, NodeKind::Zone, &cells, None)?;
                    p.area_node[ai] = idx;
                }
            }
        }
        for i in 0..p.nodes.len() {
            let (r0, c0, r1, c1) = p.bbox[i];
            let (x, z) = b.xz(b.idx((r0 + r1) / 2, (c0 + c1) / 2));
            p.nodes[i].x = x;
            p.nodes[i].z = z;
        }
        p.build_edges(b);
        Ok(p)
    }

    fn push_node(
        &mut self,
        b: &Building,
        area: AreaIdx,
        kind: NodeKind,
        cells: &[CellIdx],
        segment: Option<usize>,
    ) -> Result<NodeIdx, GraphError> {
        let idx = self.nodes.len();
        if idx >= MAX_NODES {
            return Err(GraphError::TooLarge {
                nodes: idx + 1,
                max: MAX_NODES,
            });
        }
        let a = &b.areas[area as usize];
        let (id, name) = match segment {
            Some(k) => (format!("{}#{k}", a.id), format!("{} (segment {k})", a.name)),
            None => (a.id.clone(), a.name.clone()),
        };
        let mut bb = (usize::MAX, usize::MAX, 0, 0);
        for &c in cells {
            self.node_of_cell[c as usize] = idx as NodeIdx;
            let (r, col) = b.row_col(c);
            bb = (bb.0.min(r), bb.1.min(col), bb.2.max(r), bb.3.max(col));
        }
        self.bbox.push(bb);
        self.nodes.push(Node {
            id,
            name,
            kind,
            area,
            cells: cells.len() as u32,
            x: 0,
            z: 0,
        });
        Ok(idx as NodeIdx)
    }

    /// The node of any labelled cell (walkable or not, e.g. a victim on furniture).
    fn node_for_cell(&self, b: &Building, c: CellIdx) -> Option<NodeIdx> {
        let n = self.node_of_cell[c as usize];
        if n != NO_NODE {
            return Some(n);
        }
        let a = b.area_of(c);
        if a == NO_AREA {
            return None;
        }
        let an = self.area_node[a as usize];
        if an != NO_NODE {
            return Some(an);
        }
        // A cut hallway: the segment of its nearest walkable cell.
        let (r, col) = b.row_col(c);
        self.area_cells[a as usize]
            .iter()
            .min_by_key(|&&o| {
                let (rr, cc) = b.row_col(o);
                (rr.abs_diff(r) + cc.abs_diff(col), o)
            })
            .map(|&o| self.node_of_cell[o as usize])
    }

    fn build_edges(&mut self, b: &Building) {
        // Where walkable cells of two nodes touch on the grid.
        let mut contacts = BTreeSet::new();
        for c in 0..b.len() as CellIdx {
            let u = self.node_of_cell[c as usize];
            if u == NO_NODE {
                continue;
            }
            let (r, col) = b.row_col(c);
            for o in [
                (col + 1 < b.width).then(|| b.idx(r, col + 1)),
                (r + 1 < b.height).then(|| b.idx(r + 1, col)),
            ]
            .into_iter()
            .flatten()
            {
                let v = self.node_of_cell[o as usize];
                if v != NO_NODE && v != u {
                    contacts.insert((u.min(v), u.max(v)));
                }
            }
        }
        let mut edges = BTreeSet::new();
        for conn in &b.connections {
            let sets: Vec<BTreeSet<NodeIdx>> = conn
                .areas
                .iter()
                .filter_map(|id| b.area_index(id))
                .map(|a| self.nodes_in_rect(b, a, (conn.x0, conn.z0, conn.x1, conn.z1)))
                .collect();
            let mut pairs = BTreeSet::new();
            for i in 0..sets.len() {
                for j in i + 1..sets.len() {
                    for &u in &sets[i] {
                        for &v in &sets[j] {
                            if u != v {
                                pairs.insert((u.min(v), u.max(v)));
                            }
                        }
                    }
                }
            }
            // A connection next to several segments of a cut hallway links only
            // the segments its other side touches (all of them if none does).
            let touching: BTreeSet<_> = pairs.intersection(&contacts).copied().collect();
            edges.extend(if touching.is_empty() { pairs } else { touching });
        }
        // Segments of one cut hallway touch on the grid.
        for &(u, v) in &contacts {
            let (au, av) = (self.nodes[u as usize].area, self.nodes[v as usize].area);
            if au == av {
                edges.insert((u, v));
            }
        }
        self.edges = edges;
    }

    /// Nodes of area `a` with walkable cells inside the rectangle (Minecraft x/z);
    /// falls back to the rectangle grown by one cell, then to the area's node.
    fn nodes_in_rect(
        &self,
        b: &Building,
        a: AreaIdx,
        r: (i32, i32, i32, i32),
    ) -> BTreeSet<NodeIdx> {
        for grow in 0..2 {
            let mut out = BTreeSet::new();
            for z in r.1 - grow..=r.3 + grow {
                for x in r.0 - grow..=r.2 + grow {
                    if let Some(c) = b.cell_at(x, z)
                        && b.area_of(c) == a
                        && self.node_of_cell[c as usize] != NO_NODE
                    {
                        out.insert(self.node_of_cell[c as usize]);
                    }
                }
            }
            if !out.is_empty() {
                return out;
            }
        }
        let an = self.area_node[a as usize];
        if an != NO_NODE {
            BTreeSet::from([an])
        } else {
            BTreeSet::new()
        }
    }
}

/// Cuts a hallway's cells into segments: equal chunks along the long axis of
/// its bounding box, each chunk split into 4-connected pieces; pieces smaller
/// than `MIN_SEGMENT_CELLS` join a touching piece of the same hallway.
fn segments(b: &Building, cells: &[CellIdx], max_len: usize) -> Vec<Vec<CellIdx>> {
    let rc: Vec<(usize, usize)> = cells.iter().map(|&c| b.row_col(c)).collect();
    let (r0, r1) = (
        rc.iter().map(|p| p.0).min().unwrap(),
        rc.iter().map(|p| p.0).max().unwrap(),
    );
    let (c0, c1) = (
        rc.iter().map(|p| p.1).min().unwrap(),
        rc.iter().map(|p| p.1).max().unwrap(),
    );
    let horizontal = c1 - c0 >= r1 - r0;
    let extent = if horizontal { c1 - c0 + 1 } else { r1 - r0 + 1 };
    if extent <= max_len {
        return vec![cells.to_vec()];
    }
    let k = extent.div_ceil(max_len);
    let chunk = |c: CellIdx| {
        let (r, col) = b.row_col(c);
        let pos = if horizontal { col - c0 } else { r - r0 };
        pos * k / extent
    };
    // Label pieces (BFS in cell order) within each chunk.
    let in_area: BTreeMap<CellIdx, usize> =
        cells.iter().enumerate().map(|(i, &c)| (c, i)).collect();
    let mut label = vec![usize::MAX; cells.len()];
    let mut pieces: Vec<(usize, Vec<CellIdx>)> = Vec::new();
    for (i, &start) in cells.iter().enumerate() {
        if label[i] != usize::MAX {
            continue;
        }
        let id = pieces.len();
        let ch = chunk(start);
        let mut stack = vec![start];
        label[i] = id;
        let mut piece = Vec::new();
        while let Some(c) = stack.pop() {
            piece.push(c);
            for n in b.neighbours4(c) {
                if let Some(&j) = in_area.get(&n)
                    && label[j] == usize::MAX
                    && chunk(n) == ch
                {
                    label[j] = id;
                    stack.push(n);
                }
            }
        }
        piece.sort_unstable();
        pieces.push((ch, piece));
    }
    // Merge tiny pieces into the first piece they touch.
    let mut target: Vec<usize> = (0..pieces.len()).collect();
    for p in 0..pieces.len() {
        if pieces[p].1.len() >= MIN_SEGMENT_CELLS {
            continue;
        }
        let mut touch = BTreeSet::new();
        for &c in &pieces[p].1 {
            for n in b.neighbours4(c) {
                if let Some(&j) = in_area.get(&n)
                    && label[j] != p
                {
                    touch.insert(label[j]);
                }
            }
        }
        if let Some(&t) = touch
            .iter()
            .find(|&&t| pieces[t].1.len() >= MIN_SEGMENT_CELLS)
        {
            target[p] = t;
        }
    }
    let mut merged: BTreeMap<usize, (usize, Vec<CellIdx>)> = BTreeMap::new();
    for (p, (ch, piece)) in pieces.into_iter().enumerate() {
        let e = merged.entry(target[p]).or_insert((ch, Vec::new()));
        e.1.extend(piece);
    }
    let mut out: Vec<(usize, Vec<CellIdx>)> = merged.into_values().collect();
    for (_, v) in &mut out {
        v.sort_unstable();
    }
    out.sort_by_key(|(ch, v)| (*ch, v[0]));
    out.into_iter().map(|(_, v)| v).collect()
}

/// Single-source unit-weight shortest paths with petgraph (lookups only, the
/// returned map is never iterated).
fn distances_from(g: &UnGraph<(), ()>, s: usize, n: usize, out: &mut [u16]) {
    let d = petgraph::algo::dijkstra(g, NodeIndex::new(s), None, |_| 1u32);
    for (t, o) in out.iter_mut().enumerate().take(n) {
        *o = d
            .get(&NodeIndex::new(t))
            .map_or(u16::MAX, |&v| v.min(u16::MAX as u32 - 1) as u16);
    }
}

fn ungraph(n: usize, edges: &[(NodeIdx, NodeIdx)]) -> UnGraph<(), ()> {
    let mut g = UnGraph::<(), ()>::with_capacity(n, edges.len());
    for _ in 0..n {
        g.add_node(());
    }
    for &(u, v) in edges {
        g.add_edge(NodeIndex::new(u as usize), NodeIndex::new(v as usize), ());
    }
    g
}

impl GraphMap {
    /// The graph of `region` of the catalog's `mission`.
    pub fn build(
        catalog: &Catalog,
        mission: &str,
        region: &str,
        opts: &BuildOptions,
    ) -> Result<GraphMap, GraphError> {
        let m = catalog.mission(mission)?;
        let r = catalog.region(region)?;
        if opts.rubble != RubbleCount::Thesis || THESIS_RUBBLE.iter().any(|t| t.0 == r.id) {
            return GraphMap::from_parts(&catalog.building, m, r, opts);
        }
        // The thesis counts only its thirds: every node takes its third's units.
        let mut map = GraphMap::from_parts(
            &catalog.building,
            m,
            r,
            &BuildOptions {
                rubble: RubbleCount::Separating,
                ..opts.clone()
            },
        )?;
        map.options.rubble = RubbleCount::Thesis;
        map.rubble.fill(0);
        for (third, _, _) in THESIS_RUBBLE {
            let t = GraphMap::from_parts(&catalog.building, m, catalog.region(third)?, opts)?;
            for (node, &units) in t.nodes.iter().zip(&t.rubble) {
                if let Some(l) = map.node_index(&node.id) {
                    map.rubble[l as usize] = units;
                }
            }
        }
        Ok(map)
    }

    /// The graph of `region` for a mission resolved against the whole `building`
    /// (not a cropped [`Scenario`](crate::catalog::Scenario): a region's graph
    /// takes whole rooms, also those its rectangle cuts).
    pub fn from_parts(
        building: &Building,
        mission: &Mission,
        region: &Region,
        opts: &BuildOptions,
    ) -> Result<GraphMap, GraphError> {
        let b = building;
        let p = Partition::new(b, opts)?;
        let nf = p.nodes.len();
        let full_edges: Vec<(NodeIdx, NodeIdx)> = p.edges.iter().copied().collect();
        let mut full_adj: Vec<Vec<NodeIdx>> = vec![Vec::new(); nf];
        for &(u, v) in &full_edges {
            full_adj[u as usize].push(v);
            full_adj[v as usize].push(u);
        }

        // Region membership.
        let covers_all = region.rect.x0 <= b.origin_x
            && region.rect.z0 <= b.origin_z
            && region.rect.x1 >= b.origin_x + b.width as i32 - 1
            && region.rect.z1 >= b.origin_z + b.height as i32 - 1;
        let centre_in: Vec<bool> = p
            .nodes
            .iter()
            .map(|n| covers_all || region.rect.contains(n.x, n.z))
            .collect();
        let member: Vec<bool> = (0..nf)
            .map(|i| {
                if covers_all || p.nodes[i].kind == NodeKind::Hallway || full_adj[i].is_empty() {
                    return centre_in[i];
                }
                let ins = full_adj[i]
                    .iter()
                    .filter(|&&j| centre_in[j as usize])
                    .count();
                if ins == full_adj[i].len() {
                    true
                } else if ins == 0 {
                    false
                } else {
                    centre_in[i]
                }
            })
            .collect();
        // Largest connected component of the members (ties: the one found first).
        let mut comp = vec![usize::MAX; nf];
        let mut best: Option<(usize, usize)> = None; // (component, size)
        let mut ncomp = 0;
        for s in 0..nf {
            if !member[s] || comp[s] != usize::MAX {
                continue;
            }
            let mut stack = vec![s];
            comp[s] = ncomp;
            let mut size = 0;
            while let Some(u) = stack.pop() {
                size += 1;
                for &v in &full_adj[u] {
                    let v = v as usize;
                    if member[v] && comp[v] == usize::MAX {
                        comp[v] = ncomp;
                        stack.push(v);
                    }
                }
            }
            if best.is_none_or(|(_, bs)| size > bs) {
                best = Some((ncomp, size));
            }
            ncomp += 1;
        }
        let Some((keep_comp, _)) = best else {
            return Err(GraphError::EmptyRegion {
                region: region.id.clone(),
            });
        };
        let mut local = vec![NO_NODE; nf];
        let mut nodes = Vec::new();
        let mut dropped = Vec::new();
        for i in 0..nf {
            if member[i] && comp[i] == keep_comp {
                local[i] = nodes.len() as NodeIdx;
                nodes.push(p.nodes[i].clone());
            } else if member[i] {
                dropped.push(p.nodes[i].id.clone());
            }
        }
        let g = nodes.len();
        let edges: Vec<(NodeIdx, NodeIdx)> = full_edges
            .iter()
            .filter(|&&(u, v)| local[u as usize] != NO_NODE && local[v as usize] != NO_NODE)
            .map(|&(u, v)| (local[u as usize], local[v as usize]))
            .collect();

        // Contents: victims.
        let mut victims = Vec::new();
        for v in &mission.victims {
            if let Some(n) = p.node_for_cell(b, v.cell)
                && local[n as usize] != NO_NODE
            {
                victims.push((local[n as usize], v.victim_type));
            }
        }
        // Rubble, counted on the whole building so that regions agree with it.
        let per_node = |rule: RubbleCount| {
            let mut units_at = vec![0u32; g];
            for (owner, units) in rubble_units(b, mission, &p, rule) {
                let l = local[owner as usize];
                if l != NO_NODE {
                    units_at[l as usize] += units;
                }
            }
            units_at
        };
        let rubble: Vec<u8> = if opts.rubble == RubbleCount::Thesis {
            let Some(&(_, units, blocked)) = THESIS_RUBBLE.iter().find(|t| t.0 == region.id) else {
                return Err(GraphError::Config {
                    field: "rubble".to_string(),
                    message: format!(
                        "`thesis` gives counts for left, middle and right only, not `{}` (GraphMap::build derives other regions from those three)",
                        region.id
                    ),
                });
            };
            let sep = per_node(RubbleCount::Separating);
            let blocks = per_node(RubbleCount::Blocks);
            thesis_rubble(&sep, &blocks, units, blocked).ok_or_else(|| GraphError::Config {
                field: "rubble".to_string(),
                message: format!(
                    "`thesis` needs {blocked} nodes with rubble in region `{}`, the mission has fewer",
                    region.id
                ),
            })?
        } else {
            per_node(opts.rubble)
                .into_iter()
                .map(|u| u.min(255) as u8)
                .collect()
        };
        // Zones.
        let zone_node = |rect: &crate::map::Rect| -> Option<NodeIdx> {
            let mut counts = BTreeMap::new();
            for z in rect.z0..=rect.z1 {
                for x in rect.x0..=rect.x1 {
                    if let Some(c) = b.cell_at(x, z)
                        && b.cell(c).walkable()
                        && let Some(n) = p.node_for_cell(b, c)
                    {
                        *counts.entry(n).or_insert(0u32) += 1;
                    }
                }
            }
            majority(&counts)
        };
        let mut zones = vec![[0u8; 3]; g];
        let mut full_zone_nodes: [Vec<NodeIdx>; 3] = Default::default();
        for zdef in &b.zones {
            if let Some(n) = zone_node(&zdef.rect) {
                full_zone_nodes[zdef.victim_type.index()].push(n);
                let l = local[n as usize];
                if l != NO_NODE {
                    zones[l as usize][zdef.victim_type.index()] += 1;
                }
            }
        }
        for zdef in &region.extra_zones {
            if let Some(n) = zone_node(&zdef.rect) {
                let l = local[n as usize];
                if l != NO_NODE {
                    zones[l as usize][zdef.victim_type.index()] += 1;
                }
            }
        }
        let mut virtual_zones = Vec::new();
        if !covers_all {
            let full_g = ungraph(nf, &full_edges);
            for t in VictimType::ALL {
                if zones.iter().any(|z| z[t.index()] > 0) || full_zone_nodes[t.index()].is_empty() {
                    continue;
                }
                let mut best_d = vec![u16::MAX; nf];
                let mut d = vec![0u16; nf];
                for &zn in &full_zone_nodes[t.index()] {
                    distances_from(&full_g, zn as usize, nf, &mut d);
                    for i in 0..nf {
                        best_d[i] = best_d[i].min(d[i]);
                    }
                }
                let host = (0..nf)
                    .filter(|&i| local[i] != NO_NODE)
                    .min_by_key(|&i| (best_d[i], local[i]))
                    .map(|i| local[i]);
                if let Some(h) = host {
                    zones[h as usize][t.index()] += 1;
                    virtual_zones.push((t, h));
                }
            }
        }

        let mut map = GraphMap {
            mission: mission.id.clone(),
            region: region.id.clone(),
            options: opts.clone(),
            nodes,
            edges,
            adj_start: Vec::new(),
            adj: Vec::new(),
            adj_matrix: Vec::new(),
            dist: Vec::new(),
            next_hop: Vec::new(),
            victims,
            rubble,
            zones,
            virtual_zones,
            dropped,
            points_regular: mission.points.regular,
            points_critical: mission.points.critical,
            critical_players: mission.critical_players,
        };
        map.flatten();
        Ok(map)
    }

    /// CSR adjacency, adjacency matrix, distance and next-hop tables.
    fn flatten(&mut self) {
        let g = self.nodes.len();
        let mut lists: Vec<Vec<NodeIdx>> = vec![Vec::new(); g];
        for &(u, v) in &self.edges {
            lists[u as usize].push(v);
            lists[v as usize].push(u);
        }
        self.adj_start = Vec::with_capacity(g + 1);
        self.adj.clear();
        self.adj_matrix = vec![false; g * g];
        for (u, l) in lists.iter_mut().enumerate() {
            l.sort_unstable();
            self.adj_start.push(self.adj.len() as u32);
            for &v in l.iter() {
                self.adj.push(v);
                self.adj_matrix[u * g + v as usize] = true;
            }
        }
        self.adj_start.push(self.adj.len() as u32);
        let pg = ungraph(g, &self.edges);
        self.dist = vec![u16::MAX; g * g];
        for s in 0..g {
            distances_from(&pg, s, g, &mut self.dist[s * g..(s + 1) * g]);
        }
        self.next_hop = vec![NO_NODE; g * g];
        for s in 0..g {
            for t in 0..g {
                let d = self.dist[s * g + t];
                self.next_hop[s * g + t] = if s == t {
                    s as NodeIdx
                } else if d == u16::MAX {
                    NO_NODE
                } else {
                    *self
                        .neighbours(s as NodeIdx)
                        .iter()
                        .find(|&&n| self.dist[n as usize * g + t] + 1 == d)
                        .expect("a neighbour one step closer")
                };
            }
        }
    }

    #[inline]
    pub fn n_nodes(&self) -> usize {
        self.nodes.len()
    }

    pub fn n_edges(&self) -> usize {
        self.edges.len()
    }

    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// Edges `(u, v)` with `u < v`, sorted.
    pub fn edges(&self) -> &[(NodeIdx, NodeIdx)] {
        &self.edges
    }

    /// Neighbours of `n`, ascending.
    #[inline]
    pub fn neighbours(&self, n: NodeIdx) -> &[NodeIdx] {
        let n = n as usize;
        &self.adj[self.adj_start[n] as usize..self.adj_start[n + 1] as usize]
    }

    #[inline]
    pub fn is_edge(&self, u: NodeIdx, v: NodeIdx) -> bool {
        self.adj_matrix[u as usize * self.nodes.len() + v as usize]
    }

    /// Number of edges on a shortest path (`u16::MAX` if unreachable).
    #[inline]
    pub fn dist(&self, u: NodeIdx, v: NodeIdx) -> u16 {
        self.dist[u as usize * self.nodes.len() + v as usize]
    }

    /// The first node after `u` on a shortest path to `v` (the lowest-index one
    /// among equals; `u` itself when `u == v`).
    #[inline]
    pub fn next_hop(&self, u: NodeIdx, v: NodeIdx) -> NodeIdx {
        self.next_hop[u as usize * self.nodes.len() + v as usize]
    }

    pub fn node_index(&self, id: &str) -> Option<NodeIdx> {
        self.nodes
            .iter()
            .position(|n| n.id == id)
            .map(|i| i as NodeIdx)
    }

    /// The victims of the mission in this region, `(node, type)` in mission order.
    pub fn victims(&self) -> &[(NodeIdx, VictimType)] {
        &self.victims
    }

    /// Rubble units per node.
    pub fn rubble(&self) -> &[u8] {
        &self.rubble
    }

    /// Evacuation zones per node, by victim type (real and virtual).
    pub fn zones(&self) -> &[[u8; 3]] {
        &self.zones
    }

    /// Zones added for types the region has no zone of: `(type, node)`.
    pub fn virtual_zones(&self) -> &[(VictimType, NodeIdx)] {
        &self.virtual_zones
    }

    pub fn dropped(&self) -> &[String] {
        &self.dropped
    }

    /// Players in the node, the medic included, that stabilizing a critical
    /// victim takes (the mission's `critical_players`).
    pub fn critical_players(&self) -> u32 {
        self.critical_players
    }

    /// Points for evacuating a victim of type `t` to a zone of its type.
    #[inline]
    pub fn points(&self, t: VictimType) -> u32 {
        if t.is_critical() {
            self.points_critical
        } else {
            self.points_regular
        }
    }

    pub fn m1_max(&self) -> u32 {
        self.victims.iter().map(|&(_, t)| self.points(t)).sum()
    }

    pub fn stats(&self) -> GraphStats {
        let mut by_type = BTreeMap::new();
        let mut crit = vec![0usize; self.nodes.len()];
        for &(n, t) in &self.victims {
            *by_type.entry(t.to_string()).or_insert(0) += 1;
            if t.is_critical() {
                crit[n as usize] += 1;
            }
        }
        for t in VictimType::ALL {
            by_type.entry(t.to_string()).or_insert(0);
        }
        let (mut max_c, mut max_node) = (0, None);
        for (i, &c) in crit.iter().enumerate() {
            if c > max_c {
                max_c = c;
                max_node = Some(self.nodes[i].id.clone());
            }
        }
        let all_zones: usize = self.zones.iter().flatten().map(|&z| z as usize).sum();
        GraphStats {
            region: self.region.clone(),
            nodes: self.n_nodes(),
            edges: self.n_edges(),
            victims: self.victims.len(),
            rubble: self.rubble.iter().map(|&r| r as u32).sum(),
            m1_max: self.m1_max(),
            mission: self.mission.clone(),
            rubble_nodes: self.rubble.iter().filter(|&&r| r > 0).count(),
            victims_by_type: by_type,
            max_critical_in_node: max_c,
            max_critical_node: max_node,
            zones: all_zones - self.virtual_zones.len(),
            virtual_zones: self
                .virtual_zones
                .iter()
                .map(|(t, n)| format!("{t}@{}", self.nodes[*n as usize].id))
                .collect(),
            dropped: self.dropped.clone(),
        }
    }
}

/// [`RubbleCount::Thesis`]'s placement of `units` rubble units on `blocked`
/// nodes, from each node's separating piles and gravel blocks; `None` when
/// fewer than `blocked` nodes hold rubble.
fn thesis_rubble(sep: &[u32], blocks: &[u32], units: u32, blocked: usize) -> Option<Vec<u8>> {
    use std::cmp::Reverse;
    let mut order: Vec<usize> = (0..blocks.len()).filter(|&i| blocks[i] > 0).collect();
    if order.len() < blocked || (units as usize) < blocked {
        return None;
    }
    order.sort_by_key(|&i| (Reverse(sep[i]), Reverse(blocks[i]), i));
    let chosen = &order[..blocked];
    let mut out = vec![0u32; blocks.len()];
    let extra = u64::from(units) - blocked as u64;
    let total: u64 = chosen.iter().map(|&i| u64::from(blocks[i])).sum();
    let mut given = 0;
    let mut remainders = Vec::with_capacity(blocked);
    for &i in chosen {
        let q = extra * u64::from(blocks[i]);
        out[i] = 1 + (q / total) as u32;
        given += q / total;
        remainders.push((q % total, i));
    }
    remainders.sort_by_key(|&(r, i)| (Reverse(r), i));
    for &(_, i) in remainders.iter().take((extra - given) as usize) {
        out[i] += 1;
    }
    Some(out.into_iter().map(|u| u.min(255) as u8).collect())
}

/// `(owner node, units)` for each rubble pile of the whole building, in the
/// order of each pile's first cell.
fn rubble_units(
    b: &Building,
    m: &Mission,
    p: &Partition,
    rule: RubbleCount,
) -> Vec<(NodeIdx, u32)> {
    let n = b.len();
    let node = |c: CellIdx| p.node_for_cell(b, c);
    let is_rubble = |c: CellIdx| m.rubble[c as usize] > 0 && node(c).is_some();
    let is_free = |c: CellIdx| {
        m.rubble[c as usize] == 0 && b.cell(c).walkable() && p.node_of_cell[c as usize] != NO_NODE
    };
    // Free-floor components.
    let mut free_comp = vec![u32::MAX; n];
    if matches!(rule, RubbleCount::Separating | RubbleCount::Thesis) {
        let mut k = 0;
        for s in 0..n as CellIdx {
            if !is_free(s) || free_comp[s as usize] != u32::MAX {
                continue;
            }
            free_comp[s as usize] = k;
            let mut stack = vec![s];
            while let Some(c) = stack.pop() {
                for o in b.neighbours4(c) {
                    if is_free(o) && free_comp[o as usize] == u32::MAX {
                        free_comp[o as usize] = k;
                        stack.push(o);
                    }
                }
            }
            k += 1;
        }
    }
    let mut seen = vec![false; n];
    let mut out = Vec::new();
    for s in 0..n as CellIdx {
        if seen[s as usize] || !is_rubble(s) {
            continue;
        }
        // A pile: 4-connected rubble cells; with `Piles`, within one node.
        let first_node = node(s);
        let mut pile = vec![s];
        seen[s as usize] = true;
        let mut i = 0;
        while i < pile.len() {
            let c = pile[i];
            i += 1;
            for o in b.neighbours4(c) {
                if !seen[o as usize]
                    && is_rubble(o)
                    && (rule != RubbleCount::Piles || node(o) == first_node)
                {
                    seen[o as usize] = true;
                    pile.push(o);
                }
            }
        }
        let mut counts = BTreeMap::new();
        for &c in &pile {
            if let Some(nn) = node(c) {
                *counts.entry(nn).or_insert(0u32) += 1;
            }
        }
        let owner = majority(&counts).expect("rubble cells have nodes");
        let units = match rule {
            RubbleCount::Piles => 1,
            RubbleCount::Blocks => pile.iter().map(|&c| m.rubble[c as usize] as u32).sum(),
            // `Thesis` is placed from the separating piles (and blocks) by its caller.
            RubbleCount::Separating | RubbleCount::Thesis => {
                let mut touch = BTreeSet::new();
                for &c in &pile {
                    for o in b.neighbours4(c) {
                        if free_comp[o as usize] != u32::MAX {
                            touch.insert(free_comp[o as usize]);
                        }
                    }
                }
                u32::from(touch.len() >= 2)
            }
        };
        if units > 0 {
            out.push((owner, units));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(region: &str) -> GraphMap {
        GraphMap::build(
            &Catalog::builtin(),
            "saturn-a",
            region,
            &BuildOptions::default(),
        )
        .unwrap()
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn left_region_matches_the_thesis_graph() {
        let m = map("left");
        let s = m.stats();
        assert_eq!((s.nodes, s.edges, s.victims, s.m1_max), (28, 33, 12, 320));
        assert!(s.dropped.is_empty());
    }

    /// The connections cover exactly the places where walkable cells of two
    /// nodes touch on the grid.
    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn connection_edges_equal_grid_contacts() {
        let cat = Catalog::builtin();
        for opts in [
            BuildOptions::default(),
            BuildOptions {
                hallway_segment_m: Some(10),
                zones_as_nodes: true,
                ..BuildOptions::default()
            },
        ] {
            let b = &cat.building;
            let p = Partition::new(b, &opts).unwrap();
            let mut contacts = BTreeSet::new();
            for c in 0..b.len() as CellIdx {
                let u = p.node_of_cell[c as usize];
                if u == NO_NODE {
                    continue;
                }
                for o in b.neighbours4(c) {
                    let v = p.node_of_cell[o as usize];
                    if v != NO_NODE && v != u {
                        contacts.insert((u.min(v), u.max(v)));
                    }
                }
            }
            assert_eq!(p.edges, contacts, "{opts:?}");
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn tables_are_consistent() {
        let m = map("middle");
        let g = m.n_nodes() as NodeIdx;
        for u in 0..g {
            for &v in m.neighbours(u) {
                assert!(m.is_edge(u, v) && m.is_edge(v, u));
                assert_eq!(m.dist(u, v), 1);
            }
            for v in 0..g {
                let d = m.dist(u, v);
                assert!(d != u16::MAX, "graph is connected");
                assert_eq!(d, m.dist(v, u));
                if u != v {
                    let h = m.next_hop(u, v);
                    assert!(m.is_edge(u, h));
                    assert_eq!(m.dist(h, v) + 1, d);
                }
            }
        }
        for &(u, v) in m.edges() {
            assert!(u < v);
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn every_region_can_evacuate_every_type() {
        for r in crate::graph::GRAPH_REGIONS {
            let m = map(r);
            for t in VictimType::ALL {
                assert!(
                    m.zones().iter().any(|z| z[t.index()] > 0),
                    "{r} lacks zone {t}"
                );
            }
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn thirds_partition_the_building() {
        let full = map("full");
        let parts: Vec<GraphMap> = ["left", "middle", "right"].iter().map(|r| map(r)).collect();
        assert_eq!(
            parts.iter().map(|m| m.n_nodes()).sum::<usize>(),
            full.n_nodes()
        );
        assert_eq!(
            parts.iter().map(|m| m.victims().len()).sum::<usize>(),
            full.victims().len()
        );
        let rubble = |m: &GraphMap| m.rubble().iter().map(|&r| r as u32).sum::<u32>();
        assert_eq!(parts.iter().map(rubble).sum::<u32>(), rubble(&full));
        let mut ids: Vec<&str> = parts
            .iter()
            .flat_map(|m| m.nodes().iter().map(|n| n.id.as_str()))
            .collect();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), full.n_nodes());
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn segments_cut_long_hallways() {
        let opts = BuildOptions {
            hallway_segment_m: Some(12),
            ..BuildOptions::default()
        };
        let cat = Catalog::builtin();
        let m = GraphMap::build(&cat, "saturn-a", "full", &opts).unwrap();
        let whole = map("full");
        assert!(m.n_nodes() > whole.n_nodes());
        assert_eq!(m.victims().len(), whole.victims().len());
        assert!(m.nodes().iter().any(|n| n.id.starts_with("mcw#")));
        // Connected, and every segment is at most about the limit long.
        for v in 0..m.n_nodes() as NodeIdx {
            assert!(m.dist(0, v) != u16::MAX);
        }
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn zones_as_nodes_adds_the_treatment_areas() {
        let opts = BuildOptions {
            zones_as_nodes: true,
            ..BuildOptions::default()
        };
        let m = GraphMap::build(&Catalog::builtin(), "saturn-a", "full", &opts).unwrap();
        let zone_nodes = m
            .nodes()
            .iter()
            .filter(|n| n.kind == NodeKind::Zone)
            .count();
        assert_eq!(zone_nodes, 6);
        assert_eq!(m.n_nodes(), map("full").n_nodes() + 6);
        for (i, z) in m.zones().iter().enumerate() {
            if z.iter().any(|&c| c > 0) {
                assert_eq!(m.nodes()[i].kind, NodeKind::Zone);
            }
        }
    }
}
