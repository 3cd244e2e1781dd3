//! The three roles of a team, one enum for every part of the project: both
//! simulators, the agents, the session log, the browser, the network and the
//! Python package all number and name roles through this type.
//!
//! The numbering (medic 0, engineer 1, transporter 2) is part of the log and
//! observation formats: `Role as u8` is the value written into the grid's
//! teammate channel and the index of the role's one-hot slot in the graph
//! simulator's features. Changing it changes recorded data.

use serde::{Deserialize, Serialize};
use std::fmt;

/// A team role.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[repr(u8)]
pub enum Role {
    Medic = 0,
    Engineer = 1,
    Transporter = 2,
}

impl Role {
    /// Every role, in index order.
    pub const ALL: [Role; 3] = [Role::Medic, Role::Engineer, Role::Transporter];

    /// The role's index (its `u8` value) for arrays indexed by role.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The role with index `i`, if there is one.
    pub fn from_index(i: usize) -> Option<Role> {
        Role::ALL.get(i).copied()
    }

    /// The lower-case name used in configs, URLs, logs and the UI.
    pub fn name(self) -> &'static str {
        match self {
            Role::Medic => "medic",
            Role::Engineer => "engineer",
            Role::Transporter => "transporter",
        }
    }

    /// The role named `name` (as [`Role::name`] spells it).
    pub fn from_name(name: &str) -> Option<Role> {
        Role::ALL.into_iter().find(|r| r.name() == name)
    }

    /// Speed in m/s (cells/s) when not carrying and when carrying a victim.
    pub fn speeds(self) -> (f64, f64) {
        match self {
            Role::Medic => (4.317, 2.374),
            Role::Engineer => (3.669, 2.374),
            Role::Transporter => (5.180, 5.180),
        }
    }

    /// The ASIST testbed's name for the role.
    pub fn testbed_name(self) -> &'static str {
        match self {
            Role::Medic => "Medical_Specialist",
            Role::Engineer => "Engineering_Specialist",
            Role::Transporter => "Transport_Specialist",
        }
    }

    /// Marker colour of the role in Study 3.
    pub fn colour(self) -> &'static str {
        match self {
            Role::Medic => "red",
            Role::Engineer => "blue",
            Role::Transporter => "green",
        }
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_indices_round_trip() {
        for (i, r) in Role::ALL.into_iter().enumerate() {
            assert_eq!(r.index(), i);
            assert_eq!(Role::from_index(i), Some(r));
            assert_eq!(Role::from_name(r.name()), Some(r));
            assert_eq!(
                serde_json::to_string(&r).unwrap(),
                format!("\"{}\"", r.name())
            );
        }
        assert_eq!(Role::from_index(3), None);
        assert_eq!(Role::from_name("Medic"), None);
    }
}
