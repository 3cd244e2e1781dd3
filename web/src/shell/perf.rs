//! The `#perf` frame recorder: CPU time per frame and frames drawn, published
//! as data attributes for the end-to-end tests.

use crate::dom::{self, PERF};

/// Frame statistics published on `#perf` every 30 frames.
#[derive(Debug, Default)]
pub(super) struct FramePerf {
    frames: u32,
    cpu_ms_sum: f64,
    cpu_ms_max: f64,
    draw_ms_sum: f64,
    steady_ms_sum: f64,
    drawn: u32,
}

/// Frames before the steady-state average starts (shader compilation, first uploads).
const WARM_UP_FRAMES: u32 = 30;

impl FramePerf {
    /// Records one frame: its whole CPU time and the part spent drawing.
    pub(super) fn record(&mut self, frame_ms: f64, draw_ms: f64, now: f64) {
        self.frames += 1;
        if self.frames > WARM_UP_FRAMES {
            self.steady_ms_sum += frame_ms;
        }
        self.cpu_ms_sum += frame_ms;
        self.cpu_ms_max = self.cpu_ms_max.max(frame_ms);
        self.draw_ms_sum += draw_ms;
        if self.frames == 1 {
            dom::set_attr(PERF, "data-first-frame-ms", &format!("{now:.0}"));
        }
        if self.frames.is_multiple_of(30) {
            let n = self.frames as f64;
            dom::set_attr(PERF, "data-frames", &self.frames.to_string());
            dom::set_attr(
                PERF,
                "data-frame-ms-avg",
                &format!("{:.3}", self.cpu_ms_sum / n),
            );
            dom::set_attr(
                PERF,
                "data-draw-ms-avg",
                &format!("{:.3}", self.draw_ms_sum / n),
            );
            if self.frames > WARM_UP_FRAMES {
                let steady = self.steady_ms_sum / (self.frames - WARM_UP_FRAMES) as f64;
                dom::set_attr(PERF, "data-steady-frame-ms-avg", &format!("{steady:.3}"));
            }
            dom::set_attr(
                PERF,
                "data-frame-ms-max",
                &format!("{:.3}", self.cpu_ms_max),
            );
        }
    }

    /// Counts a frame presented on the canvas (published every 10).
    pub(super) fn drew(&mut self) {
        self.drawn += 1;
        if self.drawn.is_multiple_of(10) {
            dom::set_attr(PERF, "data-drawn", &self.drawn.to_string());
        }
    }
}
