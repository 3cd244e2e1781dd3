//! The browser half of the shell: the frame loop that drives a [`Page`], the
//! graphics set-up, the URL query and the error display.

use super::Params;
use super::perf::FramePerf;
use crate::dom::{self, STATUS, VIEW};
use crate::gfx::Gfx;
use std::cell::RefCell;
use std::future::Future;
use std::rc::Rc;
use wasm_bindgen::JsCast;
use wasm_bindgen::prelude::*;
use web_sys::HtmlCanvasElement;

/// One mode of the page, driven by the shell once per animation frame:
/// `advance`, then `refresh` and `hud` if it stepped, then `draw`.
pub trait Page: 'static {
    /// Runs the simulation steps due at frame time `t` (ms, the
    /// requestAnimationFrame timestamp); true if any ran.
    fn advance(&mut self, t: f64) -> bool;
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
}

/// How often a page that runs in the background is advanced while no
/// animation frame comes (ms), and after how long without one.
const BACKGROUND_TICK_MS: i32 = 250;
const BACKGROUND_AFTER_MS: f64 = 1000.0;

/// Shows the game screen, then runs `setup` (which builds the page and
/// installs its event handlers) and drives the page it returns every animation
/// frame; a set-up error is shown with [`fail`].
pub fn launch<P: Page>(setup: impl Future<Output = Result<Rc<RefCell<P>>, String>> + 'static) {
    dom::show(dom::START, false);
    dom::show(dom::GAME, true);
    wasm_bindgen_futures::spawn_local(async move {
        match setup.await {
            Ok(page) => animate(page),
            Err(e) => fail(&e),
        }
    });
}

/// Calls `page` on every animation frame, timing each into `#perf`; a
/// page that runs in the background ([`Page::background`]) is also advanced
/// by a timer while the animation frames stop.
fn animate<P: Page>(page: Rc<RefCell<P>>) {
    type Cb = Closure<dyn FnMut(f64)>;
    let slot: Rc<RefCell<Option<Cb>>> = Rc::new(RefCell::new(None));
    let next = slot.clone();
    let mut perf = FramePerf::default();
    let last_frame = Rc::new(std::cell::Cell::new(dom::now()));
    if page.borrow().background() {
        let (page, last_frame) = (page.clone(), last_frame.clone());
        let tick = Closure::<dyn FnMut()>::new(move || {
            let now = dom::now();
            if now - last_frame.get() < BACKGROUND_AFTER_MS {
                return;
            }
            let mut p = page.borrow_mut();
            if p.advance(now) {
                p.refresh();
                p.hud();
            }
        });
        let _ = dom::window().set_interval_with_callback_and_timeout_and_arguments_0(
            tick.as_ref().unchecked_ref(),
            BACKGROUND_TICK_MS,
        );
        tick.forget();
    }
    *slot.borrow_mut() = Some(Closure::new(move |t: f64| {
        last_frame.set(dom::now());
        frame(&mut *page.borrow_mut(), &mut perf, t);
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
fn frame(page: &mut impl Page, perf: &mut FramePerf, t: f64) {
    let t0 = dom::now();
    if page.advance(t) {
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

/// The page parameters of the current URL; without a `seed=`, the parent
/// seed comes from the browser's entropy (`crypto.getRandomValues`).
pub fn url_params() -> Params {
    let search = dom::window().location().search().unwrap_or_default();
    let sp = web_sys::UrlSearchParams::new_with_str(&search).ok();
    let vals: Vec<(String, String)> = Params::KEYS
        .iter()
        .filter_map(|k| Some((k.to_string(), sp.as_ref()?.get(k)?)))
        .collect();
    let mut b = [0u8; 8];
    if let Ok(c) = dom::window().crypto() {
        // Without a crypto object (never in a supported browser) the bytes
        // stay zero: seed 0, still recorded in the log.
        let _ = c.get_random_values_with_u8_array(&mut b);
    }
    let seed = usar_core::seed::parent_from_entropy(b);
    Params::from_pairs(vals.iter().map(|(k, v)| (k.as_str(), v.as_str())), seed)
}

#[cfg(all(test, target_arch = "wasm32"))]
mod tests {
    #[wasm_bindgen_test::wasm_bindgen_test]
    fn a_url_without_a_seed_draws_one_from_the_browser() {
        let (a, b) = (super::url_params().seed, super::url_params().seed);
        assert_ne!(a, b, "two draws gave the same seed");
        assert!(
            a < 1 << 53 && b < 1 << 53,
            "seeds JavaScript cannot read exactly"
        );
    }
}
