//! The step clock: wall time × speed, accumulated into whole simulator steps.

/// Most grid-simulator steps run in one animation frame (keeps a slow frame
/// from spiralling).
pub const MAX_STEPS_PER_FRAME: u32 = 400;

/// Wall time × speed, accumulated into whole steps of `step_ms`.
#[derive(Debug)]
pub struct Clock {
    step_ms: f64,
    max_per_frame: u32,
    pub speed: f64,
    acc: f64,
    last_t: Option<f64>,
}

impl Clock {
    pub fn new(step_ms: f64, max_per_frame: u32, speed: f64) -> Clock {
        Clock {
            step_ms,
            max_per_frame,
            speed,
            acc: 0.0,
            last_t: None,
        }
    }

    /// Steps due at frame time `t` (ms). While `running` is false time passes
    /// without accumulating. At most `max_per_frame` steps are due; a backlog
    /// beyond that is dropped so a slow frame cannot spiral.
    pub fn due(&mut self, t: f64, running: bool) -> u32 {
        let dt = self.last_t.map_or(0.0, |l| (t - l).clamp(0.0, 1000.0));
        self.last_t = Some(t);
        if !running {
            return 0;
        }
        self.acc += dt * self.speed;
        let mut n = 0;
        while self.acc >= self.step_ms && n < self.max_per_frame {
            self.acc -= self.step_ms;
            n += 1;
        }
        if n == self.max_per_frame {
            self.acc = 0.0;
        }
        n
    }

    /// Drops the partial step (pause).
    pub fn hold(&mut self) {
        self.acc = 0.0;
    }

    /// How far into the next step the clock is, 0..=1 (for smooth motion).
    pub fn fraction(&self) -> f32 {
        (self.acc / self.step_ms).clamp(0.0, 1.0) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn steps_follow_wall_time_and_speed() {
        let mut c = Clock::new(250.0, 400, 2.0);
        assert_eq!(
            c.due(1000.0, true),
            0,
            "the first frame only starts the clock"
        );
        assert_eq!(c.due(1300.0, true), 2);
        assert!((c.fraction() - 0.4).abs() < 1e-6);
        assert_eq!(
            c.due(1400.0, false),
            0,
            "a stopped clock does not accumulate"
        );
        c.hold();
        assert_eq!(c.fraction(), 0.0);
    }

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn a_backlog_beyond_the_frame_limit_is_dropped() {
        let mut c = Clock::new(1.0, 50, 1000.0);
        c.due(0.0, true);
        assert_eq!(c.due(1000.0, true), 50);
        assert_eq!(c.fraction(), 0.0);
    }
}
