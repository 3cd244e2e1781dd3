//! What the embedding page controls and hears of a running page: whether
//! the clock may run (started, paused), the request to end, and the events
//! ([`Event`]) with their listeners.
//!
//! A page gets a [`Control`] at set-up and reports each tick's frame to it
//! ([`Control::frame`]) and the end ([`Control::end`]); the events are
//! queued and handed to the listeners by the shell's frame loop once the
//! page is no longer borrowed ([`Control::flush`]), so a listener may call
//! back into the mission (read its frame, end it) without a conflict.

use super::events::{EVENTS, Event, Summary, Tracker};
use super::run::Page;
use serde::Serialize as _;
use std::cell::RefCell;
use std::rc::Rc;
use usar_core::log::{StopReason, VictimCounts};
use usar_core::trial::PlayerFrame;
use wasm_bindgen::prelude::*;

/// Where a mission is in its life (`Mission.state`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    /// Being set up (the graphics, the trial).
    Loading,
    /// Set up and drawn; the clock waits for `start()`.
    Ready,
    Running,
    Paused,
    Ended,
    /// The set-up failed (the error is on the status line).
    Failed,
    /// Removed from the page.
    Destroyed,
}

impl State {
    pub fn name(self) -> &'static str {
        match self {
            State::Loading => "loading",
            State::Ready => "ready",
            State::Running => "running",
            State::Paused => "paused",
            State::Ended => "ended",
            State::Failed => "failed",
            State::Destroyed => "destroyed",
        }
    }
}

struct Inner {
    state: State,
    queue: Vec<Event>,
    listeners: Vec<(String, js_sys::Function)>,
    tracker: Tracker,
    /// The summary's fixed part (mode, mission, role, seed), then the end's.
    summary: Summary,
    ended: bool,
    page: Option<Rc<RefCell<dyn Page>>>,
}

/// A shared handle on one mission's controls and events.
#[derive(Clone)]
pub struct Control(Rc<RefCell<Inner>>);

impl std::fmt::Debug for Control {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Control")
            .field("state", &self.state())
            .finish_non_exhaustive()
    }
}

impl Control {
    /// The controls of a mission whose summary names `mode`, `mission`,
    /// `role` and `seed`.
    pub fn new(
        mode: &str,
        mission: Option<String>,
        role: Option<String>,
        seed: Option<u64>,
    ) -> Control {
        Control(Rc::new(RefCell::new(Inner {
            state: State::Loading,
            queue: Vec::new(),
            listeners: Vec::new(),
            tracker: Tracker::new(),
            summary: Summary {
                mode: mode.to_string(),
                mission,
                role,
                seed,
                reason: StopReason::Completed,
                score: 0,
                evacuated: VictimCounts::default(),
                steps: 0,
                log_lines: 0,
            },
            ended: false,
            page: None,
        })))
    }

    pub fn state(&self) -> State {
        self.0.borrow().state
    }

    /// Whether the page's clock may run now (started, not paused).
    pub fn running(&self) -> bool {
        self.state() == State::Running
    }

    fn set_state(&self, s: State) {
        self.0.borrow_mut().state = s;
    }

    /// The page is set up: the shell holds it here until `destroy`.
    pub fn ready(&self, page: Rc<RefCell<dyn Page>>) {
        let mut i = self.0.borrow_mut();
        i.page = Some(page);
        if i.state == State::Loading {
            i.state = State::Ready;
        }
    }

    pub fn failed(&self) {
        self.set_state(State::Failed);
        self.0.borrow_mut().page = None;
    }

    /// The page, while it is set up and not destroyed.
    pub fn page(&self) -> Option<Rc<RefCell<dyn Page>>> {
        self.0.borrow().page.clone()
    }

    /// Starts (or resumes) the clock.
    pub fn start(&self) -> Result<(), String> {
        match self.state() {
            State::Ready | State::Paused | State::Running => {
                self.set_state(State::Running);
                Ok(())
            }
            s => Err(format!("start: the mission is {}", s.name())),
        }
    }

    pub fn pause(&self) -> Result<(), String> {
        match self.state() {
            State::Running | State::Paused | State::Ready => {
                self.set_state(State::Paused);
                Ok(())
            }
            s => Err(format!("pause: the mission is {}", s.name())),
        }
    }

    /// Drops the page: the shell's loop stops, the listeners are let go.
    pub fn destroy(&self) {
        let mut i = self.0.borrow_mut();
        i.state = State::Destroyed;
        i.page = None;
        i.listeners.clear();
        i.queue.clear();
    }

    /// Adds `f` as a listener of `event` (one of [`EVENTS`]).
    pub fn on(&self, event: &str, f: js_sys::Function) -> Result<(), String> {
        if !EVENTS.contains(&event) {
            return Err(format!(
                "event must be one of {}, not {event:?}",
                EVENTS.join(", ")
            ));
        }
        self.0.borrow_mut().listeners.push((event.to_string(), f));
        Ok(())
    }

    /// Removes the listener `f` of `event`; true if it was one.
    pub fn off(&self, event: &str, f: &js_sys::Function) -> bool {
        let mut i = self.0.borrow_mut();
        let n = i.listeners.len();
        i.listeners.retain(|(e, g)| !(e == event && g == f));
        i.listeners.len() != n
    }

    /// Takes in one tick's frame: its events are queued.
    pub fn frame(&self, f: &PlayerFrame, name_of: impl Fn(&str) -> String) {
        let mut i = self.0.borrow_mut();
        let events = i.tracker.frame(f, name_of);
        i.queue.extend(events);
    }

    /// The mission ended (`reason`), with its last frame and the count of
    /// log lines the page holds: the `end` event is queued, once.
    pub fn end(&self, reason: StopReason, f: Option<&PlayerFrame>, log_lines: usize) {
        let mut i = self.0.borrow_mut();
        let mut summary = i.summary.clone();
        summary.reason = reason;
        summary.log_lines = log_lines;
        if let Some(Event::End { summary }) = i.tracker.end(f, summary) {
            i.summary = summary.clone();
            i.ended = true;
            if i.state != State::Destroyed {
                i.state = State::Ended;
            }
            i.queue.push(Event::End { summary });
        }
    }

    /// The summary, once the mission has ended.
    pub fn summary(&self) -> Option<Summary> {
        let i = self.0.borrow();
        i.ended.then(|| i.summary.clone())
    }

    /// Hands the queued events to their listeners, in order. A listener
    /// that throws is reported on the console; the others still hear.
    /// Events wait until `start()`, so the first (the planning phase) is
    /// heard by listeners added after `create`.
    pub fn flush(&self) {
        if matches!(self.state(), State::Loading | State::Ready) {
            return;
        }
        loop {
            let (events, listeners) = {
                let mut i = self.0.borrow_mut();
                if i.queue.is_empty() {
                    return;
                }
                (std::mem::take(&mut i.queue), i.listeners.clone())
            };
            let ser = serde_wasm_bindgen::Serializer::json_compatible();
            for e in events {
                let Ok(value) = e.serialize(&ser) else {
                    continue;
                };
                for (name, f) in listeners.iter().filter(|(n, _)| n == e.name()) {
                    if let Err(err) = f.call1(&JsValue::NULL, &value) {
                        web_sys::console::error_2(
                            &format!("a listener of the mission's {name} event threw:").into(),
                            &err,
                        );
                    }
                }
            }
        }
    }
}
