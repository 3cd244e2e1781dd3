//! The parameters a page starts from: a checked [`Config`](super::Config)
//! resolved (`Config::resolve`), whether it came from the API or from the
//! page's URL (`index.html` turns the query into a config).

use usar_core::advisor::AdvisorMode;
use usar_core::protocol::TeamOptions;
use usar_core::role::Role;
use usar_core::trial::Seat;

/// A page's parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    pub mode: String,
    pub mission: String,
    /// The role of solo mode (medic unless `role=` names one).
    pub role: Role,
    /// The role `role=` names, if it names one (hosted play: `None` takes any
    /// free seat).
    pub role_choice: Option<Role>,
    /// The parent seed: `seed=`, else the one [`Params::from_pairs`] is
    /// given (the page draws it from the browser's entropy, so no two visits
    /// replay one hand-picked mission; the session log records it).
    pub seed: u64,
    pub speed: f64,
    /// Region of graph mode (`left`, `middle`, `right`, `full`).
    pub region: String,
    /// Hosted play: the team code (`team=`).
    pub team: String,
    /// Hosted play: the display name (`name=`, "Player" without one).
    pub name: String,
    /// Watch mode: follow the live session with this id (`session=`).
    pub session: Option<String>,
    /// Watch mode: replay the session log at this URL (`log=`).
    pub log: Option<String>,
    /// Hosted play: how the team plays, from the keys the URL gives
    /// (`mission= seed= speed= planning=0|1 mission_steps=`), for the
    /// participant who creates the team.
    pub options: TeamOptions,
    /// The protocol version the page claims (`protocol=`; tests of a version
    /// mismatch only; the page's own version without it).
    pub protocol: Option<u32>,
    /// The projected final score on the HUD (`forecast=off` hides it and
    /// loads no model).
    pub forecast: bool,
    /// Solo mode's advisor (`advisor=on|off|rules`, `on` without one); a
    /// value that names none is kept as the error to show, so the page
    /// never runs another condition than the one asked for.
    pub advisor: Result<AdvisorMode, String>,
    /// Solo mode: who plays the other two seats (planning agents or random).
    pub teammates: Seat,
    /// Hosted play: the server's URL (the page's own server without one).
    pub server: Option<String>,
    /// Hosted play: the seat's resume token the embedding page was given
    /// (a study's server issues it), used instead of the stored one.
    pub resume: Option<String>,
    /// The views' colours (`palette=standard|cb`).
    pub palette: String,
    /// Solo mode: the guided tutorial (`tutorial=on`).
    pub tutorial: bool,
    /// Scene mode: what the participant is put in front of (`scene=`).
    pub scene: Option<String>,
}
