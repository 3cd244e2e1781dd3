//! Small maps drawn as text, for tests, examples and quick experiments.
//!
//! | char | meaning |
//! |---|---|
//! | `#` `.` `D` `F` `f` `g` | wall, floor, door, tall furniture, low furniture, glass |
//! | `A` `B` `C` | a victim of that type on floor |
//! | `1` `2` `3` | rubble of that height on floor |
//! | `a` `b` `c` | evacuation zone for victims of type A, B, C |
//! | `T` | a threat plate; it fills every `x` cell with rubble of height 2 |
//! | `x` | floor that a collapse fills |
//! | `S` | a signal plate reporting on the whole map |
//!
//! The whole map is one room (`room`), so every cell has an area.

use crate::catalog::Scenario;
use crate::map::{
    Area, AreaKind, Building, Cell, EvacuationZone, MapError, Mission, Points, Rect, Side,
    SignalPlate, ThreatPlate, Timing, Victim, VictimType,
};
use crate::region::Region;

/// Builds a scenario from rows of text (all rows the same length).
pub fn scenario(rows: &[&str]) -> Result<Scenario, MapError> {
    let height = rows.len();
    let width = rows.first().map_or(0, |r| r.chars().count());
    let bad = |msg: String| MapError::Invalid {
        file: "<ascii>".to_string(),
        field: "rows".to_string(),
        message: msg,
    };
    let mut cells = Vec::new();
    let mut victims = Vec::new();
    let mut rubble = Vec::new();
    let mut zones = Vec::new();
    let mut threat = None;
    let mut fill = Vec::new();
    let mut signals = Vec::new();
    for (r, row) in rows.iter().enumerate() {
        if row.chars().count() != width {
            return Err(bad(format!("row {r} has a different length")));
        }
        for (c, ch) in row.chars().enumerate() {
            let idx = (r * width + c) as u32;
            let (x, z) = (c as i32, r as i32);
            let cell = match ch {
                '#' | '.' | 'D' | 'F' | 'f' | 'g' => Cell::from_char(ch).expect("legend char"),
                _ => Cell::Floor,
            };
            cells.push(cell);
            rubble.push(0);
            match ch {
                'A' | 'B' | 'C' => victims.push(Victim {
                    id: format!("v{:02}", victims.len() + 1),
                    victim_type: match ch {
                        'A' => VictimType::A,
                        'B' => VictimType::B,
                        _ => VictimType::C,
                    },
                    cell: idx,
                }),
                '1' | '2' | '3' => *rubble.last_mut().expect("pushed") = ch as u8 - b'0',
                'a' | 'b' | 'c' => zones.push(EvacuationZone {
                    id: format!("zone-{ch}-{}", zones.len()),
                    victim_type: match ch {
                        'a' => VictimType::A,
                        'b' => VictimType::B,
                        _ => VictimType::C,
                    },
                    side: Side::North,
                    rect: Rect {
                        x0: x,
                        z0: z,
                        x1: x,
                        z1: z,
                    },
                }),
                'T' => threat = Some(idx),
                'x' => fill.push(idx),
                'S' => signals.push(idx),
                '#' | '.' | 'D' | 'F' | 'f' | 'g' => {}
                other => {
                    return Err(bad(format!(
                        "unknown character `{other}` at row {r} column {c}"
                    )));
                }
            }
        }
    }
    let n = cells.len();
    let building = Building::from_parts(
        "ascii".to_string(),
        0,
        0,
        width,
        height,
        cells,
        vec![0; n],
        vec![Area {
            id: "room".to_string(),
            name: "Room".to_string(),
            kind: AreaKind::Room,
        }],
        Vec::new(),
        zones,
    )?;
    let mission = Mission {
        id: "ascii".to_string(),
        name: "ascii".to_string(),
        timing: Timing {
            planning_s: 0,
            mission_s: 900,
        },
        points: Points {
            regular: 10,
            critical: 50,
        },
        critical_players: 2,
        collapse_rearm_s: 40,
        victims,
        rubble,
        threat_plates: threat
            .map(|cell| ThreatPlate {
                id: "t1".to_string(),
                cell,
                area: 0,
                fill,
                fill_height: 2,
            })
            .into_iter()
            .collect(),
        signal_plates: signals
            .into_iter()
            .map(|cell| SignalPlate {
                cell,
                rooms: vec![0],
            })
            .collect(),
        perturbations: Vec::new(),
    };
    Ok(Scenario {
        region: Region {
            id: "ascii".to_string(),
            name: "ascii".to_string(),
            rect: Rect {
                x0: 0,
                z0: 0,
                x1: width as i32 - 1,
                z1: height as i32 - 1,
            },
            extra_zones: Vec::new(),
            openings: Vec::new(),
        },
        building,
        mission,
    })
}
