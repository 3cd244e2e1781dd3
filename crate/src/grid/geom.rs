//! Headings and grid steps.

use serde::{Deserialize, Serialize};

/// One of the four headings of an agent on the grid. Rows grow southwards
/// (Minecraft +z), columns eastwards (Minecraft +x).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[repr(u8)]
pub enum Dir {
    North = 0,
    East = 1,
    South = 2,
    West = 3,
}

impl Dir {
    pub const ALL: [Dir; 4] = [Dir::North, Dir::East, Dir::South, Dir::West];

    /// (d_row, d_col) of one step forward.
    #[inline]
    pub fn delta(self) -> (i32, i32) {
        match self {
            Dir::North => (-1, 0),
            Dir::East => (0, 1),
            Dir::South => (1, 0),
            Dir::West => (0, -1),
        }
    }

    #[inline]
    pub fn left(self) -> Dir {
        Dir::ALL[(self as usize + 3) % 4]
    }

    #[inline]
    pub fn right(self) -> Dir {
        Dir::ALL[(self as usize + 1) % 4]
    }

    #[inline]
    pub fn from_index(i: u8) -> Option<Dir> {
        Dir::ALL.get(i as usize).copied()
    }

    /// Minecraft yaw in degrees (0 = south, 90 = west, 180 = north, 270 = east).
    pub fn yaw(self) -> f32 {
        match self {
            Dir::South => 0.0,
            Dir::West => 90.0,
            Dir::North => 180.0,
            Dir::East => 270.0,
        }
    }
}
