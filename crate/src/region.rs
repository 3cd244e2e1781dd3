//! Named sub-regions of the building (`maps/regions.json`).
//!
//! A region is a rectangle of the building plus, where the rectangle holds no
//! evacuation zone of some type, zones of its own so that every victim inside
//! can still be scored, and openings where the cut would seal a room. The
//! thesis's top-left region (17 rows x 28 columns, four victims, M1 at most 120)
//! needs both: its cut has no evacuation zone, and it leaves room B8 without
//! its door (which is on row 18). The left, middle and right thirds add the
//! zone types their cut lacks.

use crate::map::{EvacuationZone, MapError, Rect, parse_json};
use serde::{Deserialize, Serialize};

pub const REGIONS_FORMAT: &str = "usar-regions/1";

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    pub id: String,
    pub name: String,
    /// Inclusive Minecraft x/z rectangle.
    pub rect: Rect,
    #[serde(default)]
    pub extra_zones: Vec<EvacuationZone>,
    /// Wall cells the region turns into doors, where the cut would otherwise seal a room.
    #[serde(default)]
    pub openings: Vec<XZ>,
}

/// A Minecraft x/z position.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct XZ {
    pub x: i32,
    pub z: i32,
}

impl Region {
    pub fn rows(&self) -> usize {
        (self.rect.z1 - self.rect.z0 + 1) as usize
    }

    pub fn cols(&self) -> usize {
        (self.rect.x1 - self.rect.x0 + 1) as usize
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RegionsFile {
    format: String,
    regions: Vec<Region>,
}

pub fn parse_regions(file: &str, text: &str) -> Result<Vec<Region>, MapError> {
    let f: RegionsFile = parse_json(file, text)?;
    if f.format != REGIONS_FORMAT {
        return Err(MapError::Invalid {
            file: file.to_string(),
            field: "format".to_string(),
            message: format!("expected `{REGIONS_FORMAT}`, found `{}`", f.format),
        });
    }
    for (i, r) in f.regions.iter().enumerate() {
        if r.rect.x1 < r.rect.x0 || r.rect.z1 < r.rect.z0 {
            return Err(MapError::Invalid {
                file: file.to_string(),
                field: format!("regions[{i}].rect"),
                message: "is empty (x1 < x0 or z1 < z0)".to_string(),
            });
        }
    }
    Ok(f.regions)
}
