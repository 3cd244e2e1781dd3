//! What every page mode shares per animation frame: the step clock that turns
//! wall time into whole simulator steps, and the `#perf` frame statistics.

use crate::app::set_attr;

/// Wall time × speed, accumulated into whole steps of `step_ms`.
#[derive(Debug)]
pub(crate) struct Clock {
    step_ms: f64,
    max_per_frame: u32,
    pub(crate) speed: f64,
    acc: f64,
    last_t: Option<f64>,
}

impl Clock {
    pub(crate) fn new(step_ms: f64, max_per_frame: u32, speed: f64) -> Clock {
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
    pub(crate) fn due(&mut self, t: f64, running: bool) -> u32 {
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
    pub(crate) fn hold(&mut self) {
        self.acc = 0.0;
    }

    /// How far into the next step the clock is, 0..=1 (for smooth motion).
    pub(crate) fn fraction(&self) -> f32 {
        (self.acc / self.step_ms).clamp(0.0, 1.0) as f32
    }
}

/// Frame statistics published on `#perf` every 30 frames.
#[derive(Debug, Default)]
pub(crate) struct FramePerf {
    frames: u32,
    cpu_ms_sum: f64,
    cpu_ms_max: f64,
    draw_ms_sum: f64,
    steady_ms_sum: f64,
}

/// Frames before the steady-state average starts (shader compilation, first uploads).
const WARM_UP_FRAMES: u32 = 30;

impl FramePerf {
    /// Records one frame: its whole CPU time and the part spent drawing.
    pub(crate) fn record(&mut self, frame_ms: f64, draw_ms: f64, now: f64) {
        self.frames += 1;
        if self.frames > WARM_UP_FRAMES {
            self.steady_ms_sum += frame_ms;
        }
        self.cpu_ms_sum += frame_ms;
        self.cpu_ms_max = self.cpu_ms_max.max(frame_ms);
        self.draw_ms_sum += draw_ms;
        if self.frames == 1 {
            set_attr("perf", "data-first-frame-ms", &format!("{now:.0}"));
        }
        if self.frames.is_multiple_of(30) {
            let n = self.frames as f64;
            set_attr("perf", "data-frames", &self.frames.to_string());
            set_attr(
                "perf",
                "data-frame-ms-avg",
                &format!("{:.3}", self.cpu_ms_sum / n),
            );
            set_attr(
                "perf",
                "data-draw-ms-avg",
                &format!("{:.3}", self.draw_ms_sum / n),
            );
            if self.frames > WARM_UP_FRAMES {
                let steady = self.steady_ms_sum / (self.frames - WARM_UP_FRAMES) as f64;
                set_attr("perf", "data-steady-frame-ms-avg", &format!("{steady:.3}"));
            }
            set_attr(
                "perf",
                "data-frame-ms-max",
                &format!("{:.3}", self.cpu_ms_max),
            );
        }
    }
}
