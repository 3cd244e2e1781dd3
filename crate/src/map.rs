//! The Saturn building and its missions, as the simulators see them.
//!
//! Two file formats live in `maps/` (documented in `maps/README.md`):
//!
//! * `usar-building/1` (`maps/saturn/building.json`): the static 2D plan. One
//!   character per 1 m cell (see [`Cell`]), a run-length row of area ids per row,
//!   the areas (rooms, hallways, bathrooms, evacuation zones), their connections
//!   and the six evacuation zones.
//! * `usar-mission/1` (`maps/missions/*.json`): what one mission places in the
//!   building: victims, rubble heights, threat plates, signal plates, timing,
//!   points and perturbations.
//!
//! Overlay coordinates are Minecraft `x`/`z` so that they diff against the ASIST
//! source files and testbed messages; the loader converts them to grid cells
//! (`col = x - origin_x`, `row = z - origin_z`). Loading validates everything and
//! reports the file and the field that is wrong; it never panics on bad input.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;

mod stats;
pub use stats::{MapStats, VictimCounts};

pub const BUILDING_FORMAT: &str = "usar-building/1";
pub const MISSION_FORMAT: &str = "usar-mission/1";

/// A static cell of the building plan.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum Cell {
    /// Walkable floor.
    Floor = 0,
    /// Full-height opaque wall.
    Wall = 1,
    /// Opaque furniture at eye level (bookshelves, cabinets): blocks movement and sight.
    TallFurniture = 2,
    /// Low or see-through furniture (tables, chairs, fences): blocks movement only.
    LowFurniture = 3,
    /// Glass (windows, glass walls): blocks movement only.
    Glass = 4,
    /// A door or double door: walkable.
    Door = 5,
}

impl Cell {
    pub const ALL: [Cell; 6] = [
        Cell::Floor,
        Cell::Wall,
        Cell::TallFurniture,
        Cell::LowFurniture,
        Cell::Glass,
        Cell::Door,
    ];

    pub fn to_char(self) -> char {
        match self {
            Cell::Floor => '.',
            Cell::Wall => '#',
            Cell::TallFurniture => 'F',
            Cell::LowFurniture => 'f',
            Cell::Glass => 'g',
            Cell::Door => 'D',
        }
    }

    pub fn from_char(c: char) -> Option<Cell> {
        Cell::ALL.into_iter().find(|k| k.to_char() == c)
    }

    pub fn describe(self) -> &'static str {
        match self {
            Cell::Floor => "floor",
            Cell::Wall => "wall",
            Cell::TallFurniture => "tall furniture (blocks movement and sight)",
            Cell::LowFurniture => "low furniture (blocks movement only)",
            Cell::Glass => "glass (blocks movement only)",
            Cell::Door => "door (walkable)",
        }
    }

    /// Can an agent stand here (ignoring rubble)?
    #[inline]
    pub fn walkable(self) -> bool {
        matches!(self, Cell::Floor | Cell::Door)
    }

    /// Does this cell stop sight (ignoring rubble)?
    #[inline]
    pub fn opaque(self) -> bool {
        matches!(self, Cell::Wall | Cell::TallFurniture)
    }
}

/// Victim types of the ASIST Study 3 missions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum VictimType {
    /// Abrasion (regular).
    A,
    /// Bone damage (regular).
    B,
    /// Critical.
    C,
}

impl VictimType {
    pub const ALL: [VictimType; 3] = [VictimType::A, VictimType::B, VictimType::C];

    pub fn is_critical(self) -> bool {
        self == VictimType::C
    }

    pub fn index(self) -> usize {
        self as usize
    }
}

impl fmt::Display for VictimType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            VictimType::A => "A",
            VictimType::B => "B",
            VictimType::C => "C",
        })
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AreaKind {
    Room,
    Hallway,
    Bathroom,
    Treatment,
}

/// A top-level location of the semantic map (its `*_part` children are merged in).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Area {
    pub id: String,
    pub name: String,
    pub kind: AreaKind,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ConnectionKind {
    Door,
    DoubleDoor,
    Opening,
    Extension,
}

/// A link between two areas (door, opening or hallway extension), as in the semantic map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Connection {
    pub id: String,
    pub kind: ConnectionKind,
    /// Area ids (top-level), sorted, without duplicates; two or three of them.
    pub areas: Vec<String>,
    /// Inclusive Minecraft bounds of the connection.
    pub x0: i32,
    pub z0: i32,
    pub x1: i32,
    pub z1: i32,
}

/// An inclusive rectangle in Minecraft x/z.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rect {
    pub x0: i32,
    pub z0: i32,
    pub x1: i32,
    pub z1: i32,
}

impl Rect {
    pub fn contains(&self, x: i32, z: i32) -> bool {
        (self.x0..=self.x1).contains(&x) && (self.z0..=self.z1).contains(&z)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    North,
    South,
}

/// An evacuation zone: victims of `victim_type` score when evacuated into it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvacuationZone {
    pub id: String,
    pub victim_type: VictimType,
    pub side: Side,
    /// The scoring rectangle (ModSettings.json `safeZones`).
    pub rect: Rect,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct BuildingFile {
    format: String,
    name: String,
    source: String,
    origin_x: i32,
    origin_z: i32,
    width: usize,
    height: usize,
    legend: BTreeMap<String, String>,
    cells: Vec<String>,
    areas: Vec<Area>,
    area_rows: Vec<String>,
    connections: Vec<Connection>,
    zones: Vec<EvacuationZone>,
}

/// Errors from loading map files. Each names the file and the field.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    #[error("{file}: {path}: {message}")]
    Parse {
        file: String,
        path: String,
        message: String,
    },
    #[error("{file}: field `{field}`: {message}")]
    Invalid {
        file: String,
        field: String,
        message: String,
    },
    #[error("unknown {what} `{name}` (known: {known})")]
    Unknown {
        what: &'static str,
        name: String,
        known: String,
    },
}

fn invalid(file: &str, field: impl Into<String>, message: impl Into<String>) -> MapError {
    MapError::Invalid {
        file: file.to_string(),
        field: field.into(),
        message: message.into(),
    }
}

/// Parses JSON into `T`, reporting the path of the offending field.
pub(crate) fn parse_json<T: serde::de::DeserializeOwned>(
    file: &str,
    text: &str,
) -> Result<T, MapError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| MapError::Parse {
        file: file.to_string(),
        path: e.path().to_string(),
        message: e.inner().to_string(),
    })
}

/// Cell index type used throughout the simulators (`row * width + col`).
pub type CellIdx = u32;
/// Index into [`Building::areas`].
pub type AreaIdx = u16;
/// Marks a cell that belongs to no area.
pub const NO_AREA: AreaIdx = AreaIdx::MAX;

/// The static building plan on a grid of 1 m cells.
#[derive(Clone, Debug, PartialEq)]
pub struct Building {
    pub name: String,
    pub origin_x: i32,
    pub origin_z: i32,
    pub width: usize,
    pub height: usize,
    cells: Vec<Cell>,
    area_of: Vec<AreaIdx>,
    pub areas: Vec<Area>,
    pub connections: Vec<Connection>,
    pub zones: Vec<EvacuationZone>,
    /// For each cell, the zone index + 1 it belongs to (0 = none).
    zone_of: Vec<u8>,
}

impl Building {
    /// Parses and validates a `usar-building/1` file.
    pub fn from_json(file: &str, text: &str) -> Result<Building, MapError> {
        let f: BuildingFile = parse_json(file, text)?;
        if f.format != BUILDING_FORMAT {
            return Err(invalid(
                file,
                "format",
                format!("expected `{BUILDING_FORMAT}`, found `{}`", f.format),
            ));
        }
        if f.width == 0 || f.height == 0 || f.width > 4096 || f.height > 4096 {
            return Err(invalid(file, "width", "width and height must be 1..=4096"));
        }
        if f.cells.len() != f.height {
            return Err(invalid(
                file,
                "cells",
                format!("{} rows, expected height {}", f.cells.len(), f.height),
            ));
        }
        let mut cells = Vec::with_capacity(f.width * f.height);
        for (r, row) in f.cells.iter().enumerate() {
            let before = cells.len();
            for (c, ch) in row.chars().enumerate() {
                let cell = Cell::from_char(ch).ok_or_else(|| {
                    invalid(
                        file,
                        format!("cells[{r}]"),
                        format!("unknown cell character `{ch}` at column {c}"),
                    )
                })?;
                cells.push(cell);
            }
            if cells.len() - before != f.width {
                return Err(invalid(
                    file,
                    format!("cells[{r}]"),
                    format!("{} cells, expected width {}", cells.len() - before, f.width),
                ));
            }
        }
        let mut index = BTreeMap::new();
        for (i, a) in f.areas.iter().enumerate() {
            if index.insert(a.id.as_str(), i as AreaIdx).is_some() {
                return Err(invalid(
                    file,
                    format!("areas[{i}].id"),
                    format!("duplicate area id `{}`", a.id),
                ));
            }
        }
        if f.areas.len() >= NO_AREA as usize {
            return Err(invalid(file, "areas", "too many areas"));
        }
        if f.area_rows.len() != f.height {
            return Err(invalid(
                file,
                "area_rows",
                format!("{} rows, expected height {}", f.area_rows.len(), f.height),
            ));
        }
        let mut area_of = Vec::with_capacity(f.width * f.height);
        for (r, row) in f.area_rows.iter().enumerate() {
            let field = || format!("area_rows[{r}]");
            let before = area_of.len();
            for run in row.split_whitespace() {
                let (id, count) = run.rsplit_once('*').ok_or_else(|| {
                    invalid(file, field(), format!("run `{run}` is not `ID*COUNT`"))
                })?;
                let count: usize = count
                    .parse()
                    .map_err(|_| invalid(file, field(), format!("run `{run}` has a bad count")))?;
                let idx = if id == "-" {
                    NO_AREA
                } else {
                    *index.get(id).ok_or_else(|| {
                        invalid(
                            file,
                            field(),
                            format!("run `{run}` names unknown area `{id}`"),
                        )
                    })?
                };
                area_of.extend(std::iter::repeat_n(idx, count));
            }
            if area_of.len() - before != f.width {
                return Err(invalid(
                    file,
                    field(),
                    format!(
                        "runs cover {} cells, expected width {}",
                        area_of.len() - before,
                        f.width
                    ),
                ));
            }
        }
        for (i, c) in f.connections.iter().enumerate() {
            if c.areas.len() < 2 || c.areas.len() > 3 {
                return Err(invalid(
                    file,
                    format!("connections[{i}].areas"),
                    "must name two or three areas",
                ));
            }
            for a in &c.areas {
                if !index.contains_key(a.as_str()) {
                    return Err(invalid(
                        file,
                        format!("connections[{i}].areas"),
                        format!("unknown area `{a}`"),
                    ));
                }
            }
        }
        let mut b = Building {
            name: f.name,
            origin_x: f.origin_x,
            origin_z: f.origin_z,
            width: f.width,
            height: f.height,
            zone_of: vec![0; cells.len()],
            cells,
            area_of,
            areas: f.areas,
            connections: f.connections,
            zones: Vec::new(),
        };
        for (i, z) in f.zones.iter().enumerate() {
            let mut any = false;
            for zz in z.rect.z0..=z.rect.z1 {
                for xx in z.rect.x0..=z.rect.x1 {
                    if let Some(idx) = b.cell_at(xx, zz)
                        && b.cells[idx as usize].walkable()
                    {
                        b.zone_of[idx as usize] = (i + 1) as u8;
                        any = true;
                    }
                }
            }
            if !any {
                return Err(invalid(
                    file,
                    format!("zones[{i}].rect"),
                    "covers no walkable cell of the building",
                ));
            }
        }
        b.zones = f.zones;
        Ok(b)
    }

    /// Serializes back to the committed file format (used by the importer).
    pub fn to_json(&self, source: &str) -> String {
        let mut legend = BTreeMap::new();
        for c in Cell::ALL {
            legend.insert(c.to_char().to_string(), c.describe().to_string());
        }
        let cells = (0..self.height)
            .map(|r| {
                self.cells[r * self.width..(r + 1) * self.width]
                    .iter()
                    .map(|c| c.to_char())
                    .collect()
            })
            .collect();
        let area_rows = (0..self.height)
            .map(|r| {
                let row = &self.area_of[r * self.width..(r + 1) * self.width];
                let mut out = Vec::new();
                let mut i = 0;
                while i < row.len() {
                    let mut j = i;
                    while j < row.len() && row[j] == row[i] {
                        j += 1;
                    }
                    let id = if row[i] == NO_AREA {
                        "-"
                    } else {
                        self.areas[row[i] as usize].id.as_str()
                    };
                    out.push(format!("{id}*{}", j - i));
                    i = j;
                }
                out.join(" ")
            })
            .collect();
        let f = BuildingFile {
            format: BUILDING_FORMAT.to_string(),
            name: self.name.clone(),
            source: source.to_string(),
            origin_x: self.origin_x,
            origin_z: self.origin_z,
            width: self.width,
            height: self.height,
            legend,
            cells,
            areas: self.areas.clone(),
            area_rows,
            connections: self.connections.clone(),
            zones: self.zones.clone(),
        };
        let mut s = serde_json::to_string_pretty(&f).expect("building serializes");
        s.push('\n');
        s
    }

    /// Builds a building from parts (the importer's entry point). Validates by
    /// round-tripping through the file format.
    #[allow(clippy::too_many_arguments)]
    pub fn from_parts(
        name: String,
        origin_x: i32,
        origin_z: i32,
        width: usize,
        height: usize,
        cells: Vec<Cell>,
        area_of: Vec<AreaIdx>,
        areas: Vec<Area>,
        connections: Vec<Connection>,
        zones: Vec<EvacuationZone>,
    ) -> Result<Building, MapError> {
        let b = Building {
            name,
            origin_x,
            origin_z,
            width,
            height,
            zone_of: vec![0; cells.len()],
            cells,
            area_of,
            areas,
            connections,
            zones,
        };
        Building::from_json("<import>", &b.to_json("<import>"))
    }

    #[inline]
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    #[inline]
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// Grid cell index of a Minecraft x/z, if inside the grid.
    #[inline]
    pub fn cell_at(&self, x: i32, z: i32) -> Option<CellIdx> {
        let c = x - self.origin_x;
        let r = z - self.origin_z;
        if c < 0 || r < 0 || c as usize >= self.width || r as usize >= self.height {
            None
        } else {
            Some((r as usize * self.width + c as usize) as CellIdx)
        }
    }

    #[inline]
    pub fn idx(&self, row: usize, col: usize) -> CellIdx {
        (row * self.width + col) as CellIdx
    }

    #[inline]
    pub fn row_col(&self, idx: CellIdx) -> (usize, usize) {
        (idx as usize / self.width, idx as usize % self.width)
    }

    /// The 4-neighbours of a cell inside the grid, in the order north, east,
    /// south, west. The iterator does not borrow the building.
    pub fn neighbours4(&self, c: CellIdx) -> impl Iterator<Item = CellIdx> + use<> {
        let (r, col) = self.row_col(c);
        let (w, h) = (self.width, self.height);
        let cands = [
            (r > 0).then(|| c - w as CellIdx),
            (col + 1 < w).then(|| c + 1),
            (r + 1 < h).then(|| c + w as CellIdx),
            (col > 0).then(|| c - 1),
        ];
        cands.into_iter().flatten()
    }

    /// Minecraft x/z of a cell.
    #[inline]
    pub fn xz(&self, idx: CellIdx) -> (i32, i32) {
        let (r, c) = self.row_col(idx);
        (self.origin_x + c as i32, self.origin_z + r as i32)
    }

    #[inline]
    pub fn cell(&self, idx: CellIdx) -> Cell {
        self.cells[idx as usize]
    }

    pub fn cells(&self) -> &[Cell] {
        &self.cells
    }

    /// The area a cell belongs to ([`NO_AREA`] for walls and unlabelled cells).
    #[inline]
    pub fn area_of(&self, idx: CellIdx) -> AreaIdx {
        self.area_of[idx as usize]
    }

    pub fn area_index(&self, id: &str) -> Option<AreaIdx> {
        self.areas
            .iter()
            .position(|a| a.id == id)
            .map(|i| i as AreaIdx)
    }

    /// The evacuation zone a cell belongs to.
    #[inline]
    pub fn zone_of(&self, idx: CellIdx) -> Option<usize> {
        match self.zone_of[idx as usize] {
            0 => None,
            z => Some(z as usize - 1),
        }
    }

    /// Moves every evacuation zone `z` by `shifts[z]` (rows, columns): its
    /// cells and its scoring rectangle shift together (randomized layouts).
    /// The caller checks that the new cells are walkable and do not overlap.
    pub fn shift_zones(&mut self, shifts: &[(i32, i32)]) -> Result<(), String> {
        if shifts.len() != self.zones.len() {
            return Err(format!(
                "{} shifts for {} zones",
                shifts.len(),
                self.zones.len()
            ));
        }
        let mut moved = vec![0u8; self.zone_of.len()];
        for (k, &mark) in self.zone_of.iter().enumerate() {
            if mark == 0 {
                continue;
            }
            let (rows, cols) = shifts[mark as usize - 1];
            let (r, c) = (
                (k / self.width) as i32 + rows,
                (k % self.width) as i32 + cols,
            );
            if r < 0 || c < 0 || r as usize >= self.height || c as usize >= self.width {
                let id = &self.zones[mark as usize - 1].id;
                return Err(format!("zone {id} would leave the grid"));
            }
            moved[r as usize * self.width + c as usize] = mark;
        }
        self.zone_of = moved;
        for (zone, &(rows, cols)) in self.zones.iter_mut().zip(shifts) {
            zone.rect = Rect {
                x0: zone.rect.x0 + cols,
                x1: zone.rect.x1 + cols,
                z0: zone.rect.z0 + rows,
                z1: zone.rect.z1 + rows,
            };
        }
        Ok(())
    }

    pub fn rooms(&self) -> usize {
        self.areas
            .iter()
            .filter(|a| a.kind == AreaKind::Room)
            .count()
    }
}

/// One victim as placed by a mission.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VictimDef {
    /// Stable id within the mission (`v01`…, in source-file order).
    pub id: String,
    #[serde(rename = "type")]
    pub victim_type: VictimType,
    pub x: i32,
    pub z: i32,
    /// Area id the cell belongs to.
    pub area: String,
}

/// A column of rubble (gravel blocks) on one cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RubbleDef {
    pub x: i32,
    pub z: i32,
    /// Number of gravel blocks, 1..=3.
    pub height: u8,
}

/// A collapse (threat) plate: stepping on it fills `fill` with rubble.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThreatPlateDef {
    pub id: String,
    pub x: i32,
    pub z: i32,
    pub area: String,
    /// The inclusive x/z range that fills with rubble.
    pub fill: Rect,
    /// Height of the rubble the collapse leaves on each filled cell.
    pub fill_height: u8,
}

/// A victim-signal plate at a room entrance (only the transporter triggers it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SignalPlateDef {
    pub x: i32,
    pub z: i32,
    /// The rooms the plate reports on (one, or two for a shared entrance).
    pub rooms: Vec<String>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Timing {
    /// Planning stage length in seconds (nobody moves).
    pub planning_s: u32,
    /// Mission (play) length in seconds after planning.
    pub mission_s: u32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Points {
    pub regular: u32,
    pub critical: u32,
}

/// A scheduled change of the world, timed in mission seconds elapsed after planning.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Perturbation {
    /// Rubble falls on `rubble` cells at `at_s`.
    Rubble { at_s: u32, rubble: Vec<RubbleDef> },
    /// The shared map goes dark from `from_s` to `to_s`.
    Blackout { from_s: u32, to_s: u32 },
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MissionFile {
    pub format: String,
    pub id: String,
    pub name: String,
    pub building: String,
    pub source: String,
    pub timing: Timing,
    pub points: Points,
    /// Players (including one medic) needed within 2 cells to triage a critical victim.
    pub critical_players: u32,
    /// Seconds before a threat plate can fire again.
    pub collapse_rearm_s: u32,
    pub victims: Vec<VictimDef>,
    pub rubble: Vec<RubbleDef>,
    pub threat_plates: Vec<ThreatPlateDef>,
    pub signal_plates: Vec<SignalPlateDef>,
    pub perturbations: Vec<Perturbation>,
}

/// A victim placed on a cell.
#[derive(Clone, Debug, PartialEq)]
pub struct Victim {
    pub id: String,
    pub victim_type: VictimType,
    pub cell: CellIdx,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ThreatPlate {
    pub id: String,
    pub cell: CellIdx,
    pub area: AreaIdx,
    /// Cells that fill with rubble (walkable cells only).
    pub fill: Vec<CellIdx>,
    pub fill_height: u8,
}

#[derive(Clone, Debug, PartialEq)]
pub struct SignalPlate {
    pub cell: CellIdx,
    /// Rooms whose victims the plate reports.
    pub rooms: Vec<AreaIdx>,
}

#[derive(Clone, Debug, PartialEq)]
pub enum MissionEvent {
    Rubble {
        at_s: u32,
        cells: Vec<(CellIdx, u8)>,
    },
    Blackout {
        from_s: u32,
        to_s: u32,
    },
}

/// A mission resolved against its building: everything in grid cells.
#[derive(Clone, Debug, PartialEq)]
pub struct Mission {
    pub id: String,
    pub name: String,
    pub timing: Timing,
    pub points: Points,
    pub critical_players: u32,
    pub collapse_rearm_s: u32,
    pub victims: Vec<Victim>,
    /// Rubble height per cell (0 = none).
    pub rubble: Vec<u8>,
    pub threat_plates: Vec<ThreatPlate>,
    pub signal_plates: Vec<SignalPlate>,
    pub perturbations: Vec<MissionEvent>,
}

impl Mission {
    /// Parses a `usar-mission/1` file and resolves it against `building`.
    pub fn from_json(file: &str, text: &str, building: &Building) -> Result<Mission, MapError> {
        let f: MissionFile = parse_json(file, text)?;
        Mission::resolve(file, &f, building)
    }

    pub fn resolve(file: &str, f: &MissionFile, b: &Building) -> Result<Mission, MapError> {
        if f.format != MISSION_FORMAT {
            return Err(invalid(
                file,
                "format",
                format!("expected `{MISSION_FORMAT}`, found `{}`", f.format),
            ));
        }
        // `not_wall`: the cell may hold furniture (an overlay block replaces it) but not a wall.
        let cell = |field: String, x: i32, z: i32, not_wall: bool| -> Result<CellIdx, MapError> {
            let idx = b.cell_at(x, z).ok_or_else(|| {
                invalid(
                    file,
                    field.clone(),
                    format!("x={x} z={z} is outside the building grid"),
                )
            })?;
            if not_wall && b.cell(idx) == Cell::Wall {
                return Err(invalid(
                    file,
                    field,
                    format!("x={x} z={z} is a {} cell", b.cell(idx).describe()),
                ));
            }
            Ok(idx)
        };
        let area = |field: String, id: &str| -> Result<AreaIdx, MapError> {
            b.area_index(id)
                .ok_or_else(|| invalid(file, field, format!("unknown area `{id}`")))
        };
        if f.timing.mission_s == 0 {
            return Err(invalid(file, "timing.mission_s", "must be positive"));
        }
        let mut victims = Vec::new();
        let mut seen = BTreeMap::new();
        for (i, v) in f.victims.iter().enumerate() {
            let c = cell(format!("victims[{i}]"), v.x, v.z, true)?;
            if let Some(prev) = seen.insert(c, i) {
                return Err(invalid(
                    file,
                    format!("victims[{i}]"),
                    format!("same cell as victims[{prev}]"),
                ));
            }
            area(format!("victims[{i}].area"), &v.area)?;
            victims.push(Victim {
                id: v.id.clone(),
                victim_type: v.victim_type,
                cell: c,
            });
        }
        let mut rubble = vec![0u8; b.len()];
        for (i, r) in f.rubble.iter().enumerate() {
            let c = cell(format!("rubble[{i}]"), r.x, r.z, true)?;
            if !(1..=3).contains(&r.height) {
                return Err(invalid(
                    file,
                    format!("rubble[{i}].height"),
                    "must be 1..=3",
                ));
            }
            rubble[c as usize] = r.height;
        }
        let mut threat_plates = Vec::new();
        for (i, t) in f.threat_plates.iter().enumerate() {
            let c = cell(format!("threat_plates[{i}]"), t.x, t.z, true)?;
            let mut fill = Vec::new();
            for z in t.fill.z0..=t.fill.z1 {
                for x in t.fill.x0..=t.fill.x1 {
                    let fc = cell(format!("threat_plates[{i}].fill"), x, z, false)?;
                    if b.cell(fc).walkable() {
                        fill.push(fc);
                    }
                }
            }
            if fill.is_empty() {
                return Err(invalid(
                    file,
                    format!("threat_plates[{i}].fill"),
                    "covers no walkable cell",
                ));
            }
            if !(1..=3).contains(&t.fill_height) {
                return Err(invalid(
                    file,
                    format!("threat_plates[{i}].fill_height"),
                    "must be 1..=3",
                ));
            }
            threat_plates.push(ThreatPlate {
                id: t.id.clone(),
                cell: c,
                area: area(format!("threat_plates[{i}].area"), &t.area)?,
                fill,
                fill_height: t.fill_height,
            });
        }
        let mut signal_plates = Vec::new();
        for (i, s) in f.signal_plates.iter().enumerate() {
            if s.rooms.is_empty() {
                return Err(invalid(
                    file,
                    format!("signal_plates[{i}].rooms"),
                    "is empty",
                ));
            }
            signal_plates.push(SignalPlate {
                cell: cell(format!("signal_plates[{i}]"), s.x, s.z, true)?,
                rooms: s
                    .rooms
                    .iter()
                    .map(|r| area(format!("signal_plates[{i}].rooms"), r))
                    .collect::<Result<_, _>>()?,
            });
        }
        // The medic plus teammates: one to three players of a team of three.
        if !(1..=3).contains(&f.critical_players) {
            return Err(invalid(
                file,
                "critical_players".to_string(),
                "must be 1, 2 or 3 (the medic and up to two teammates)",
            ));
        }
        let mut perturbations = Vec::new();
        for (i, p) in f.perturbations.iter().enumerate() {
            perturbations.push(match p {
                Perturbation::Rubble { at_s, rubble } => {
                    let mut cells = Vec::new();
                    for (j, r) in rubble.iter().enumerate() {
                        let c = cell(format!("perturbations[{i}].rubble[{j}]"), r.x, r.z, true)?;
                        cells.push((c, r.height.clamp(1, 3)));
                    }
                    MissionEvent::Rubble { at_s: *at_s, cells }
                }
                Perturbation::Blackout { from_s, to_s } => {
                    if to_s < from_s {
                        return Err(invalid(
                            file,
                            format!("perturbations[{i}].to_s"),
                            "ends before it starts",
                        ));
                    }
                    MissionEvent::Blackout {
                        from_s: *from_s,
                        to_s: *to_s,
                    }
                }
            });
        }
        Ok(Mission {
            id: f.id.clone(),
            name: f.name.clone(),
            timing: f.timing.clone(),
            points: f.points.clone(),
            critical_players: f.critical_players,
            collapse_rearm_s: f.collapse_rearm_s,
            victims,
            rubble,
            threat_plates,
            signal_plates,
            perturbations,
        })
    }

    pub fn victim_counts(&self) -> [usize; 3] {
        let mut n = [0; 3];
        for v in &self.victims {
            n[v.victim_type.index()] += 1;
        }
        n
    }

    pub fn rubble_blocks(&self) -> u32 {
        self.rubble.iter().map(|&h| h as u32).sum()
    }

    /// Highest possible team score (every victim evacuated to its zone).
    pub fn max_score(&self) -> u32 {
        self.victims
            .iter()
            .map(|v| {
                if v.victim_type.is_critical() {
                    self.points.critical
                } else {
                    self.points.regular
                }
            })
            .sum()
    }
}

impl Building {
    /// The part of the building inside `rect` (Minecraft x/z, inclusive), with
    /// `extra_zones` added. Cells outside the building become walls.
    pub fn crop(
        &self,
        rect: Rect,
        extra_zones: &[EvacuationZone],
        openings: &[(i32, i32)],
    ) -> Result<Building, MapError> {
        let width = (rect.x1 - rect.x0 + 1).max(0) as usize;
        let height = (rect.z1 - rect.z0 + 1).max(0) as usize;
        let mut cells = Vec::with_capacity(width * height);
        let mut area_of = Vec::with_capacity(width * height);
        for z in rect.z0..=rect.z1 {
            for x in rect.x0..=rect.x1 {
                match self.cell_at(x, z) {
                    Some(i) => {
                        cells.push(self.cells[i as usize]);
                        area_of.push(self.area_of[i as usize]);
                    }
                    None => {
                        cells.push(Cell::Wall);
                        area_of.push(NO_AREA);
                    }
                }
            }
        }
        for &(x, z) in openings {
            if rect.contains(x, z) {
                let i = (z - rect.z0) as usize * width + (x - rect.x0) as usize;
                cells[i] = Cell::Door;
            }
        }
        let overlaps =
            |r: &Rect| r.x0 <= rect.x1 && r.x1 >= rect.x0 && r.z0 <= rect.z1 && r.z1 >= rect.z0;
        let clip = |r: &Rect| Rect {
            x0: r.x0.max(rect.x0),
            z0: r.z0.max(rect.z0),
            x1: r.x1.min(rect.x1),
            z1: r.z1.min(rect.z1),
        };
        let mut zones: Vec<EvacuationZone> = self
            .zones
            .iter()
            .filter(|z| overlaps(&z.rect))
            .map(|z| EvacuationZone {
                rect: clip(&z.rect),
                ..z.clone()
            })
            .collect();
        zones.extend(extra_zones.iter().cloned());
        let connections = self
            .connections
            .iter()
            .filter(|c| {
                overlaps(&Rect {
                    x0: c.x0,
                    z0: c.z0,
                    x1: c.x1,
                    z1: c.z1,
                })
            })
            .cloned()
            .collect();
        let b = Building {
            name: self.name.clone(),
            origin_x: rect.x0,
            origin_z: rect.z0,
            width,
            height,
            zone_of: vec![0; cells.len()],
            cells,
            area_of,
            areas: self.areas.clone(),
            connections,
            zones,
        };
        Building::from_json("<region>", &b.to_json("<region>"))
    }
}

impl Mission {
    /// Moves this mission (resolved against `from`) onto `to`, a crop of `from`;
    /// everything outside `to` is dropped.
    pub fn crop(&self, from: &Building, to: &Building) -> Mission {
        let map = |c: CellIdx| {
            let (x, z) = from.xz(c);
            to.cell_at(x, z)
        };
        let mut rubble = vec![0u8; to.len()];
        for (i, &h) in self.rubble.iter().enumerate() {
            if h > 0
                && let Some(j) = map(i as CellIdx)
            {
                rubble[j as usize] = h;
            }
        }
        Mission {
            id: self.id.clone(),
            name: self.name.clone(),
            timing: self.timing.clone(),
            points: self.points.clone(),
            critical_players: self.critical_players,
            collapse_rearm_s: self.collapse_rearm_s,
            victims: self
                .victims
                .iter()
                .filter_map(|v| {
                    Some(Victim {
                        cell: map(v.cell)?,
                        ..v.clone()
                    })
                })
                .collect(),
            rubble,
            threat_plates: self
                .threat_plates
                .iter()
                .filter_map(|t| {
                    let fill: Vec<CellIdx> = t.fill.iter().filter_map(|&c| map(c)).collect();
                    (!fill.is_empty()).then_some(())?;
                    Some(ThreatPlate {
                        cell: map(t.cell)?,
                        fill,
                        ..t.clone()
                    })
                })
                .collect(),
            signal_plates: self
                .signal_plates
                .iter()
                .filter_map(|s| {
                    Some(SignalPlate {
                        cell: map(s.cell)?,
                        rooms: s.rooms.clone(),
                    })
                })
                .collect(),
            perturbations: self
                .perturbations
                .iter()
                .map(|p| match p {
                    MissionEvent::Rubble { at_s, cells } => MissionEvent::Rubble {
                        at_s: *at_s,
                        cells: cells
                            .iter()
                            .filter_map(|&(c, h)| Some((map(c)?, h)))
                            .collect(),
                    },
                    other => other.clone(),
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::catalog::Catalog;

    /// A mission asking for more players at a critical victim than a team
    /// has (or for none) is refused, naming the file and the field.
    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn critical_players_outside_one_to_three_are_refused() {
        let text = include_str!("../../maps/missions/saturn-a.json");
        let scenario = Catalog::shared().scenario("saturn-a", "full").unwrap();
        let building = &scenario.building;
        assert!(text.contains("\"critical_players\": 2"));
        for n in [0, 4] {
            let bad = text.replace(
                "\"critical_players\": 2",
                &format!("\"critical_players\": {n}"),
            );
            match Mission::from_json("saturn-a.json", &bad, building) {
                Err(MapError::Invalid { file, field, .. }) => {
                    assert_eq!(
                        (file.as_str(), field.as_str()),
                        ("saturn-a.json", "critical_players")
                    );
                }
                other => panic!("critical_players {n}: {other:?}"),
            }
        }
        assert!(Mission::from_json("saturn-a.json", text, building).is_ok());
    }
}
