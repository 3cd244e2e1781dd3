//! The committed maps load and are consistent, and malformed map files give
//! errors that name the file and the field.

use serde_json::Value;
use std::collections::{BTreeSet, VecDeque};
use usar_core::catalog::{Catalog, MISSION_IDS};
use usar_core::map::{Building, Cell, CellIdx, MapError, Mission, NO_AREA, VictimType};

const BUILDING: &str = include_str!("../../../maps/saturn/building.json");
const SATURN_A: &str = include_str!("../../../maps/missions/saturn-a.json");
const BUILDING_FILE: &str = "maps/saturn/building.json";
const MISSION_FILE: &str = "maps/missions/saturn-a.json";

/// `text` with one edit applied to its JSON.
fn edited(text: &str, edit: impl FnOnce(&mut Value)) -> String {
    let mut v: Value = serde_json::from_str(text).unwrap();
    edit(&mut v);
    serde_json::to_string_pretty(&v).unwrap()
}

fn building() -> Building {
    Building::from_json(BUILDING_FILE, BUILDING).unwrap()
}

fn building_error(edit: impl FnOnce(&mut Value)) -> MapError {
    Building::from_json(BUILDING_FILE, &edited(BUILDING, edit)).unwrap_err()
}

fn mission_error(edit: impl FnOnce(&mut Value)) -> MapError {
    Mission::from_json(MISSION_FILE, &edited(SATURN_A, edit), &building()).unwrap_err()
}

/// The error is `Invalid` for `field`, and its message names the file, the
/// field and `detail`.
fn assert_invalid(e: &MapError, file: &str, field: &str, detail: &str) {
    let msg = e.to_string();
    assert!(
        matches!(e, MapError::Invalid { field: f, file: fl, .. } if f == field && fl == file),
        "{msg}"
    );
    assert!(
        msg.starts_with(&format!("{file}: field `{field}`: ")),
        "{msg}"
    );
    assert!(msg.contains(detail), "{msg}");
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn building_with_a_bad_cell_character() {
    let e = building_error(|v| {
        let row = v["cells"][3].as_str().unwrap().to_string();
        v["cells"][3] = Value::from(format!("X{}", &row[1..]));
    });
    assert_invalid(
        &e,
        BUILDING_FILE,
        "cells[3]",
        "unknown cell character `X` at column 0",
    );
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn building_with_a_short_row() {
    let e = building_error(|v| {
        let row = v["cells"][5].as_str().unwrap().to_string();
        v["cells"][5] = Value::from(&row[1..]);
    });
    assert_invalid(
        &e,
        BUILDING_FILE,
        "cells[5]",
        "138 cells, expected width 139",
    );
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn building_with_an_unknown_area_in_area_rows() {
    let e = building_error(|v| {
        let row = v["area_rows"][10].as_str().unwrap();
        assert!(row.contains(" A4*17 "), "{row}");
        v["area_rows"][10] = Value::from(row.replace(" A4*17 ", " ZZ*17 "));
    });
    assert_invalid(&e, BUILDING_FILE, "area_rows[10]", "unknown area `ZZ`");
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn building_with_an_unknown_field() {
    let e = building_error(|v| {
        v["colour"] = Value::from("red");
    });
    let msg = e.to_string();
    assert!(matches!(e, MapError::Parse { .. }), "{msg}");
    assert!(msg.starts_with(BUILDING_FILE), "{msg}");
    assert!(msg.contains("unknown field `colour`"), "{msg}");
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn building_with_a_misspelt_nested_field_names_its_path() {
    let e = building_error(|v| {
        let zone = v["zones"][2].as_object_mut().unwrap();
        let t = zone.remove("victim_type").unwrap();
        zone.insert("victim".to_string(), t);
    });
    let msg = e.to_string();
    assert!(
        msg.starts_with(&format!("{BUILDING_FILE}: zones[2]")),
        "{msg}"
    );
    assert!(msg.contains("victim"), "{msg}");
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn mission_with_a_victim_outside_the_grid() {
    let e = mission_error(|v| {
        v["victims"][0]["x"] = Value::from(0);
    });
    assert_invalid(&e, MISSION_FILE, "victims[0]", "outside the building grid");
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn mission_with_a_victim_on_a_wall() {
    let b = building();
    let wall = (0..b.len() as CellIdx)
        .find(|&i| b.cell(i) == Cell::Wall)
        .unwrap();
    let (x, z) = b.xz(wall);
    let e = mission_error(|v| {
        v["victims"][2]["x"] = Value::from(x);
        v["victims"][2]["z"] = Value::from(z);
    });
    assert_invalid(&e, MISSION_FILE, "victims[2]", "is a wall cell");
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn mission_with_a_bad_rubble_height() {
    let e = mission_error(|v| {
        v["rubble"][7]["height"] = Value::from(4);
    });
    assert_invalid(&e, MISSION_FILE, "rubble[7].height", "must be 1..=3");
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn mission_with_an_unknown_format() {
    let e = mission_error(|v| {
        v["format"] = Value::from("usar-mission/2");
    });
    assert_invalid(&e, MISSION_FILE, "format", "expected `usar-mission/1`");
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn mission_with_an_unknown_victim_type() {
    let e = mission_error(|v| {
        v["victims"][4]["type"] = Value::from("D");
    });
    let msg = e.to_string();
    assert!(matches!(e, MapError::Parse { .. }), "{msg}");
    assert!(
        msg.starts_with(&format!("{MISSION_FILE}: victims[4].type: ")),
        "{msg}"
    );
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn builtin_catalog_loads() {
    let c = Catalog::builtin();
    let ids: Vec<&str> = c.missions.iter().map(|m| m.id.as_str()).collect();
    assert_eq!(ids, MISSION_IDS);
    let regions: Vec<&str> = c.regions.iter().map(|r| r.id.as_str()).collect();
    assert_eq!(regions, ["full", "top-left", "left", "middle", "right"]);
    assert_eq!((c.building.width, c.building.height), (139, 76));
    assert_eq!(c.building.zones.len(), 6);
    let err = c.mission("saturn-z").unwrap_err().to_string();
    assert!(
        err.contains("saturn-z") && err.contains("saturn-a, saturn-b"),
        "{err}"
    );
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn victims_lie_on_labelled_non_wall_cells() {
    let c = Catalog::builtin();
    let b = &c.building;
    for m in &c.missions {
        assert!(!m.victims.is_empty(), "{}", m.id);
        for v in &m.victims {
            let (x, z) = b.xz(v.cell);
            assert_ne!(b.cell(v.cell), Cell::Wall, "{} {} at {x},{z}", m.id, v.id);
            assert_ne!(b.area_of(v.cell), NO_AREA, "{} {} at {x},{z}", m.id, v.id);
        }
    }
}

/// Cells reachable on foot from `from` (rubble ignored: it can be cleared).
fn reachable(b: &Building, from: CellIdx) -> Vec<bool> {
    let mut seen = vec![false; b.len()];
    let mut queue = VecDeque::from([from]);
    seen[from as usize] = true;
    while let Some(i) = queue.pop_front() {
        let (r, c) = b.row_col(i);
        let steps = [
            (r.wrapping_sub(1), c),
            (r + 1, c),
            (r, c.wrapping_sub(1)),
            (r, c + 1),
        ];
        for (nr, nc) in steps {
            if nr < b.height && nc < b.width {
                let j = b.idx(nr, nc);
                if !seen[j as usize] && b.cell(j).walkable() {
                    seen[j as usize] = true;
                    queue.push_back(j);
                }
            }
        }
    }
    seen
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn top_left_region_matches_the_thesis() {
    let s = Catalog::builtin().scenario("saturn-a", "top-left").unwrap();
    assert_eq!((s.building.height, s.building.width), (17, 28));
    assert_eq!(s.mission.victims.len(), 4);
    assert_eq!(s.mission.max_score(), 120);
    let types: BTreeSet<VictimType> = s.building.zones.iter().map(|z| z.victim_type).collect();
    assert_eq!(types, VictimType::ALL.into_iter().collect());
    // Every victim can be carried to a zone of its type (B8's only way out is
    // the region's opening).
    for v in &s.mission.victims {
        let seen = reachable(&s.building, v.cell);
        let ok = (0..s.building.len() as CellIdx).any(|i| {
            seen[i as usize]
                && s.building
                    .zone_of(i)
                    .is_some_and(|z| s.building.zones[z].victim_type == v.victim_type)
        });
        assert!(
            ok,
            "{} ({}) cannot reach a zone of its type",
            v.id, v.victim_type
        );
    }
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn left_middle_right_partition_saturn_a() {
    let c = Catalog::builtin();
    let full = c.mission("saturn-a").unwrap();
    let mut ids = Vec::new();
    let (mut rubble, mut width) = (0, 0);
    for region in ["left", "middle", "right"] {
        let s = c.scenario("saturn-a", region).unwrap();
        assert_eq!(s.building.height, c.building.height, "{region}");
        ids.extend(s.mission.victims.iter().map(|v| v.id.clone()));
        rubble += s.mission.rubble_blocks();
        width += s.building.width;
    }
    assert_eq!(width, c.building.width);
    assert_eq!(ids.len(), 35);
    let unique: BTreeSet<&String> = ids.iter().collect();
    assert_eq!(unique.len(), 35, "a victim is in two regions");
    let all: BTreeSet<&String> = full.victims.iter().map(|v| &v.id).collect();
    assert_eq!(unique, all);
    assert_eq!(rubble, full.rubble_blocks());
}

/// The promise of `crate/src/region.rs`: every victim inside a region can still
/// be scored there. Ignored until `maps/regions.json` gives the thirds the
/// zones and openings they need: today the left third has no C zone, the
/// middle no A or B zone, the right no C zone, and the cuts at x −2180|−2179
/// and −2133|−2132 seal parts of rooms C1–C8 and I1A–I4A.
#[test]
fn every_region_victim_can_reach_a_zone_of_its_type() {
    let c = Catalog::builtin();
    let mut stranded = Vec::new();
    for m in MISSION_IDS {
        for r in &c.regions {
            let s = c.scenario(m, &r.id).unwrap();
            let b = &s.building;
            for v in &s.mission.victims {
                let seen = reachable(b, v.cell);
                let ok = (0..b.len() as CellIdx).any(|i| {
                    seen[i as usize]
                        && b.zone_of(i)
                            .is_some_and(|z| b.zones[z].victim_type == v.victim_type)
                });
                if !ok {
                    stranded.push(format!("{m}/{}: {} ({})", r.id, v.id, v.victim_type));
                }
            }
        }
    }
    assert!(
        stranded.is_empty(),
        "{} stranded: {stranded:#?}",
        stranded.len()
    );
}
