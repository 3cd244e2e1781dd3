//! `usar maps import`: converts the ASIST Study 3 data (testbed semantic map,
//! base map, MapBlocks overlays, ModSettings.json) into the project's own map
//! files in `maps/`. The conversion rules are documented in `maps/README.md`;
//! every rule here has a line there.

use anyhow::{Context, Result, bail};
use serde::Deserialize;
use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::path::Path;
use usar_core::map::{
    Area, AreaIdx, AreaKind, Building, Cell, Connection, ConnectionKind, EvacuationZone,
    MISSION_FORMAT, MissionFile, NO_AREA, Perturbation, Points, Rect, RubbleDef, Side,
    SignalPlateDef, ThreatPlateDef, Timing, VictimDef, VictimType,
};

/// The building grid: x -2225..=-2087, z -11..=64 (the main floor of Saturn 2.6).
pub const ORIGIN_X: i32 = -2225;
pub const ORIGIN_Z: i32 = -11;
pub const WIDTH: usize = 139;
pub const HEIGHT: usize = 76;

/// Missions converted: (id, name, overlay file, ModSettings mission name).
pub const MISSIONS: [(&str, &str, &str, &str); 5] = [
    (
        "saturn-a",
        "Saturn A",
        "MapBlocks_SaturnA_2.3_xyz.csv",
        "Saturn_A",
    ),
    (
        "saturn-b",
        "Saturn B",
        "MapBlocks_SaturnB_2.3_xyz.csv",
        "Saturn_B",
    ),
    (
        "saturn-c",
        "Saturn C",
        "MapBlocks_SaturnC_2.3_xyz.csv",
        "Saturn_C",
    ),
    (
        "saturn-d",
        "Saturn D",
        "MapBlocks_SaturnD_2.3_xyz.csv",
        "Saturn_D",
    ),
    (
        "training",
        "Saturn training",
        "MapBlocks_Training_Saturn_2.4_xyz.csv",
        "Training",
    ),
];

const SEMANTIC_MAP: &str = "Saturn_2.6_3D_sm_v1.0.json";
const BASE_MAP: &str = "Saturn_2.6_3D_bm_v1.0.json";
const MOD_SETTINGS: &str = "ModSettings.json";

#[derive(Deserialize)]
struct SemanticMap {
    locations: Vec<Location>,
    connections: Vec<SmConnection>,
}

#[derive(Deserialize)]
struct Location {
    id: String,
    name: String,
    #[serde(rename = "type")]
    kind: String,
    #[serde(default)]
    child_locations: Vec<String>,
    bounds: Option<Bounds>,
}

#[derive(Deserialize)]
struct Bounds {
    coordinates: Vec<XZ>,
}

#[derive(Deserialize, Clone, Copy)]
struct XZ {
    x: i32,
    z: i32,
}

#[derive(Deserialize)]
struct SmConnection {
    id: String,
    #[serde(rename = "type")]
    kind: String,
    bounds: Bounds,
    connected_locations: Vec<String>,
}

#[derive(Deserialize)]
struct BaseMap {
    /// `[[x, y, z] top, [x, y, z] bottom, material, ...]`
    doors: Vec<Vec<serde_json::Value>>,
    /// `[[x, y, z], material, data, (sign text)]`
    data: Vec<Vec<serde_json::Value>>,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct ModSettings {
    mission_length: MinSec,
    planning_end_time: MinSec,
    mission_length_training: MinSec,
    triage_points: TriagePoints,
    proximity_victim_player_count: u32,
    rubble_collapse_block_interval: u32,
    #[serde(rename = "safeZonesA")]
    safe_zones_a: Vec<SafeZone>,
    #[serde(rename = "safeZonesB")]
    safe_zones_b: Vec<SafeZone>,
    #[serde(rename = "safeZonesC")]
    safe_zones_c: Vec<SafeZone>,
    #[serde(rename = "blackout_perturbation")]
    blackout: Vec<PerturbationSetting>,
    #[serde(rename = "rubble_perturbation")]
    rubble: Vec<PerturbationSetting>,
}

#[derive(Deserialize, Clone, Copy)]
struct MinSec {
    minute: u32,
    second: u32,
}

impl MinSec {
    fn secs(self) -> u32 {
        self.minute * 60 + self.second
    }
}

#[derive(Deserialize)]
struct TriagePoints {
    regular: u32,
    critical: u32,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct SafeZone {
    min_x: i32,
    max_x: i32,
    min_z: i32,
    max_z: i32,
}

#[derive(Deserialize)]
struct PerturbationSetting {
    triggering_mission: String,
    start: MinSec,
    end: MinSec,
    file: Option<String>,
}

/// One row of a MapBlocks CSV.
struct Block {
    x: i32,
    y: i32,
    z: i32,
    kind: String,
    options: String,
    room: String,
}

fn read_json<T: serde::de::DeserializeOwned>(dir: &Path, name: &str) -> Result<T> {
    let path = dir.join(name);
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: malformed", path.display()))
}

fn read_blocks(path: &Path) -> Result<Vec<Block>> {
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_path(path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let mut out = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let rec = rec.with_context(|| format!("{}: row {}", path.display(), i + 2))?;
        let loc = rec.get(0).unwrap_or("");
        let xyz: Vec<i32> = loc
            .split_whitespace()
            .map(str::parse)
            .collect::<Result<_, _>>()
            .with_context(|| {
                format!("{}: row {}: bad LocationXYZ `{loc}`", path.display(), i + 2)
            })?;
        if xyz.len() != 3 {
            bail!(
                "{}: row {}: LocationXYZ `{loc}` needs 3 numbers",
                path.display(),
                i + 2
            );
        }
        out.push(Block {
            x: xyz[0],
            y: xyz[1],
            z: xyz[2],
            kind: rec.get(1).unwrap_or("").to_string(),
            options: rec.get(3).unwrap_or("").to_string(),
            room: rec.get(4).unwrap_or("").to_string(),
        });
    }
    Ok(out)
}

/// Blocks an agent walks through (decorations, redstone, plates, signs).
fn non_colliding(material: &str) -> bool {
    material.ends_with("pressure_plate")
        || material.ends_with("_sign")
        || matches!(
            material,
            "wall_banner"
                | "redstone_wire"
                | "redstone_torch"
                | "rail"
                | "detector_rail"
                | "snow_layer"
                | "stone_button"
                | "lever"
                | "reeds"
                | "web"
                | "fire"
                | "flower_pot"
                | "unpowered_repeater"
                | "unpowered_comparator"
                // Rubble comes from the mission overlays, not the base map.
                | "gravel"
        )
}

/// Colliding blocks that do not stop sight.
fn see_through(material: &str) -> bool {
    material.contains("glass")
        || material.ends_with("fence")
        || material.ends_with("stairs")
        || material.ends_with("slab") && material != "double_stone_slab"
        || matches!(
            material,
            "barrier" | "cauldron" | "brewing_stand" | "chest" | "trapped_chest"
        )
}

fn classify(column: &BTreeMap<i32, &str>, door: bool) -> Cell {
    if door {
        return Cell::Door;
    }
    // Stairs and half slabs on the floor are stepped onto, as in Minecraft.
    let step_up =
        |m: &str| m.ends_with("stairs") || m.ends_with("slab") && m != "double_stone_slab";
    let solid = |y: i32| {
        column
            .get(&y)
            .is_some_and(|m| !(non_colliding(m) || y == 60 && step_up(m)))
    };
    let opaque = |y: i32| {
        column
            .get(&y)
            .is_some_and(|m| !non_colliding(m) && !see_through(m))
    };
    if !solid(60) && !solid(61) {
        return Cell::Floor;
    }
    if opaque(61) {
        if opaque(60) && solid(62) {
            Cell::Wall
        } else {
            Cell::TallFurniture
        }
    } else if column.get(&61).is_some_and(|m| m.contains("glass")) {
        Cell::Glass
    } else {
        Cell::LowFurniture
    }
}

fn xyz(v: &serde_json::Value) -> Option<[i32; 3]> {
    let a = v.as_array()?;
    if a.len() != 3 {
        return None;
    }
    let n = |i: usize| a[i].as_i64().map(|x| x as i32);
    Some([n(0)?, n(1)?, n(2)?])
}

fn in_grid(x: i32, z: i32) -> Option<usize> {
    let c = x - ORIGIN_X;
    let r = z - ORIGIN_Z;
    (c >= 0 && r >= 0 && (c as usize) < WIDTH && (r as usize) < HEIGHT)
        .then(|| r as usize * WIDTH + c as usize)
}

fn rect_of(b: &Bounds) -> Rect {
    let xs = b.coordinates.iter().map(|p| p.x);
    let zs = b.coordinates.iter().map(|p| p.z);
    Rect {
        x0: xs.clone().min().unwrap_or(0),
        x1: xs.max().unwrap_or(0),
        z0: zs.clone().min().unwrap_or(0),
        z1: zs.max().unwrap_or(0),
    }
}

/// What the import produced, for the command's report.
#[derive(Debug, Default)]
pub struct ImportReport {
    pub lines: Vec<String>,
}

pub fn import(source: &Path, out: &Path) -> Result<ImportReport> {
    let mut report = ImportReport::default();
    let sm: SemanticMap = read_json(source, SEMANTIC_MAP)?;
    let bm: BaseMap = read_json(source, BASE_MAP)?;
    let settings: ModSettings = read_json(source, MOD_SETTINGS)?;

    // --- cells from the base map ---
    let mut columns: BTreeMap<usize, BTreeMap<i32, &str>> = BTreeMap::new();
    for (n, entry) in bm.data.iter().enumerate() {
        let (Some(pos), Some(material)) = (
            entry.first().and_then(xyz),
            entry.get(1).and_then(|m| m.as_str()),
        ) else {
            bail!("{BASE_MAP}: data[{n}] is not [[x, y, z], material, ...]");
        };
        if let Some(i) = in_grid(pos[0], pos[2]) {
            columns.entry(i).or_default().insert(pos[1], material);
        }
    }
    let mut doors = BTreeSet::new();
    for (n, entry) in bm.doors.iter().enumerate() {
        for p in entry.iter().take(2) {
            let pos = xyz(p).with_context(|| {
                format!("{BASE_MAP}: doors[{n}] is not [[x, y, z], [x, y, z], ...]")
            })?;
            if let Some(i) = in_grid(pos[0], pos[2]) {
                doors.insert(i);
            }
        }
    }
    let empty = BTreeMap::new();
    let cells: Vec<Cell> = (0..WIDTH * HEIGHT)
        .map(|i| classify(columns.get(&i).unwrap_or(&empty), doors.contains(&i)))
        .collect();

    // --- areas from the semantic map ---
    let mut parent: BTreeMap<&str, &str> = BTreeMap::new();
    for l in &sm.locations {
        for c in &l.child_locations {
            parent.insert(c.as_str(), l.id.as_str());
        }
    }
    let top = |id: &str| -> String {
        let mut cur: &str = id;
        while let Some(p) = parent.get(cur) {
            cur = p;
        }
        cur.to_string()
    };
    let mut areas = Vec::new();
    let mut area_index: BTreeMap<String, AreaIdx> = BTreeMap::new();
    for l in &sm.locations {
        if parent.contains_key(l.id.as_str()) {
            continue;
        }
        let kind = match l.kind.as_str() {
            "room" => AreaKind::Room,
            "hallway" => AreaKind::Hallway,
            "bathroom" => AreaKind::Bathroom,
            "treatment" => AreaKind::Treatment,
            other => bail!(
                "{SEMANTIC_MAP}: location `{}` has unknown type `{other}`",
                l.id
            ),
        };
        let name = if l.name == "UNKNOWN" {
            format!("Hallway {}", l.id)
        } else {
            l.name.split_whitespace().collect::<Vec<_>>().join(" ")
        };
        area_index.insert(l.id.clone(), areas.len() as AreaIdx);
        areas.push(Area {
            id: l.id.clone(),
            name,
            kind,
        });
    }
    // Paint rectangles, largest first, so that smaller (more specific) ones win.
    let mut rects: Vec<(Rect, AreaIdx)> = sm
        .locations
        .iter()
        .filter_map(|l| {
            let b = l.bounds.as_ref()?;
            Some((rect_of(b), area_index[&top(&l.id)]))
        })
        .collect();
    rects.sort_by_key(|(r, _)| std::cmp::Reverse((r.x1 - r.x0 + 1) * (r.z1 - r.z0 + 1)));
    let mut area_of = vec![NO_AREA; WIDTH * HEIGHT];
    for (r, a) in &rects {
        for z in r.z0..=r.z1 {
            for x in r.x0..=r.x1 {
                if let Some(i) = in_grid(x, z)
                    && cells[i] != Cell::Wall
                {
                    area_of[i] = *a;
                }
            }
        }
    }
    // Walkable cells outside every rectangle (mostly door cells) take the area of
    // the nearest labelled cell, breadth first in a fixed order, up to
    // FILL_DEPTH cells away (enough for doorways; the floor outside the
    // building stays unlabelled).
    const FILL_DEPTH: u8 = 2;
    let mut queue: VecDeque<(usize, u8)> = (0..area_of.len())
        .filter(|&i| area_of[i] != NO_AREA)
        .map(|i| (i, 0))
        .collect();
    let mut filled = 0;
    while let Some((i, depth)) = queue.pop_front() {
        if depth == FILL_DEPTH {
            continue;
        }
        let (r, c) = (i / WIDTH, i % WIDTH);
        for (dr, dc) in [(-1i32, 0i32), (1, 0), (0, -1), (0, 1)] {
            let (nr, nc) = (r as i32 + dr, c as i32 + dc);
            if nr < 0 || nc < 0 || nr as usize >= HEIGHT || nc as usize >= WIDTH {
                continue;
            }
            let j = nr as usize * WIDTH + nc as usize;
            if area_of[j] == NO_AREA && cells[j].walkable() {
                area_of[j] = area_of[i];
                filled += 1;
                queue.push_back((j, depth + 1));
            }
        }
    }
    report.lines.push(format!(
        "{filled} walkable cells outside any semantic-map rectangle took their nearest area"
    ));

    // --- connections ---
    let mut connections = Vec::new();
    for c in &sm.connections {
        let kind = match c.kind.as_str() {
            "door" => ConnectionKind::Door,
            "double_door" => ConnectionKind::DoubleDoor,
            "opening" => ConnectionKind::Opening,
            "extension" => ConnectionKind::Extension,
            other => bail!(
                "{SEMANTIC_MAP}: connection `{}` has unknown type `{other}`",
                c.id
            ),
        };
        let set: BTreeSet<String> = c.connected_locations.iter().map(|l| top(l)).collect();
        for a in &set {
            if !area_index.contains_key(a) {
                bail!(
                    "{SEMANTIC_MAP}: connection `{}` names unknown location `{a}`",
                    c.id
                );
            }
        }
        if set.len() < 2 {
            continue; // links two parts of one area
        }
        let r = rect_of(&c.bounds);
        connections.push(Connection {
            id: c.id.clone(),
            kind,
            areas: set.into_iter().collect(),
            x0: r.x0,
            z0: r.z0,
            x1: r.x1,
            z1: r.z1,
        });
    }

    // --- evacuation zones: ModSettings rectangles, named after the semantic map ---
    let mut zones = Vec::new();
    for (vt, list) in [
        (VictimType::A, &settings.safe_zones_a),
        (VictimType::B, &settings.safe_zones_b),
        (VictimType::C, &settings.safe_zones_c),
    ] {
        for s in list {
            let rect = Rect {
                x0: s.min_x,
                x1: s.max_x,
                z0: s.min_z,
                z1: s.max_z,
            };
            let treatment = sm
                .locations
                .iter()
                .filter(|l| l.kind == "treatment")
                .find(|l| {
                    l.bounds.as_ref().is_some_and(|b| {
                        let t = rect_of(b);
                        t.contains(rect.x0, rect.z0) && t.contains(rect.x1, rect.z1)
                    })
                })
                .with_context(|| {
                    format!(
                        "{MOD_SETTINGS}: safe zone {vt} at x={} z={} lies in no treatment area",
                        s.min_x, s.min_z
                    )
                })?;
            zones.push(EvacuationZone {
                id: treatment.id.clone(),
                victim_type: vt,
                side: if rect.z0 < 30 {
                    Side::North
                } else {
                    Side::South
                },
                rect,
            });
        }
    }
    zones.sort_by_key(|z| (z.victim_type, z.side as u8));

    let building = Building::from_parts(
        "Saturn 2.6".to_string(),
        ORIGIN_X,
        ORIGIN_Z,
        WIDTH,
        HEIGHT,
        cells,
        area_of,
        areas,
        connections,
        zones,
    )?;
    let building_dir = out.join("saturn");
    std::fs::create_dir_all(&building_dir)?;
    std::fs::write(
        building_dir.join("building.json"),
        building.to_json(&format!("{SEMANTIC_MAP} + {BASE_MAP} + {MOD_SETTINGS}")),
    )?;
    report.lines.push(format!(
        "building: {}x{} cells, {} areas, {} connections, {} zones",
        building.width,
        building.height,
        building.areas.len(),
        building.connections.len(),
        building.zones.len()
    ));

    // --- missions ---
    let mission_dir = out.join("missions");
    std::fs::create_dir_all(&mission_dir)?;
    let perturbation_rubble = read_blocks(&source.join("Perturbation_Rubble_1.0.csv"))?;
    for (id, name, file, settings_name) in MISSIONS {
        let blocks = read_blocks(&source.join(file))?;
        let mission = convert_mission(
            id,
            name,
            file,
            settings_name,
            &blocks,
            &perturbation_rubble,
            &settings,
            &building,
            &mut report,
        )?;
        let text = serde_json::to_string_pretty(&mission)? + "\n";
        // Validate exactly what is written.
        usar_core::map::Mission::from_json(file, &text, &building)?;
        std::fs::write(mission_dir.join(format!("{id}.json")), text)?;
    }
    Ok(report)
}

#[allow(clippy::too_many_arguments)]
fn convert_mission(
    id: &str,
    name: &str,
    file: &str,
    settings_name: &str,
    blocks: &[Block],
    perturbation_rubble: &[Block],
    settings: &ModSettings,
    building: &Building,
    report: &mut ImportReport,
) -> Result<MissionFile> {
    let area_at = |x: i32, z: i32| -> String {
        building
            .cell_at(x, z)
            .map(|i| building.area_of(i))
            .filter(|&a| a != NO_AREA)
            .map(|a| building.areas[a as usize].id.clone())
            .unwrap_or_default()
    };
    let inside = |b: &Block| building.cell_at(b.x, b.z).is_some();
    let outside = blocks.iter().filter(|b| !inside(b)).count();
    if outside > 0 {
        report.lines.push(format!(
            "{id}: {outside} blocks outside the building grid skipped (training-world extras)"
        ));
    }
    let mut victims = Vec::new();
    let mut rubble: BTreeMap<(i32, i32), u8> = BTreeMap::new();
    let mut threat_plates = Vec::new();
    let mut signal_plates = Vec::new();
    for b in blocks.iter().filter(|b| inside(b)) {
        let vt = match b.kind.as_str() {
            "block_victim_1" => Some(VictimType::A),
            "block_victim_1b" => Some(VictimType::B),
            "block_victim_proximity" => Some(VictimType::C),
            _ => None,
        };
        if let Some(vt) = vt {
            victims.push(VictimDef {
                id: format!("v{:02}", victims.len() + 1),
                victim_type: vt,
                x: b.x,
                z: b.z,
                area: area_at(b.x, b.z),
            });
            continue;
        }
        match b.kind.as_str() {
            "gravel" => *rubble.entry((b.x, b.z)).or_default() += 1,
            "block_rubble_collapse" => {
                let n: Vec<i32> = b
                    .options
                    .split_whitespace()
                    .map(str::parse)
                    .collect::<Result<_, _>>()
                    .with_context(|| {
                        format!(
                            "{file}: collapse plate at {} {}: bad range `{}`",
                            b.x, b.z, b.options
                        )
                    })?;
                if n.len() != 6 {
                    bail!(
                        "{file}: collapse plate at {} {}: range `{}` needs 6 numbers",
                        b.x,
                        b.z,
                        b.options
                    );
                }
                let top_y = n[1].max(n[4]);
                threat_plates.push(ThreatPlateDef {
                    id: format!("t{}", threat_plates.len() + 1),
                    x: b.x,
                    z: b.z,
                    area: area_at(b.x, b.z),
                    fill: Rect {
                        x0: n[0].min(n[3]),
                        x1: n[0].max(n[3]),
                        z0: n[2].min(n[5]),
                        z1: n[2].max(n[5]),
                    },
                    fill_height: (top_y - 60 + 1).clamp(1, 3) as u8,
                });
            }
            "block_signal_victim" => {
                let rooms: Vec<String> = b
                    .room
                    .split('-')
                    .filter(|r| building.area_index(r).is_some())
                    .map(str::to_string)
                    .collect();
                let rooms = if rooms.is_empty() {
                    vec![area_at(b.x, b.z)]
                } else {
                    rooms
                };
                signal_plates.push(SignalPlateDef {
                    x: b.x,
                    z: b.z,
                    rooms,
                });
            }
            other => bail!(
                "{file}: unknown block type `{other}` at {} {} {}",
                b.x,
                b.y,
                b.z
            ),
        }
    }
    let rubble: Vec<RubbleDef> = rubble
        .into_iter()
        .map(|((x, z), h)| RubbleDef {
            x,
            z,
            height: h.min(3),
        })
        .collect();

    let training = id == "training";
    let timing = if training {
        Timing {
            planning_s: 0,
            mission_s: settings.mission_length_training.secs(),
        }
    } else {
        Timing {
            planning_s: settings.mission_length.secs() - settings.planning_end_time.secs(),
            mission_s: settings.planning_end_time.secs(),
        }
    };
    // ModSettings times are the countdown timer's reading; convert to seconds elapsed.
    let elapsed = |t: MinSec| timing.mission_s.saturating_sub(t.secs());
    let mut perturbations = Vec::new();
    for p in settings
        .rubble
        .iter()
        .filter(|p| p.triggering_mission == settings_name)
    {
        if p.file.as_deref() != Some("Perturbation_Rubble_1.0.csv") {
            bail!("{MOD_SETTINGS}: rubble perturbation for {settings_name} names an unknown file");
        }
        let mut cells: BTreeMap<(i32, i32), u8> = BTreeMap::new();
        for b in perturbation_rubble.iter().filter(|b| b.kind == "gravel") {
            *cells.entry((b.x, b.z)).or_default() += 1;
        }
        perturbations.push(Perturbation::Rubble {
            at_s: elapsed(p.start),
            rubble: cells
                .into_iter()
                .map(|((x, z), h)| RubbleDef {
                    x,
                    z,
                    height: h.min(3),
                })
                .collect(),
        });
    }
    for p in settings
        .blackout
        .iter()
        .filter(|p| p.triggering_mission == settings_name)
    {
        perturbations.push(Perturbation::Blackout {
            from_s: elapsed(p.start),
            to_s: elapsed(p.end),
        });
    }
    Ok(MissionFile {
        format: MISSION_FORMAT.to_string(),
        id: id.to_string(),
        name: name.to_string(),
        building: "saturn".to_string(),
        source: file.to_string(),
        timing,
        points: Points {
            regular: settings.triage_points.regular,
            critical: settings.triage_points.critical,
        },
        critical_players: settings.proximity_victim_player_count,
        collapse_rearm_s: settings.rubble_collapse_block_interval / 1000,
        victims,
        rubble,
        threat_plates,
        signal_plates,
        perturbations,
    })
}
