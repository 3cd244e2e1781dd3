//! The maps shipped with the project, compiled into the library.
//!
//! Embedding (rather than reading files) keeps the core free of I/O and makes
//! the browser build self-contained. Tools that load maps from elsewhere use
//! [`Catalog::from_texts`] with the file contents.

use crate::map::{Building, MapError, MapStats, Mission};
use crate::region::{Region, parse_regions};

/// Mission ids in the order they are listed everywhere.
pub const MISSION_IDS: [&str; 5] = ["saturn-a", "saturn-b", "saturn-c", "saturn-d", "training"];

const BUILDING: &str = include_str!("../../maps/saturn/building.json");
const REGIONS: &str = include_str!("../../maps/regions.json");
const MISSIONS: [(&str, &str); 5] = [
    (
        "saturn-a",
        include_str!("../../maps/missions/saturn-a.json"),
    ),
    (
        "saturn-b",
        include_str!("../../maps/missions/saturn-b.json"),
    ),
    (
        "saturn-c",
        include_str!("../../maps/missions/saturn-c.json"),
    ),
    (
        "saturn-d",
        include_str!("../../maps/missions/saturn-d.json"),
    ),
    (
        "training",
        include_str!("../../maps/missions/training.json"),
    ),
];

/// The building, its missions and regions.
#[derive(Clone, Debug)]
pub struct Catalog {
    pub building: Building,
    pub missions: Vec<Mission>,
    pub regions: Vec<Region>,
}

/// A mission on a region: the map a simulator runs on.
#[derive(Clone, Debug)]
pub struct Scenario {
    pub region: Region,
    pub building: Building,
    pub mission: Mission,
}

/// What every participant may know of a scenario: the building plan of its
/// region and the mission's name, but not where the mission's victims and
/// rubble are. Pages draw from this, never from a [`Scenario`].
#[derive(Clone, Debug)]
pub struct Plan {
    pub mission_name: String,
    pub building: Building,
}

impl Scenario {
    /// The public part of the scenario.
    pub fn into_plan(self) -> Plan {
        Plan {
            mission_name: self.mission.name,
            building: self.building,
        }
    }
}

impl Catalog {
    /// The maps committed in `maps/` (a copy of [`Catalog::shared`]).
    pub fn builtin() -> Catalog {
        Catalog::shared().clone()
    }

    /// The maps committed in `maps/`, parsed once per process.
    pub fn shared() -> &'static Catalog {
        static CATALOG: std::sync::OnceLock<Catalog> = std::sync::OnceLock::new();
        CATALOG.get_or_init(Catalog::parse_builtin)
    }

    fn parse_builtin() -> Catalog {
        Catalog::from_texts(
            ("maps/saturn/building.json", BUILDING),
            MISSIONS
                .iter()
                .map(|(id, text)| (format!("maps/missions/{id}.json"), *text)),
            ("maps/regions.json", REGIONS),
        )
        .expect("the committed maps are valid (checked by tests)")
    }

    /// Loads a catalog from file contents; each pair is (file name for errors, text).
    pub fn from_texts<'a>(
        building: (&str, &str),
        missions: impl IntoIterator<Item = (String, &'a str)>,
        regions: (&str, &str),
    ) -> Result<Catalog, MapError> {
        let b = Building::from_json(building.0, building.1)?;
        let missions = missions
            .into_iter()
            .map(|(file, text)| Mission::from_json(&file, text, &b))
            .collect::<Result<Vec<_>, _>>()?;
        let regions = parse_regions(regions.0, regions.1)?;
        Ok(Catalog {
            building: b,
            missions,
            regions,
        })
    }

    pub fn mission(&self, id: &str) -> Result<&Mission, MapError> {
        self.missions
            .iter()
            .find(|m| m.id == id)
            .ok_or_else(|| MapError::Unknown {
                what: "mission",
                name: id.to_string(),
                known: self
                    .missions
                    .iter()
                    .map(|m| m.id.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    pub fn region(&self, id: &str) -> Result<&Region, MapError> {
        self.regions
            .iter()
            .find(|r| r.id == id)
            .ok_or_else(|| MapError::Unknown {
                what: "region",
                name: id.to_string(),
                known: self
                    .regions
                    .iter()
                    .map(|r| r.id.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// The statistics of every mission on the whole building, in catalog
    /// order ([`MISSION_IDS`] for the built-in maps).
    pub fn map_stats(&self) -> Vec<MapStats> {
        self.missions
            .iter()
            .map(|m| MapStats::of(&self.building, m))
            .collect()
    }

    /// `mission` cropped to `region`.
    pub fn scenario(&self, mission: &str, region: &str) -> Result<Scenario, MapError> {
        let m = self.mission(mission)?;
        let r = self.region(region)?;
        let openings: Vec<(i32, i32)> = r.openings.iter().map(|p| (p.x, p.z)).collect();
        let building = self.building.crop(r.rect, &r.extra_zones, &openings)?;
        let mission = m.crop(&self.building, &building);
        Ok(Scenario {
            region: r.clone(),
            building,
            mission,
        })
    }

    /// The public part of [`Catalog::scenario`].
    pub fn plan(&self, mission: &str, region: &str) -> Result<Plan, MapError> {
        self.scenario(mission, region).map(Scenario::into_plan)
    }
}
