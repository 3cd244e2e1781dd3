//! The browser half of the shell: the frame loop that drives a [`Page`], the
//! graphics set-up and the error display.

use super::control::Control;
use super::perf::FramePerf;
use crate::dom::{self, STATUS, VIEW};
use crate::gfx::Gfx;
use std::cell::RefCell;
use std::future::Future;
use std::rc::{Rc, Weak};
use usar_core::trial::PlayerFrame;
use wasm_bindgen::JsCast;
use wasm_bindgen::prelude::*;
use web_sys::HtmlCanvasElement;

/// One mode of the page, driven by the shell once per animation frame:
/// `advance`, then `refresh` and `hud` if it stepped, then `draw`.
pub trait Page: 'static {
    /// Runs the simulation steps due at frame time `t` (ms, the
    /// requestAnimationFrame timestamp); true if any ran. `run`: the
    /// embedding page lets the clock run (started, not paused); while it
    /// is false the page's own time stands still.
    fn advance(&mut self, t: f64, run: bool) -> bool;
    /// Rebuilds what is drawn from the simulation's state.
    fn refresh(&mut self);
    /// Writes the simulation's state into the DOM HUD.
    fn hud(&mut self);
    /// Draws the views; true if a frame was presented.
    fn draw(&mut self) -> bool;
    /// Whether the page must keep advancing while the browser sends it no
    /// animation frames (a hidden tab): a page on a server's socket must
    /// answer it; a page running its own trial pauses instead.
    fn background(&self) -> bool {
        false
    }
    /// The participant's latest frame (the pages that have one).
    fn frame(&self) -> Option<&PlayerFrame> {
        None
    }
    /// The session log so far (the pages that record one).
    fn log(&self) -> Option<&str> {
        None
    }
    /// Ends the mission now, at the embedding page's request (a trial is
    /// stopped and logged as aborted, a hosted seat is left).
    fn end(&mut self) {}
    /// Why the embedding page may not pause this page, if it may not.
    fn unpausable(&self) -> Option<&'static str> {
        None
    }
}

/// How often a page that runs in the background is advanced while no
/// animation frame comes (ms), and after how long without one.
const BACKGROUND_TICK_MS: i32 = 250;
const BACKGROUND_AFTER_MS: f64 = 1000.0;

/// Shows the game screen, then runs `setup` (which builds the page and
/// installs its event handlers), hands the page to `control` and drives it
/// every animation frame until `control` lets it go; a set-up error is
/// shown with [`fail`] and returned.
pub async fn launch<P: Page>(
    control: Control,
    setup: impl Future<Output = Result<Rc<RefCell<P>>, String>> + 'static,
) -> Result<(), String> {
    dom::show(dom::GAME, true);
    match setup.await {
        Ok(page) => {
            let weak = Rc::downgrade(&page);
            control.ready(page);
            animate(weak, control);
            Ok(())
        }
        Err(e) => {
            fail(&e);
            control.failed();
            Err(e)
        }
    }
}

/// Calls `page` on every animation frame, timing each into `#perf`, and
/// hands the events it queued to their listeners; a page that runs in the
/// background ([`Page::background`]) is also advanced by a timer while the
/// animation frames stop. Both stop once the page is dropped (`destroy`).
fn animate<P: Page>(page: Weak<RefCell<P>>, control: Control) {
    type Cb = Closure<dyn FnMut(f64)>;
    let slot: Rc<RefCell<Option<Cb>>> = Rc::new(RefCell::new(None));
    let next = slot.clone();
    let mut perf = FramePerf::default();
    let last_frame = Rc::new(std::cell::Cell::new(dom::now()));
    let background = page.upgrade().is_some_and(|p| p.borrow().background());
    if background {
        let (page, last_frame, control) = (page.clone(), last_frame.clone(), control.clone());
        let timer = Rc::new(std::cell::Cell::new(0));
        let id = timer.clone();
        let tick = Closure::<dyn FnMut()>::new(move || {
            let Some(page) = page.upgrade() else {
                dom::window().clear_interval_with_handle(id.get());
                return;
            };
            let now = dom::now();
            if now - last_frame.get() < BACKGROUND_AFTER_MS {
                return;
            }
            {
                let mut p = page.borrow_mut();
                if p.advance(now, control.running()) {
                    p.refresh();
                    p.hud();
                }
            }
            control.flush();
        });
        if let Ok(handle) = dom::window().set_interval_with_callback_and_timeout_and_arguments_0(
            tick.as_ref().unchecked_ref(),
            BACKGROUND_TICK_MS,
        ) {
            timer.set(handle);
        }
        tick.forget();
    }
    *slot.borrow_mut() = Some(Closure::new(move |t: f64| {
        let Some(page) = page.upgrade() else {
            // Destroyed: no more frames. The closure stays in its slot
            // (it cannot drop itself while running).
            return;
        };
        last_frame.set(dom::now());
        frame(&mut *page.borrow_mut(), &mut perf, t, control.running());
        drop(page);
        control.flush();
        if let Some(cb) = next.borrow().as_ref() {
            let _ = dom::window().request_animation_frame(cb.as_ref().unchecked_ref());
        }
    }));
    if let Some(cb) = slot.borrow().as_ref() {
        let _ = dom::window().request_animation_frame(cb.as_ref().unchecked_ref());
    }
}

/// One animation frame: the draw part of the CPU time is scene upload and wgpu
/// calls, the rest simulation and HUD.
fn frame(page: &mut impl Page, perf: &mut FramePerf, t: f64, run: bool) {
    let t0 = dom::now();
    if page.advance(t, run) {
        page.refresh();
        page.hud();
    }
    let t1 = dom::now();
    let drew = page.draw();
    let end = dom::now();
    perf.record(end - t0, end - t1, end);
    if drew {
        perf.drew();
    }
}

/// The renderer on the `#view` canvas.
pub async fn gfx() -> Result<Gfx, String> {
    let canvas: HtmlCanvasElement = dom::el(VIEW)
        .ok_or("no #view canvas")?
        .dyn_into()
        .map_err(|_| "#view is not a canvas")?;
    Gfx::new(canvas).await
}

/// Shows an error on `#status` (text and `data-error`) and the console.
pub fn fail(msg: &str) {
    web_sys::console::error_1(&msg.into());
    dom::set_attr(STATUS, "data-error", msg);
    dom::set_text(STATUS, &format!("error: {msg}"));
}

/// The status line: `#status` shows `text` and publishes the phase's name and
/// the step count (`data-phase`, `data-step`).
pub fn status(phase: &str, step: u32, text: &str) {
    dom::set_attr(STATUS, "data-phase", phase);
    dom::set_attr(STATUS, "data-step", &step.to_string());
    dom::set_text(STATUS, text);
}

/// A parent seed from the browser's entropy (`crypto.getRandomValues`),
/// for a config without one.
pub fn entropy_seed() -> u64 {
    let mut b = [0u8; 8];
    if let Ok(c) = dom::window().crypto() {
        // Without a crypto object (never in a supported browser) the bytes
        // stay zero: seed 0, still recorded in the log.
        let _ = c.get_random_values_with_u8_array(&mut b);
    }
    usar_core::seed::parent_from_entropy(b)
}

#[cfg(all(test, target_arch = "wasm32"))]
mod tests {
    #[wasm_bindgen_test::wasm_bindgen_test]
    fn a_config_without_a_seed_draws_one_from_the_browser() {
        let (a, b) = (super::entropy_seed(), super::entropy_seed());
        assert_ne!(a, b, "two draws gave the same seed");
        assert!(
            a < 1 << 53 && b < 1 << 53,
            "seeds JavaScript cannot read exactly"
        );
    }
}
