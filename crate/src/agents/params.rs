//! Behaviour parameters of the faux-human agents.
//!
//! Every habit that makes the agents look like an ASIST team (how greedy they
//! are, how fast they react, how often they mark and chat, which mistakes they
//! make) is a field here with a default, so the parameters can be fitted to
//! human statistics later. `{}` is a valid config; unknown fields are errors.

use serde::{Deserialize, Serialize};

/// Parameters of one agent (a [`Team`](super::Team) may give each agent its own).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AgentParams {
    /// Softmax temperature over task utilities (points per step); 0 is greedy.
    pub temperature: f64,
    /// Mean decision latency in steps: after choosing a new task the agent
    /// stands still for a uniform draw from `0..=2 * decision_latency` steps.
    pub decision_latency: u32,
    /// Utility multiplier for the current task when reconsidering (hysteresis).
    pub stickiness: f64,
    /// Extra utility multiplier for a task that fulfils a request the agent accepted.
    pub commitment: f64,
    /// Fraction of a room's floor an agent looks at before it calls the room searched.
    pub search_coverage: f64,
    /// Revisit tendency: value of a searched room grows by this fraction of its
    /// first-visit value per 1000 steps since the search.
    pub revisit_rate: f64,
    /// Steps without progress before the agent replans around what blocks it.
    pub stuck_steps: u32,
    /// Steps the medic waits at a critical victim for a second player before
    /// leaving it for later.
    pub gather_patience: u32,
    /// Utility multiplier for a non-engineer's task in a known threat room while
    /// the engineer is not close by.
    pub threat_aversion: f64,
    /// The medic leaves a critical victim nobody has answered for yet, keeping
    /// its gather request open, and comes back when a helper says it is there.
    pub defer_gather: bool,
    /// Utility multiplier of reading a room's signal plate, for the transporter.
    pub scout_priority: f64,
    /// Utility multiplier, for the others, of searching a room whose plate the
    /// transporter has not read yet.
    pub unscouted_factor: f64,
    /// Engineer: rooms farther from the medic are worth less, by `exp(-d / tether)`
    /// for a distance of `d` cells (0: no tether).
    pub tether: f64,
    /// Utility multiplier for the medic carrying a victim itself (its time is
    /// better spent triaging while someone else can carry).
    pub medic_carry: f64,
    /// Utility (points per step) of escorting the medic, for the engineer.
    pub escort_utility: f64,
    pub markers: MarkerHabits,
    pub chat: ChatHabits,
    pub mistakes: Mistakes,
}

/// Probabilities of placing markers the way ASIST teams did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MarkerHabits {
    /// The medic marks a victim's type (A: abrasion, B: bone damage, C: critical) after triage.
    pub victim_type: f64,
    /// A non-medic marks an unstabilized critical victim it cannot handle now.
    pub critical: f64,
    /// A non-medic marks an unstabilized regular victim it finds.
    pub regular: f64,
    /// A searched room with nothing left in it gets a "no victim" marker.
    pub no_victim: f64,
    /// A player blocked by rubble marks it.
    pub rubble: f64,
    /// The engineer marks the doorway of a threat room it passes.
    pub threat: f64,
    /// A trapped player drops an SOS marker.
    pub sos: f64,
    /// A carrier removes the type marker of the victim it picks up.
    pub cleanup: f64,
}

/// Probabilities of chat messages beyond the requests that coordination needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ChatHabits {
    /// Announce a victim one finds (type and room).
    pub report_victim: f64,
    /// Announce that a searched room is clear.
    pub report_room: f64,
    /// Announce what a signal plate said (once per room and reading).
    pub report_signal: f64,
    /// Acknowledge a request one takes ("on my way"); an unacknowledged request
    /// stays open, so others may come too.
    pub acknowledge: f64,
    /// Introductions and a plan during the planning stage.
    pub planning: f64,
    /// Say which room one is going to search ("I'll check C3"), so others go elsewhere.
    pub announce_search: f64,
}

/// Human mistakes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Mistakes {
    /// A carrier heads for the zone of a wrong type.
    pub wrong_zone: f64,
    /// A carrier forgets the type of the victim it carries (and has to ask).
    pub forget_type: f64,
    /// Per step, a random action instead of the planned one.
    pub slip: f64,
}

impl Default for AgentParams {
    fn default() -> Self {
        AgentParams {
            temperature: 0.01,
            decision_latency: 1,
            stickiness: 1.25,
            commitment: 2.5,
            search_coverage: 0.85,
            revisit_rate: 0.1,
            stuck_steps: 6,
            gather_patience: 160,
            threat_aversion: 0.5,
            defer_gather: false,
            scout_priority: 2.0,
            unscouted_factor: 1.0,
            tether: 80.0,
            medic_carry: 0.25,
            escort_utility: 0.01,
            markers: MarkerHabits::default(),
            chat: ChatHabits::default(),
            mistakes: Mistakes::default(),
        }
    }
}

impl Default for MarkerHabits {
    fn default() -> Self {
        MarkerHabits {
            victim_type: 0.8,
            critical: 0.7,
            regular: 0.4,
            no_victim: 0.5,
            rubble: 0.2,
            threat: 0.6,
            sos: 0.8,
            cleanup: 0.3,
        }
    }
}

impl Default for ChatHabits {
    fn default() -> Self {
        ChatHabits {
            report_victim: 0.8,
            report_room: 0.3,
            report_signal: 0.9,
            acknowledge: 0.9,
            planning: 1.0,
            announce_search: 0.6,
        }
    }
}

impl Default for Mistakes {
    fn default() -> Self {
        Mistakes {
            wrong_zone: 0.03,
            forget_type: 0.02,
            slip: 0.005,
        }
    }
}

/// A parameter set that cannot be used.
#[derive(Debug, thiserror::Error)]
#[error("agent params field `{field}`: {message}")]
pub struct ParamsError {
    pub field: &'static str,
    pub message: String,
}

impl AgentParams {
    /// Parses JSON params, naming the offending field on error.
    pub fn from_json(text: &str) -> Result<AgentParams, ParamsError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let p: AgentParams = serde_path_to_error::deserialize(de).map_err(|e| ParamsError {
            field: "json",
            message: format!("{}: {}", e.path(), e.inner()),
        })?;
        p.validate()?;
        Ok(p)
    }

    pub fn validate(&self) -> Result<(), ParamsError> {
        let prob = |field: &'static str, p: f64| {
            if (0.0..=1.0).contains(&p) {
                Ok(())
            } else {
                Err(ParamsError {
                    field,
                    message: format!("{p} is not a probability in [0, 1]"),
                })
            }
        };
        let nonneg = |field: &'static str, x: f64| {
            if x.is_finite() && x >= 0.0 {
                Ok(())
            } else {
                Err(ParamsError {
                    field,
                    message: format!("{x} must be a finite number >= 0"),
                })
            }
        };
        nonneg("temperature", self.temperature)?;
        nonneg("stickiness", self.stickiness)?;
        nonneg("commitment", self.commitment)?;
        nonneg("revisit_rate", self.revisit_rate)?;
        nonneg("escort_utility", self.escort_utility)?;
        nonneg("scout_priority", self.scout_priority)?;
        nonneg("tether", self.tether)?;
        nonneg("medic_carry", self.medic_carry)?;
        prob("unscouted_factor", self.unscouted_factor)?;
        prob("threat_aversion", self.threat_aversion)?;
        prob("search_coverage", self.search_coverage)?;
        if self.stuck_steps == 0 {
            return Err(ParamsError {
                field: "stuck_steps",
                message: "must be positive".to_string(),
            });
        }
        if self.decision_latency > 400 {
            return Err(ParamsError {
                field: "decision_latency",
                message: "must be at most 400 steps".to_string(),
            });
        }
        let m = &self.markers;
        prob("markers.victim_type", m.victim_type)?;
        prob("markers.critical", m.critical)?;
        prob("markers.regular", m.regular)?;
        prob("markers.no_victim", m.no_victim)?;
        prob("markers.rubble", m.rubble)?;
        prob("markers.threat", m.threat)?;
        prob("markers.sos", m.sos)?;
        prob("markers.cleanup", m.cleanup)?;
        let c = &self.chat;
        prob("chat.report_victim", c.report_victim)?;
        prob("chat.report_room", c.report_room)?;
        prob("chat.report_signal", c.report_signal)?;
        prob("chat.acknowledge", c.acknowledge)?;
        prob("chat.planning", c.planning)?;
        prob("chat.announce_search", c.announce_search)?;
        let k = &self.mistakes;
        prob("mistakes.wrong_zone", k.wrong_zone)?;
        prob("mistakes.forget_type", k.forget_type)?;
        prob("mistakes.slip", k.slip)?;
        Ok(())
    }
}

/// Deterministic `e^x` using only `+ − × ÷` and exact conversions, so that
/// softmax draws are bit-identical on every target (no libm).
pub(crate) fn exp_det(x: f64) -> f64 {
    if x.is_nan() || x < -700.0 {
        return 0.0;
    }
    let x = x.min(700.0);
    const LN2: f64 = std::f64::consts::LN_2;
    // x = k·ln2 + r with |r| < ln2.
    let k = (x / LN2) as i64;
    let r = x - k as f64 * LN2;
    // Taylor series of e^r, |r| < 0.7: 20 terms are far below f64 precision.
    let mut term = 1.0;
    let mut sum = 1.0;
    for i in 1..=20 {
        term = term * r / i as f64;
        sum += term;
    }
    let mut scale = 1.0;
    let mut kk = k;
    // 2^k by exact multiplications in chunks (stays normal for |k| <= 1010).
    while kk > 0 {
        let s = kk.min(60);
        scale *= (1u64 << s) as f64;
        kk -= s;
    }
    while kk < 0 {
        let s = (-kk).min(60);
        scale /= (1u64 << s) as f64;
        kk += s;
    }
    sum * scale
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn exp_matches_libm() {
        for x in [-50.0, -10.0, -3.3, -1.0, -0.5, 0.0, 0.25, 1.0, 5.0, 20.0] {
            let e: f64 = x;
            let want = e.exp();
            assert!(
                ((exp_det(x) - want) / want).abs() < 1e-12,
                "{x}: {} vs {want}",
                exp_det(x)
            );
        }
        assert_eq!(exp_det(-800.0), 0.0);
        assert_eq!(exp_det(f64::NAN), 0.0);
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn defaults_parse_and_validate() {
        let p = AgentParams::from_json("{}").unwrap();
        assert_eq!(p, AgentParams::default());
        assert!(AgentParams::from_json(r#"{"temprature": 1}"#).is_err());
        let e = AgentParams::from_json(r#"{"markers": {"sos": 2.0}}"#).unwrap_err();
        assert_eq!(e.field, "markers.sos");
        let text = serde_json::to_string(&AgentParams::default()).unwrap();
        assert_eq!(
            AgentParams::from_json(&text).unwrap(),
            AgentParams::default()
        );
    }
}
