//! The transporter's signal beeps through Web Audio: one beep for a regular
//! victim in the room, two for a critical one (as the testbed's plates),
//! with a mute toggle.
//!
//! Browsers let a page make sound only after the person has interacted with
//! it, and the page must not surprise anyone: the audio context is created
//! on the first key press or click, never before, and a beep asked for
//! before then is not played (the on-screen cue still shows).

use crate::dom::{self, MUTE};
use std::cell::RefCell;
use std::rc::Rc;
use wasm_bindgen::JsCast;
use wasm_bindgen::prelude::*;
use web_sys::{AudioContext, OscillatorType};

#[derive(Debug, Default)]
struct State {
    ctx: Option<AudioContext>,
    /// The participant has interacted with the page.
    unlocked: bool,
    muted: bool,
    /// Beeps scheduled so far (`#mute[data-played]`, for tests).
    played: u32,
}

/// The page's sound.
#[derive(Clone, Debug, Default)]
pub struct Beeper {
    state: Rc<RefCell<State>>,
}

impl Beeper {
    /// A beeper that unlocks on the first key press or pointer press on the
    /// page, with the mute button (`#mute`) and the M key.
    pub fn install() -> Beeper {
        let b = Beeper::default();
        for event in ["keydown", "pointerdown"] {
            let s = b.state.clone();
            let cb = Closure::<dyn FnMut(web_sys::Event)>::new(move |ev: web_sys::Event| {
                let mut st = s.borrow_mut();
                if !st.unlocked {
                    st.unlocked = true;
                    match AudioContext::new() {
                        Ok(ctx) => {
                            let _ = ctx.resume();
                            st.ctx = Some(ctx);
                            dom::set_attr(MUTE, "data-audio", "ready");
                        }
                        Err(_) => dom::set_attr(MUTE, "data-audio", "unavailable"),
                    }
                }
                if ev.type_() == "keydown"
                    && let Some(k) = ev.dyn_ref::<web_sys::KeyboardEvent>()
                    && !dom::in_text_field(&ev)
                    && !(k.ctrl_key() || k.meta_key() || k.alt_key())
                    && (k.key() == "m" || k.key() == "M")
                {
                    st.muted = !st.muted;
                    show(st.muted);
                }
            });
            let _ =
                dom::window().add_event_listener_with_callback(event, cb.as_ref().unchecked_ref());
            cb.forget();
        }
        let s = b.state.clone();
        dom::on(MUTE, "click", move |_| {
            let mut st = s.borrow_mut();
            st.muted = !st.muted;
            show(st.muted);
        });
        b
    }

    /// Plays `n` short beeps (if unlocked and not muted); true if scheduled.
    pub fn beep(&self, n: u32) -> bool {
        let mut st = self.state.borrow_mut();
        if st.muted || n == 0 {
            return false;
        }
        let Some(ctx) = st.ctx.clone() else {
            return false;
        };
        let t0 = ctx.current_time();
        for k in 0..n {
            let t = t0 + 0.02 + k as f64 * 0.28;
            let (Ok(osc), Ok(gain)) = (ctx.create_oscillator(), ctx.create_gain()) else {
                return false;
            };
            osc.set_type(OscillatorType::Sine);
            osc.frequency()
                .set_value(if n > 1 { 1046.0 } else { 784.0 });
            let g = gain.gain();
            g.set_value(0.0);
            let _ = g.set_value_at_time(0.0, t);
            let _ = g.linear_ramp_to_value_at_time(0.25, t + 0.015);
            let _ = g.linear_ramp_to_value_at_time(0.0, t + 0.18);
            let _ = osc.connect_with_audio_node(&gain);
            let _ = gain.connect_with_audio_node(&ctx.destination());
            let _ = osc.start_with_when(t);
            let _ = osc.stop_with_when(t + 0.2);
        }
        st.played += n;
        dom::set_attr(MUTE, "data-played", &st.played.to_string());
        true
    }
}

fn show(muted: bool) {
    dom::set_attr(MUTE, "data-muted", &muted.to_string());
    dom::set_text(MUTE, if muted { "Sound off" } else { "Sound on" });
}
