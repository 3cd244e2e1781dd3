//! A study file (`usar serve --study FILE.toml`): what the participants are
//! shown and asked, which missions teams play in which order, the
//! conditions, and the codes that pay them.
//!
//! Read with `deny_unknown_fields` everywhere, and checked while it is read
//! (missions exist, answers are among the options, codes differ), so that
//! every mistake is reported with the file, the line and the field:
//! `studies/x.toml: line 12, field conditions[1].advisor: advisor must be
//! on, off or rules, not "yes"`.

use anyhow::{Result, bail};
use serde::{Deserialize, Deserializer, Serialize};
use std::collections::BTreeSet;
use std::path::Path;
use usar_core::advisor::AdvisorMode;
use usar_core::catalog::Catalog;
use usar_core::grid::GridConfig;
use usar_core::protocol::Teammates;

/// A study, as its file says.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyConfig {
    /// In the study link (`/study/NAME`), file names and the database.
    #[serde(deserialize_with = "name")]
    pub name: String,
    /// Shown on the participant's pages.
    #[serde(default)]
    pub title: String,
    /// The mission orders; each team plays one of them, the orders
    /// counterbalanced across teams (within each condition). Every order has
    /// the same number of missions.
    #[serde(deserialize_with = "mission_orders")]
    pub missions: Vec<Vec<String>>,
    /// The solo practice before the lobby (none: no practice).
    #[serde(default)]
    pub practice: Option<Practice>,
    /// How people get their seats.
    #[serde(default)]
    pub roles: RolePolicy,
    /// People per team (3; fewer for tiny tests, the rest AI teammates).
    #[serde(default = "three", deserialize_with = "people")]
    pub people: usize,
    /// Assigned when a team forms, balanced over formed teams.
    #[serde(deserialize_with = "conditions")]
    pub conditions: Vec<Condition>,
    /// How long a participant waits in the lobby for teammates.
    #[serde(default = "five_minutes")]
    pub lobby_timeout_s: u64,
    /// How long a formed team's session waits for its people to connect
    /// before AI teammates play the seats of those who have not.
    #[serde(default = "one_minute")]
    pub join_timeout_s: u64,
    /// After the lobby timeout, AI teammates fill the empty seats (else the
    /// waiting get the `no_team` code); and a participant away past the
    /// grace period is played by an AI (else the team's mission ends and
    /// the others get `teammate_dropped`).
    #[serde(default = "yes")]
    pub ai_fill: bool,
    /// How long a dropped participant's seat waits for them.
    #[serde(default = "one_minute")]
    pub grace_s: u64,
    /// Ticks per 250 ms (1: real time; tiny test studies play faster).
    #[serde(default = "one", deserialize_with = "speed")]
    pub speed: u32,
    /// Length of each mission in steps (the mission's own when absent).
    #[serde(default, deserialize_with = "steps")]
    pub mission_steps: Option<u32>,
    /// Whether missions begin with the planning stage.
    #[serde(default = "yes")]
    pub planning: bool,
    /// The browser and connection check.
    #[serde(default)]
    pub check: Check,
    pub texts: Texts,
    /// Eligibility questions, asked before consent; only the outcome is kept.
    #[serde(default)]
    pub screening: Vec<Screen>,
    #[serde(default)]
    pub quiz: Option<Quiz>,
    #[serde(default)]
    pub survey: Vec<SurveyQuestion>,
    pub codes: Codes,
}

fn three() -> usize {
    3
}
fn five_minutes() -> u64 {
    300
}
fn one_minute() -> u64 {
    60
}
fn yes() -> bool {
    true
}
fn one() -> u32 {
    1
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Practice {
    #[serde(default = "training", deserialize_with = "mission")]
    pub mission: String,
    #[serde(
        default,
        deserialize_with = "steps",
        skip_serializing_if = "Option::is_none"
    )]
    pub mission_steps: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<u32>,
}

fn training() -> String {
    "training".to_string()
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RolePolicy {
    /// Seats in order of arrival in the lobby.
    #[default]
    Fixed,
    /// Seats shuffled when the team forms.
    Random,
    /// Each participant may pick a role in the lobby; a team forms from
    /// arrivals whose picks differ.
    Lobby,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Condition {
    pub name: String,
    /// The advisor the team's sessions run: on, rules or off.
    #[serde(deserialize_with = "advisor", serialize_with = "advisor_name")]
    pub advisor: AdvisorMode,
    /// Who plays the seats no person holds, or one a person left: the
    /// planning agents (`agents`, the default) or the server's learned
    /// teammate (`learned`), which plays the environment its model was
    /// trained in (see [`StudyConfig::check_teammate`]).
    #[serde(default = "agents")]
    pub teammates: Teammates,
}

fn agents() -> Teammates {
    Teammates::Agents
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Check {
    /// WebGL2 or WebGPU is required (the mission is drawn with one of them).
    #[serde(default = "yes")]
    pub require_graphics: bool,
    /// The longest round trip to the server that is accepted.
    #[serde(default)]
    pub max_latency_ms: Option<f64>,
}

impl Default for Check {
    fn default() -> Self {
        Check {
            require_graphics: true,
            max_latency_ms: None,
        }
    }
}

/// Texts shown on the pages (plain text; the pages escape it).
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Texts {
    pub consent: String,
    pub instructions: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub screening: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub practice: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lobby: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub survey: Option<String>,
}

/// An eligibility question; answers outside `accept` end the study with
/// the `ineligible` code.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Screen {
    pub id: String,
    pub text: String,
    pub options: Vec<String>,
    pub accept: Vec<String>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Quiz {
    /// Correct answers needed to pass.
    pub pass: usize,
    /// Tries before the `failed_quiz` code.
    #[serde(default = "two")]
    pub attempts: u32,
    pub questions: Vec<QuizQuestion>,
}

fn two() -> u32 {
    2
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuizQuestion {
    pub id: String,
    pub text: String,
    pub options: Vec<String>,
    pub answer: String,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SurveyKind {
    Choice,
    Text,
    Scale,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SurveyQuestion {
    pub id: String,
    pub text: String,
    pub kind: SurveyKind,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub options: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min: Option<i64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max: Option<i64>,
    /// An answer must be given (text answers may still be empty when false).
    #[serde(default = "yes")]
    pub required: bool,
}

/// The code of each outcome, as the recruiting platform expects them.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Codes {
    pub completed: String,
    pub no_team: String,
    pub teammate_dropped: String,
    pub failed_quiz: String,
    pub removed: String,
    pub ineligible: String,
    pub interrupted: String,
}

/// How a participant's part in a study ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Completed,
    NoTeam,
    TeammateDropped,
    FailedQuiz,
    Removed,
    Ineligible,
    Interrupted,
    /// Away past the grace period (an AI teammate kept the seat): no code.
    Dropped,
    /// Did not consent: no code.
    Declined,
}

impl Outcome {
    pub const ALL: [Outcome; 9] = [
        Outcome::Completed,
        Outcome::NoTeam,
        Outcome::TeammateDropped,
        Outcome::FailedQuiz,
        Outcome::Removed,
        Outcome::Ineligible,
        Outcome::Interrupted,
        Outcome::Dropped,
        Outcome::Declined,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Outcome::Completed => "completed",
            Outcome::NoTeam => "no_team",
            Outcome::TeammateDropped => "teammate_dropped",
            Outcome::FailedQuiz => "failed_quiz",
            Outcome::Removed => "removed",
            Outcome::Ineligible => "ineligible",
            Outcome::Interrupted => "interrupted",
            Outcome::Dropped => "dropped",
            Outcome::Declined => "declined",
        }
    }

    pub fn parse(s: &str) -> Option<Outcome> {
        Outcome::ALL.into_iter().find(|o| o.name() == s)
    }

    /// What the participant reads with their code.
    pub fn message(self) -> &'static str {
        match self {
            Outcome::Completed => "Thank you: you have completed the study.",
            Outcome::NoTeam => {
                "No team could be formed in time. Thank you for waiting; you are paid for your time."
            }
            Outcome::TeammateDropped => {
                "A teammate left the mission, so it had to end. Thank you; you are paid for your time."
            }
            Outcome::FailedQuiz => {
                "The quiz was not passed within the attempts allowed, so the study ends here."
            }
            Outcome::Removed => "The experimenter has ended your part in the study.",
            Outcome::Ineligible => "Thank you. You are not eligible for this study.",
            Outcome::Interrupted => {
                "The mission was interrupted by a server problem. Thank you; you are paid for your time."
            }
            Outcome::Dropped => {
                "You were away from the mission longer than allowed, so your part in the study has ended."
            }
            Outcome::Declined => {
                "You did not consent, so the study ends here. You may close this page."
            }
        }
    }
}

impl Codes {
    /// The code of `o` (`None` for outcomes that pay nothing).
    pub fn of(&self, o: Outcome) -> Option<&str> {
        Some(match o {
            Outcome::Completed => &self.completed,
            Outcome::NoTeam => &self.no_team,
            Outcome::TeammateDropped => &self.teammate_dropped,
            Outcome::FailedQuiz => &self.failed_quiz,
            Outcome::Removed => &self.removed,
            Outcome::Ineligible => &self.ineligible,
            Outcome::Interrupted => &self.interrupted,
            Outcome::Dropped | Outcome::Declined => return None,
        })
    }
}

fn name<'de, D: Deserializer<'de>>(d: D) -> Result<String, D::Error> {
    let s = String::deserialize(d)?;
    let ok = (1..=40).contains(&s.len())
        && s.bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-' || b == b'_');
    if !ok {
        return Err(serde::de::Error::custom(
            "a study name is 1 to 40 lowercase letters, digits, '-' or '_'",
        ));
    }
    Ok(s)
}

fn mission<'de, D: Deserializer<'de>>(d: D) -> Result<String, D::Error> {
    let s = String::deserialize(d)?;
    Catalog::shared()
        .mission(&s)
        .map_err(|e| serde::de::Error::custom(e.to_string()))?;
    Ok(s)
}

fn mission_orders<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Vec<String>>, D::Error> {
    use serde::de::Error;
    let orders = Vec::<Vec<String>>::deserialize(d)?;
    let Some(first) = orders.first() else {
        return Err(Error::custom(
            "at least one mission order, e.g. [[\"saturn-a\", \"saturn-b\"]]",
        ));
    };
    if first.is_empty() || orders.iter().any(|o| o.len() != first.len()) {
        return Err(Error::custom(
            "every mission order has the same number of missions, at least one",
        ));
    }
    for m in orders.iter().flatten() {
        Catalog::shared()
            .mission(m)
            .map_err(|e| Error::custom(e.to_string()))?;
    }
    Ok(orders)
}

fn people<'de, D: Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
    let n = usize::deserialize(d)?;
    if !(1..=3).contains(&n) {
        return Err(serde::de::Error::custom("people is 1 to 3"));
    }
    Ok(n)
}

fn speed<'de, D: Deserializer<'de>>(d: D) -> Result<u32, D::Error> {
    let n = u32::deserialize(d)?;
    if !(1..=50).contains(&n) {
        return Err(serde::de::Error::custom("speed is 1 to 50"));
    }
    Ok(n)
}

fn steps<'de, D: Deserializer<'de>>(d: D) -> Result<Option<u32>, D::Error> {
    let n = u32::deserialize(d)?;
    if !(1..=3600).contains(&n) {
        return Err(serde::de::Error::custom("mission_steps is 1 to 3600"));
    }
    Ok(Some(n))
}

fn advisor<'de, D: Deserializer<'de>>(d: D) -> Result<AdvisorMode, D::Error> {
    let s = String::deserialize(d)?;
    AdvisorMode::parse(&s).map_err(serde::de::Error::custom)
}

fn advisor_name<S: serde::Serializer>(m: &AdvisorMode, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(m.name())
}

fn conditions<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Condition>, D::Error> {
    let c = Vec::<Condition>::deserialize(d)?;
    if c.is_empty() {
        return Err(serde::de::Error::custom("at least one [[conditions]]"));
    }
    let names: BTreeSet<&str> = c.iter().map(|c| c.name.as_str()).collect();
    if names.len() != c.len() || c.iter().any(|c| c.name.is_empty() || c.name.len() > 40) {
        return Err(serde::de::Error::custom(
            "condition names are 1 to 40 characters and differ",
        ));
    }
    Ok(c)
}

impl StudyConfig {
    /// Reads and checks `path`; the error names the file, line and field.
    pub fn load(path: &Path) -> Result<StudyConfig> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("{}: cannot read: {e}", path.display()))?;
        StudyConfig::parse(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
    }

    /// Parses and checks a study file's text; the error names the line and
    /// the field.
    pub fn parse(text: &str) -> Result<StudyConfig> {
        let line_of = |span: Option<std::ops::Range<usize>>| {
            span.map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1)
        };
        let de = toml::Deserializer::parse(text).map_err(|e| {
            let line = line_of(e.span()).map_or(String::new(), |l| format!("line {l}: "));
            anyhow::anyhow!("{line}{}", e.message())
        })?;
        let c: StudyConfig = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            let line = line_of(inner.span()).map_or(String::new(), |l| format!("line {l}, "));
            anyhow::anyhow!("{line}field {path}: {}", inner.message())
        })?;
        c.check(text)?;
        Ok(c)
    }

    /// What the types cannot say; errors name the field and its line.
    fn check(&self, text: &str) -> Result<()> {
        let at = |field: &str, key: &str, msg: String| -> anyhow::Error {
            let line = line_of_key(text, key).map_or(String::new(), |l| format!("line {l}, "));
            anyhow::anyhow!("{line}field {field}: {msg}")
        };
        let mut ids = BTreeSet::new();
        for (i, s) in self.screening.iter().enumerate() {
            check_id(&s.id).map_err(|m| at(&format!("screening[{i}].id"), "id", m))?;
            if !ids.insert(s.id.as_str()) {
                return Err(at(
                    &format!("screening[{i}].id"),
                    "id",
                    format!("`{}` is used twice", s.id),
                ));
            }
            if s.options.is_empty() {
                return Err(at(
                    &format!("screening[{i}].options"),
                    "options",
                    "at least one option".into(),
                ));
            }
            if s.accept.is_empty() || s.accept.iter().any(|a| !s.options.contains(a)) {
                return Err(at(
                    &format!("screening[{i}].accept"),
                    "accept",
                    "accepted answers are among the options (at least one)".into(),
                ));
            }
        }
        if let Some(q) = &self.quiz {
            let mut ids = BTreeSet::new();
            for (i, x) in q.questions.iter().enumerate() {
                check_id(&x.id).map_err(|m| at(&format!("quiz.questions[{i}].id"), "id", m))?;
                if !ids.insert(x.id.as_str()) {
                    return Err(at(
                        &format!("quiz.questions[{i}].id"),
                        "id",
                        format!("`{}` is used twice", x.id),
                    ));
                }
                if !x.options.contains(&x.answer) {
                    return Err(at(
                        &format!("quiz.questions[{i}].answer"),
                        "answer",
                        format!("`{}` is not among the options", x.answer),
                    ));
                }
            }
            if q.pass == 0 || q.pass > q.questions.len() {
                return Err(at(
                    "quiz.pass",
                    "pass",
                    format!(
                        "pass is 1 to the number of questions ({})",
                        q.questions.len()
                    ),
                ));
            }
            if q.attempts == 0 {
                return Err(at("quiz.attempts", "attempts", "at least 1".into()));
            }
        }
        let mut ids = BTreeSet::new();
        for (i, s) in self.survey.iter().enumerate() {
            let f = |k: &str| format!("survey[{i}].{k}");
            check_id(&s.id).map_err(|m| at(&f("id"), "id", m))?;
            if !ids.insert(s.id.as_str()) {
                return Err(at(&f("id"), "id", format!("`{}` is used twice", s.id)));
            }
            match s.kind {
                SurveyKind::Choice if s.options.as_ref().is_none_or(Vec::is_empty) => {
                    return Err(at(
                        &f("options"),
                        "kind",
                        "a choice question has options".into(),
                    ));
                }
                SurveyKind::Scale if !matches!((s.min, s.max), (Some(a), Some(b)) if a < b) => {
                    return Err(at(
                        &f("min"),
                        "kind",
                        "a scale question has min < max".into(),
                    ));
                }
                _ => {}
            }
        }
        let codes: Vec<&str> = Outcome::ALL
            .iter()
            .filter_map(|&o| self.codes.of(o))
            .collect();
        if codes.iter().any(|c| c.trim().is_empty()) {
            bail!(at("codes", "[codes]", "every code is non-empty".into()));
        }
        if codes.iter().collect::<BTreeSet<_>>().len() != codes.len() {
            bail!(at(
                "codes",
                "[codes]",
                "every outcome has a code of its own".into()
            ));
        }
        Ok(())
    }

    /// Missions per team.
    pub fn missions_per_team(&self) -> usize {
        self.missions[0].len()
    }

    pub fn condition(&self, name: &str) -> Option<&Condition> {
        self.conditions.iter().find(|c| c.name == name)
    }

    /// Checked when the server starts, since it needs the server's learned
    /// teammate (`name`, trained in `grid`; `None`: the server has none).
    /// A condition with learned teammates plays the model's environment as
    /// it is: its mission, region and length, without planning. So every
    /// mission of the study must be the model's, and the study may not set
    /// a length or a planning stage, which the model's sessions would
    /// silently not honour.
    pub fn check_teammate(&self, teammate: Option<(&str, &GridConfig)>) -> Result<()> {
        let Some((i, c)) = self
            .conditions
            .iter()
            .enumerate()
            .find(|(_, c)| c.teammates == Teammates::Learned)
        else {
            return Ok(());
        };
        let field = format!("conditions[{i}].teammates");
        let Some((name, grid)) = teammate else {
            bail!(
                "field {field}: condition `{}` has learned teammates, but the server has none \
                 (usar serve --teammate-model, without --no-teammate)",
                c.name
            );
        };
        let steps = grid
            .mission_steps
            .map_or("the mission's steps".to_string(), |n| format!("{n} steps"));
        let plays = format!(
            "the learned teammate {name} plays {}'s {} region for {steps} without planning",
            grid.mission, grid.region
        );
        if let Some(m) = self.missions.iter().flatten().find(|m| **m != grid.mission) {
            bail!(
                "field {field}: {plays}, so every mission must be {}, not {m}",
                grid.mission
            );
        }
        if self.mission_steps.is_some() {
            bail!("field {field}: {plays}; leave mission_steps out");
        }
        if self.planning {
            bail!("field {field}: {plays}; set planning = false");
        }
        Ok(())
    }
}

fn check_id(id: &str) -> Result<(), String> {
    let ok = (1..=40).contains(&id.len())
        && id
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
    if ok {
        Ok(())
    } else {
        Err("an id is 1 to 40 letters, digits, '-' or '_'".into())
    }
}

/// The line of the first line starting with `key` (for checks made after
/// reading, which have no span).
fn line_of_key(text: &str, key: &str) -> Option<usize> {
    text.lines()
        .position(|l| l.trim_start().starts_with(key))
        .map(|i| i + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TINY: &str = include_str!("../../../studies/test-tiny.toml");
    const EXAMPLE: &str = include_str!("../../../studies/example.toml");

    #[test]
    fn the_shipped_studies_read() {
        let t = StudyConfig::parse(TINY).unwrap();
        assert_eq!(t.name, "test-tiny");
        let e = StudyConfig::parse(EXAMPLE).unwrap();
        assert_eq!(e.missions_per_team(), 2);
        assert_eq!(e.conditions.len(), 2);
    }

    fn err(text: &str) -> String {
        format!("{:#}", StudyConfig::parse(text).unwrap_err())
    }

    #[test]
    fn an_unknown_field_is_named_with_its_line() {
        let bad = TINY.replacen("lobby_timeout_s", "lobby_timeout", 1);
        let line = bad
            .lines()
            .position(|l| l.starts_with("lobby_timeout "))
            .unwrap()
            + 1;
        let e = err(&bad);
        assert!(e.contains(&format!("line {line}")), "{e}");
        assert!(e.contains("lobby_timeout"), "{e}");
    }

    #[test]
    fn a_bad_value_is_named_with_its_field_and_line() {
        let bad = TINY.replacen("advisor = \"off\"", "advisor = \"maybe\"", 1);
        let line = bad.lines().position(|l| l.contains("\"maybe\"")).unwrap() + 1;
        let e = err(&bad);
        assert!(e.contains(&format!("line {line}")), "{e}");
        assert!(e.contains("conditions[1].advisor"), "{e}");
        let bad = TINY.replacen("\nspeed = 2\n", "\nspeed = \"fast\"\n", 1);
        let e = err(&bad);
        assert!(e.contains("field speed"), "{e}");
        let bad = TINY.replacen("\"training\"", "\"saturn-z\"", 1);
        assert!(err(&bad).contains("practice.mission"), "{}", err(&bad));
        let bad = TINY.replacen(
            "advisor = \"off\"",
            "advisor = \"off\"\nteammates = \"robots\"",
            1,
        );
        let e = err(&bad);
        assert!(
            e.contains("conditions[1].teammates") && e.contains("learned"),
            "{e}"
        );
        let good = TINY.replacen(
            "advisor = \"off\"",
            "advisor = \"off\"\nteammates = \"learned\"",
            1,
        );
        let c = StudyConfig::parse(&good).unwrap();
        assert_eq!(c.conditions[0].teammates, Teammates::Agents);
        assert_eq!(c.conditions[1].teammates, Teammates::Learned);
    }

    #[test]
    fn checks_after_reading_name_the_field() {
        let bad = EXAMPLE.replacen("answer = \"The medic\"", "answer = \"Nobody\"", 1);
        let e = err(&bad);
        assert!(e.contains("quiz.questions[0].answer"), "{e}");
        assert!(e.contains("line "), "{e}");
    }
}
