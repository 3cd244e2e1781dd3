//! Watch mode (`?mode=watch`): a spectator view of an all-AI team. The whole
//! map with all three agents and the cells each one sees tinted by role, an
//! event ticker, pause / single step / playback speed, and a first-person view
//! that follows a chosen agent (or is hidden).
//!
//! The page runs a [`Trial`] with a planning agent in every seat; stepping,
//! chat routing and the session log go through it ([`Watch::tick`]). The
//! spectator is the trusted view, so the map, the HUD and the ticker read the
//! whole simulator (`Trial::sim`) and the agents' tasks (`Trial::team`); the
//! first-person view of a followed agent is drawn from that agent's
//! [`PlayerFrame`], as the solo page draws its participant's.

use crate::camera::{self, Mat4};
use crate::dom::{
    self, ADVISOR_PANEL, AI_NOTE, CARRIED_BOX, CHAT_INPUT, DOWNLOAD_LOG, END, EVAC_A, EVAC_B,
    EVAC_C, EVENT_PANEL, EVENT_TICKER, FINAL_SCORE, FOLLOW, GAME, KEYS, MARKERS, MISSION, PAUSE,
    POSE, ROLE, SCORE, SPEED, STEP_ONCE, WATCH_CONTROLS, WATCH_MODE_CLASS,
};
use crate::gfx::Gfx;
use crate::render::{View, Viewport};
use crate::scene::{self, Instance, Memory};
use crate::session::{self, Session};
use crate::shell::{self, Clock, MAX_STEPS_PER_FRAME, Page, Params};
use std::cell::RefCell;
use std::rc::Rc;
use usar_core::grid::{GridConfig, HZ, N_AGENTS, Phase};
use usar_core::map::CellIdx;
use usar_core::trial::{PlayerFrame, Seat, Trial, TrialConfig, TrialError};
use wasm_bindgen::JsCast;
use web_sys::HtmlSelectElement;

const STEP_MS: f64 = 1000.0 / HZ as f64;
const TICKER_LINES: u32 = 14;

struct Watch {
    trial: Trial,
    /// Every agent's frame of the latest tick (its view is tinted on the map).
    frames: [PlayerFrame; N_AGENTS],
    boxes_map: Vec<Instance>,
    boxes_fp: Vec<Instance>,
    /// What each agent has seen, and its previous pose (for the followed one).
    mems: Vec<Memory>,
    /// Chat names of the seats' participant ids.
    names: Vec<(String, String)>,
    follow: Option<usize>,
    paused: bool,
    step_once: u32,
    clock: Clock,
    session: Session,
    gfx: Gfx,
    ended_shown: bool,
    scene_key: u64,
}

impl Watch {
    /// The chat name of participant `id`.
    fn name_of<'a>(&'a self, id: &'a str) -> &'a str {
        self.names
            .iter()
            .find(|(pid, _)| pid == id)
            .map_or(id, |(_, n)| n.as_str())
    }

    /// One tick of the trial: the team acts, its chat goes to the chat log,
    /// the log lines to the session log, the tick's events to the ticker.
    fn tick(&mut self) {
        let report = match self.trial.step(&[None; N_AGENTS], dom::unix_ms()) {
            Ok(r) => r,
            Err(TrialError::Ended) => return,
            Err(e) => {
                self.session.failed(&e);
                return;
            }
        };
        self.session.extend(&report.lines);
        for line in &report.chat {
            dom::chat_line(self.name_of(&line.sender), &line.text);
        }
        let sim = self.trial.sim();
        let step = sim.step_count();
        let lines: Vec<String> = report
            .events
            .iter()
            .filter_map(|e| scene::event_text(sim, e))
            .collect();
        let clock = scene::countdown(scene::stage_steps_left(sim));
        for l in lines {
            if let Some(li) = dom::prepend_line(EVENT_TICKER, &format!("{clock} {l}"), TICKER_LINES)
            {
                let _ = li.set_attribute("data-step", &step.to_string());
            }
        }
    }

    fn set_paused(&mut self, p: bool) {
        self.paused = p;
        dom::set_attr(PAUSE, "data-paused", if p { "true" } else { "false" });
        dom::set_text(PAUSE, if p { "Resume (P)" } else { "Pause (P)" });
        self.hud();
    }

    /// The first-person camera following agent `i`, between its previous pose
    /// and the current one.
    fn camera(&self, i: usize, aspect: f32) -> Mat4 {
        let sim = self.trial.sim();
        let t = if self.paused || sim.phase() == Phase::Ended {
            1.0
        } else {
            self.clock.fraction()
        };
        let hfov = (2.0 * sim.config().fov.half_angle_deg).to_radians();
        let m = &self.mems[i];
        camera::follow(sim.building().width, m.prev_pose, m.pose, t, hfov, aspect)
    }

    /// Every agent's frame of the latest tick; the followed agent's memory
    /// takes its frame in.
    fn take_frames(&mut self) {
        for (i, f) in self.frames.iter_mut().enumerate() {
            if let Err(e) = self.trial.frame_into(i, f) {
                shell::fail(&e.to_string());
            }
        }
        if let Some(i) = self.follow {
            self.mems[i].update(&self.frames[i]);
        }
    }
}

impl Page for Watch {
    fn advance(&mut self, t: f64) -> bool {
        let running = !self.trial.stopped();
        let mut stepped = false;
        if running && self.paused {
            self.clock.hold();
            if self.step_once > 0 {
                self.step_once -= 1;
                self.tick();
                stepped = true;
            }
        }
        // A paused clock keeps its frame time so resuming starts from now.
        let due = self.clock.due(t, running && !self.paused);
        for _ in 0..due {
            if self.trial.stopped() {
                break;
            }
            self.tick();
            stepped = true;
        }
        stepped
    }

    fn refresh(&mut self) {
        self.scene_key += 1;
        self.take_frames();
        let views: Vec<&[CellIdx]> = self.frames.iter().map(|f| f.obs.cells.as_slice()).collect();
        scene::watch_map(self.trial.sim(), &views, &mut self.boxes_map);
        match self.follow {
            Some(i) => scene::first_person(&self.mems[i], &self.frames[i], &mut self.boxes_fp),
            None => self.boxes_fp.clear(),
        }
    }

    fn hud(&mut self) {
        let sim = self.trial.sim();
        let phase = scene::phase_name(sim.phase());
        let paused = if self.paused { " (paused)" } else { "" };
        let left = scene::countdown(scene::stage_steps_left(sim));
        let text = format!("{phase} {left}{paused}");
        shell::status(phase, sim.step_count(), &text);
        dom::set_text(SCORE, &sim.score().to_string());
        let team = self.trial.team();
        let tasks: Vec<String> = (0..N_AGENTS)
            .map(|i| {
                let task = team.map_or("", |t| t.task_name(i));
                format!("{} {task}", sim.agents()[i].role.name())
            })
            .collect();
        dom::set_text(POSE, &tasks.join(" · "));
        let n = sim.marker_cells().len();
        dom::set_attr(MARKERS, "data-count", &n.to_string());
        dom::set_text(MARKERS, &n.to_string());
        if sim.phase() == Phase::Ended && !self.ended_shown {
            self.ended_shown = true;
            dom::set_text(FINAL_SCORE, &sim.score().to_string());
            let ev = usar_core::log::VictimCounts::evacuated(sim);
            dom::set_text(EVAC_A, &ev.a.to_string());
            dom::set_text(EVAC_B, &ev.b.to_string());
            dom::set_text(EVAC_C, &ev.c.to_string());
            dom::set_attr(
                DOWNLOAD_LOG,
                "data-lines",
                &self.session.lines().to_string(),
            );
            if let Some(e) = self.session.error() {
                dom::set_attr(DOWNLOAD_LOG, "data-error", e);
            }
            dom::show(END, true);
        }
    }

    fn draw(&mut self) -> bool {
        let Some((cw, ch)) = self.gfx.prepare() else {
            return false;
        };
        let (w, h) = (cw as f32, ch as f32);
        let map_w = if self.follow.is_some() {
            (w * 0.6).floor()
        } else {
            w
        };
        let b = self.trial.sim().building();
        let map_vp = camera::map_view(b.width as f32, b.height as f32, map_w / h);
        let mut views = vec![View {
            viewport: Viewport {
                x: 0.0,
                y: 0.0,
                w: map_w,
                h,
            },
            view_proj: map_vp,
            boxes: &self.boxes_map,
            key: self.scene_key * 2 + 1,
        }];
        if let Some(i) = self.follow {
            views.push(View {
                viewport: Viewport {
                    x: map_w,
                    y: 0.0,
                    w: w - map_w,
                    h,
                },
                view_proj: self.camera(i, (w - map_w) / h),
                boxes: &self.boxes_fp,
                key: self.scene_key * 2 + 2,
            });
        }
        self.gfx.draw((cw, ch), &views)
    }
}

pub fn start(p: Params) {
    for id in [WATCH_CONTROLS, EVENT_PANEL] {
        dom::show(id, true);
    }
    dom::add_class(GAME, WATCH_MODE_CLASS);
    for id in [CHAT_INPUT, KEYS, CARRIED_BOX, ADVISOR_PANEL] {
        dom::show(id, false);
    }
    shell::launch(setup(p));
}

async fn setup(p: Params) -> Result<Rc<RefCell<Watch>>, String> {
    let config = GridConfig {
        mission: p.mission.clone(),
        ..Default::default()
    };
    let seats = [Seat::Planner, Seat::Planner, Seat::Planner];
    let log = session::log_spec("web", &p.mission, p.seed, dom::unix_ms());
    let mut trial = Trial::new(TrialConfig::new(config, p.seed, seats).logged(log))
        .map_err(|e| e.to_string())?;
    let sim = trial.sim();
    dom::set_text(ROLE, "spectator");
    dom::set_attr(ROLE, "data-role", "spectator");
    dom::set_text(MISSION, &sim.mission().name.clone());
    dom::set_text(
        AI_NOTE,
        "Watching an AI team: the three roles are faux-human agents",
    );
    dom::set_attr(AI_NOTE, "data-ai", "agents");
    let gfx = shell::gfx().await?;
    let sim = trial.sim();
    let roles = sim.config().roles;
    let mems = (0..N_AGENTS)
        .map(|_| Memory::new(sim.building(), roles))
        .collect();
    let names = trial
        .players()
        .iter()
        .zip(roles)
        .map(|(p, r)| (p.participant_id.clone(), r.name().to_string()))
        .collect();
    let mut session = Session::new();
    session.extend(&trial.take_lines());
    let mut w = Watch {
        trial,
        frames: Default::default(),
        boxes_map: Vec::new(),
        boxes_fp: Vec::new(),
        mems,
        names,
        follow: None,
        paused: false,
        step_once: 0,
        clock: Clock::new(STEP_MS, MAX_STEPS_PER_FRAME, p.speed),
        session,
        gfx,
        ended_shown: false,
        scene_key: 1,
    };
    // The follow menu names the agents by role.
    if let Some(sel) = dom::select(FOLLOW) {
        for (i, role) in roles.iter().enumerate() {
            if let Ok(o) = dom::doc().create_element("option") {
                let _ = o.set_attribute("value", &i.to_string());
                o.set_text_content(Some(&format!("follow {}", role.name())));
                let _ = sel.append_child(&o);
            }
        }
    }
    if let Some(sel) = dom::select(SPEED) {
        let v = format!("{}", p.speed);
        sel.set_value(&v);
        if sel.value() != v {
            if let Ok(o) = dom::doc().create_element("option") {
                let _ = o.set_attribute("value", &v);
                o.set_text_content(Some(&format!("{v}×")));
                let _ = sel.append_child(&o);
            }
            sel.set_value(&v);
        }
    }
    w.set_paused(false);
    w.refresh();
    w.hud();
    let w = Rc::new(RefCell::new(w));
    install(&w, format!("usar-watch-{}-seed{}.jsonl", p.mission, p.seed));
    Ok(w)
}

/// The `<select>` an event came from.
fn target_select(ev: &web_sys::Event) -> Option<HtmlSelectElement> {
    ev.target().and_then(|t| t.dyn_into().ok())
}

/// The playback controls, the follow menu, the log download and the P / `.` keys.
fn install(w: &Rc<RefCell<Watch>>, log_name: String) {
    let g = w.clone();
    dom::on(PAUSE, "click", move |_| {
        let mut g = g.borrow_mut();
        let p = !g.paused;
        g.set_paused(p);
    });
    let g = w.clone();
    dom::on(STEP_ONCE, "click", move |_| {
        let mut g = g.borrow_mut();
        g.set_paused(true);
        g.step_once += 1;
    });
    let g = w.clone();
    dom::on(SPEED, "change", move |ev| {
        if let Some(s) = target_select(&ev) {
            let v: f64 = s.value().parse().unwrap_or(1.0);
            g.borrow_mut().clock.speed = v.clamp(0.05, 1000.0);
        }
    });
    let g = w.clone();
    dom::on(FOLLOW, "change", move |ev| {
        if let Some(s) = target_select(&ev) {
            let mut g = g.borrow_mut();
            g.follow = s.value().parse::<usize>().ok().filter(|&i| i < N_AGENTS);
            g.refresh();
        }
    });
    let g = w.clone();
    dom::on(DOWNLOAD_LOG, "click", move |_| {
        if let Err(e) = dom::download(&log_name, g.borrow().session.text()) {
            shell::fail(&e);
        }
    });
    let g = w.clone();
    dom::on_keydown(&dom::window(), move |ev| {
        if dom::in_text_field(&ev) {
            return;
        }
        match ev.key().as_str() {
            "p" | "P" => {
                let mut g = g.borrow_mut();
                let p = !g.paused;
                g.set_paused(p);
            }
            "." => {
                let mut g = g.borrow_mut();
                g.set_paused(true);
                g.step_once += 1;
            }
            _ => {}
        }
    });
}
