//! Counts that describe a mission on its building: what `usar maps stats`
//! prints, the README's map table, and what other front ends show about a map.

use super::{Building, Mission};
use serde::{Deserialize, Serialize};

/// The statistics of one mission on a building (the whole Saturn building or
/// a region cropped from it). Serialized, the keys come in field order.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapStats {
    /// Mission id (`saturn-a`, …).
    pub mission: String,
    /// Building size in 1 m cells.
    pub width: usize,
    pub height: usize,
    /// Areas of kind room in the building's area list ([`Building::rooms`]:
    /// hallways, bathrooms and treatment areas are not counted). A cropped
    /// building keeps the whole list, so a region reports the building's count.
    pub rooms: usize,
    pub victims: VictimCounts,
    /// Rubble blocks: the sum of the rubble heights over all cells.
    pub rubble_blocks: u32,
    pub threat_plates: usize,
    pub signal_plates: usize,
    pub evacuation_zones: usize,
}

/// Victims per type.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VictimCounts {
    #[serde(rename = "A")]
    pub a: usize,
    #[serde(rename = "B")]
    pub b: usize,
    #[serde(rename = "C")]
    pub c: usize,
}

impl VictimCounts {
    pub fn total(&self) -> usize {
        self.a + self.b + self.c
    }
}

impl MapStats {
    /// The statistics of `mission` placed in `building` (the building it was
    /// resolved or cropped against).
    pub fn of(building: &Building, mission: &Mission) -> MapStats {
        let [a, b, c] = mission.victim_counts();
        MapStats {
            mission: mission.id.clone(),
            width: building.width,
            height: building.height,
            rooms: building.rooms(),
            victims: VictimCounts { a, b, c },
            rubble_blocks: mission.rubble_blocks(),
            threat_plates: mission.threat_plates.len(),
            signal_plates: mission.signal_plates.len(),
            evacuation_zones: building.zones.len(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::catalog::{Catalog, MISSION_IDS};

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn saturn_a_counts_and_json_key_order() {
        let c = Catalog::shared();
        let s = MapStats::of(&c.building, c.mission("saturn-a").unwrap());
        assert_eq!(
            s,
            MapStats {
                mission: "saturn-a".to_string(),
                width: 139,
                height: 76,
                rooms: 64,
                victims: VictimCounts {
                    a: 10,
                    b: 10,
                    c: 15
                },
                rubble_blocks: 951,
                threat_plates: 8,
                signal_plates: 67,
                evacuation_zones: 6,
            }
        );
        let json = serde_json::to_string(&s).unwrap();
        assert_eq!(
            json,
            r#"{"mission":"saturn-a","width":139,"height":76,"rooms":64,"victims":{"A":10,"B":10,"C":15},"rubble_blocks":951,"threat_plates":8,"signal_plates":67,"evacuation_zones":6}"#
        );
        assert_eq!(serde_json::from_str::<MapStats>(&json).unwrap(), s);
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn catalog_lists_every_mission_in_order() {
        let stats = Catalog::shared().map_stats();
        let ids: Vec<&str> = stats.iter().map(|s| s.mission.as_str()).collect();
        assert_eq!(ids, MISSION_IDS);
        let training = &stats[4];
        assert_eq!(training.victims.total(), 11);
        assert_eq!(training.rubble_blocks, 170);
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn a_cropped_region_counts_only_what_it_holds() {
        let c = Catalog::shared();
        let full = MapStats::of(&c.building, c.mission("saturn-a").unwrap());
        let s = c.scenario("saturn-a", "top-left").unwrap();
        let part = MapStats::of(&s.building, &s.mission);
        assert_eq!((part.width, part.height), (28, 17));
        assert_eq!(part.victims.total(), s.mission.victims.len());
        assert!(part.victims.total() < full.victims.total());
        assert!(part.rubble_blocks < full.rubble_blocks);
    }
}
