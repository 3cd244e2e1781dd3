//! Learned teammates: a policy trained outside the core (`train/il/`, an
//! ONNX model run by `usar-forecast` with tract) plays AI seats.
//!
//! The core owns everything around the model, so that training, the
//! browser and the server agree on it: the input is the agent's own
//! [`DenseObs`] tensor (its observation and memory, exactly what
//! `usar.GridEnv` gives Python), the output is one logit per
//! [`Action::ALL`], and the action is drawn from the softmax of the logits
//! over [`GridSim::action_mask`], with the seat's own random stream from the
//! episode's recorded seeds (what `train/il/common.py`'s evaluation does).
//!
//! The model's floating point may differ between tract builds (native and
//! wasm), so the same seed may draw different actions on two machines; a
//! session log holds every seat's actions, so replay never runs the model.

use std::fmt;
use std::sync::Arc;

use rand::RngExt;

use crate::grid::{Action, AgentInput, DenseObs, GridSim, N_AGENTS};
use crate::seed::{SimRng, child_seed, rng, stream};

/// The number of actions a policy scores ([`crate::grid::Action::ALL`]).
pub const N_ACTIONS: usize = Action::ALL.len();

/// A trained policy: one agent's dense observation in, one logit per action
/// out. Implementations run a model (`usar_forecast::PolicyModel`, or the
/// browser's second wasm module); the core never runs inference itself.
pub trait Policy: fmt::Debug + Send + Sync {
    /// The grid the model was trained on, (rows, cols): its input is
    /// rows × cols × [`crate::grid::layout::CHANNELS`] values.
    fn grid(&self) -> (usize, usize);

    /// Logits over [`crate::grid::Action::ALL`] for `obs`, an agent's
    /// [`DenseObs`] tensor as raw channel values, (rows, cols, channels)
    /// row-major.
    fn logits(&self, obs: &[f32]) -> Result<[f32; N_ACTIONS], String>;
}

/// Why a policy cannot play a trial.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LearnedError {
    #[error(
        "the learned teammate was trained on a {policy_rows} × {policy_cols} grid and this mission's is {rows} × {cols} (it plays the region it was trained on)"
    )]
    Grid {
        policy_rows: usize,
        policy_cols: usize,
        rows: usize,
        cols: usize,
    },
    #[error("the learned teammate's model failed: {0}")]
    Model(String),
}

/// The learned seats of a trial: the policy, the agents' observation
/// tensors and one random stream per seat.
#[derive(Clone)]
pub struct LearnedTeam {
    policy: Arc<dyn Policy>,
    dense: DenseObs,
    /// The simulator step `dense` was last brought up to.
    seen_step: Option<u32>,
    rngs: Vec<SimRng>,
    input: Vec<f32>,
}

impl fmt::Debug for LearnedTeam {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("LearnedTeam")
            .field("policy", &self.policy)
            .field("seen_step", &self.seen_step)
            .finish_non_exhaustive()
    }
}

impl LearnedTeam {
    /// A team for `sim`, if `policy` was trained on its grid.
    pub fn new(sim: &GridSim, policy: Arc<dyn Policy>) -> Result<LearnedTeam, LearnedError> {
        let (policy_rows, policy_cols) = policy.grid();
        let b = sim.building();
        let (rows, cols) = (b.height, b.width);
        if (policy_rows, policy_cols) != (rows, cols) {
            return Err(LearnedError::Grid {
                policy_rows,
                policy_cols,
                rows,
                cols,
            });
        }
        let dense = DenseObs::new(sim);
        Ok(LearnedTeam {
            input: vec![0.0; dense.agent(0).len()],
            policy,
            dense,
            seen_step: None,
            rngs: sim.seeds().agents.iter().map(|&s| rng(s)).collect(),
        })
    }

    /// The policy (for a trial's fork).
    pub fn policy(&self) -> &Arc<dyn Policy> {
        &self.policy
    }

    /// See [`crate::agents::Team::reseed`].
    pub fn reseed(&mut self, seed: u64) {
        for (i, r) in self.rngs.iter_mut().enumerate() {
            *r = rng(child_seed(seed, stream::AGENT + i as u64));
        }
    }

    /// The input of agent `i` now: the policy's logits for its observation,
    /// masked by what the phase and config allow, sampled.
    pub fn act_for(&mut self, sim: &mut GridSim, i: usize) -> Result<AgentInput, LearnedError> {
        assert!(i < N_AGENTS, "agent {i} of {N_AGENTS}");
        if self.seen_step != Some(sim.step_count()) {
            self.dense.update(sim);
            self.seen_step = Some(sim.step_count());
        }
        for (x, &v) in self.input.iter_mut().zip(self.dense.agent(i)) {
            *x = f32::from(v);
        }
        let logits = self
            .policy
            .logits(&self.input)
            .map_err(LearnedError::Model)?;
        let mask = sim.action_mask();
        let u: f64 = self.rngs[i].random();
        Ok(sample(&logits, &mask, u).into())
    }
}

/// The action whose softmax mass over the allowed actions covers `u` ∈ [0, 1)
/// (an allowed action always; `still` is always allowed).
pub fn sample(logits: &[f32; N_ACTIONS], mask: &[bool; N_ACTIONS], u: f64) -> Action {
    let max = logits
        .iter()
        .zip(mask)
        .filter(|(l, m)| **m && l.is_finite())
        .map(|(l, _)| f64::from(*l))
        .fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        return Action::Still;
    }
    let weights: [f64; N_ACTIONS] = std::array::from_fn(|k| {
        if mask[k] && logits[k].is_finite() {
            (f64::from(logits[k]) - max).exp()
        } else {
            0.0
        }
    });
    let total: f64 = weights.iter().sum();
    let mut target = u * total;
    let mut last = Action::Still;
    for (k, w) in weights.iter().enumerate() {
        if *w > 0.0 {
            last = Action::ALL[k];
            if target < *w {
                return last;
            }
            target -= w;
        }
    }
    last
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::GridConfig;

    #[test]
    fn sampling_follows_the_softmax_and_never_picks_a_masked_action() {
        let mut logits = [0.0f32; N_ACTIONS];
        logits[Action::TurnLeft as usize] = 2.0_f32.ln();
        let mut mask = [false; N_ACTIONS];
        mask[Action::Still as usize] = true;
        mask[Action::TurnLeft as usize] = true;
        // Masses 1/3 (still) and 2/3 (turn left), in action order.
        assert_eq!(sample(&logits, &mask, 0.0), Action::Still);
        assert_eq!(sample(&logits, &mask, 0.33), Action::Still);
        assert_eq!(sample(&logits, &mask, 0.34), Action::TurnLeft);
        assert_eq!(sample(&logits, &mask, 0.999), Action::TurnLeft);
        // A huge logit on a masked action changes nothing.
        logits[Action::Toggle as usize] = 1e30;
        assert_eq!(sample(&logits, &mask, 0.999), Action::TurnLeft);
        // Nothing finite allowed: stand still.
        assert_eq!(sample(&[f32::NAN; N_ACTIONS], &mask, 0.5), Action::Still);
    }

    /// Always the same logits, for a grid of its size.
    #[derive(Debug)]
    struct Fixed(usize, usize, [f32; N_ACTIONS]);

    impl Policy for Fixed {
        fn grid(&self) -> (usize, usize) {
            (self.0, self.1)
        }
        fn logits(&self, obs: &[f32]) -> Result<[f32; N_ACTIONS], String> {
            assert_eq!(obs.len(), self.0 * self.1 * crate::grid::layout::CHANNELS);
            Ok(self.2)
        }
    }

    fn top_left() -> GridSim {
        let config = GridConfig {
            region: "top-left".into(),
            planning: false,
            mission_steps: Some(40),
            ..GridConfig::default()
        };
        GridSim::new(config, 11).unwrap()
    }

    #[test]
    fn a_policy_for_another_grid_is_refused_with_both_sizes() {
        let sim = top_left();
        let (r, c) = (sim.building().height, sim.building().width);
        let e = LearnedTeam::new(&sim, Arc::new(Fixed(r + 1, c, [0.0; N_ACTIONS]))).unwrap_err();
        assert_eq!(
            e,
            LearnedError::Grid {
                policy_rows: r + 1,
                policy_cols: c,
                rows: r,
                cols: c
            }
        );
        assert!(e.to_string().contains(&format!("{r} × {c}")), "{e}");
    }

    #[test]
    fn the_seat_plays_the_policys_allowed_favourite() {
        let mut sim = top_left();
        let (r, c) = (sim.building().height, sim.building().width);
        let mut logits = [-50.0f32; N_ACTIONS];
        logits[Action::TurnRight as usize] = 50.0;
        // Swap is refused by the default config: its logit must not win.
        logits[Action::Swap as usize] = 500.0;
        let mut team = LearnedTeam::new(&sim, Arc::new(Fixed(r, c, logits))).unwrap();
        assert!(!sim.action_mask()[Action::Swap as usize]);
        for _ in 0..5 {
            let a = team.act_for(&mut sim, 1).unwrap();
            assert_eq!(a.action, Action::TurnRight);
            sim.step(&[AgentInput::default(), a, AgentInput::default()]);
        }
    }
}
