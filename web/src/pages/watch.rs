//! Watch mode (`?mode=watch`): a spectator view of an all-AI team. The whole
//! map with all three agents and the cells each one sees tinted by role, an
//! event ticker, pause / single step / playback speed, and a first-person view
//! that follows a chosen agent (or is hidden).
//!
//! Where the simulation is touched: [`Watch::step`] is the one place it
//! advances (the team's inputs and chat, the session log, the ticker);
//! [`Watch::refresh`], [`Watch::hud`] and [`Watch::draw`] only read the
//! `GridSim` to draw it; [`setup`] creates it.

use crate::camera::{self, Mat4};
use crate::dom::{
    self, ADVISOR_PANEL, AI_NOTE, CARRIED_BOX, CHAT_INPUT, DOWNLOAD_LOG, END, EVAC_A, EVAC_B,
    EVAC_C, EVENT_PANEL, EVENT_TICKER, FINAL_SCORE, FOLLOW, GAME, KEYS, MARKERS, MISSION, PAUSE,
    POSE, ROLE, SCORE, SPEED, STEP_ONCE, WATCH_CONTROLS, WATCH_MODE_CLASS,
};
use crate::gfx::Gfx;
use crate::render::{View, Viewport};
use crate::scene::{self, Instance, Memory};
use crate::session::Session;
use crate::shell::{self, Clock, MAX_STEPS_PER_FRAME, Page, Params};
use std::cell::RefCell;
use std::rc::Rc;
use usar_core::agents::{AgentParams, Team};
use usar_core::grid::sim::HZ;
use usar_core::grid::{CompactObs, GridConfig, GridSim, N_AGENTS, Phase};
use usar_core::map::CellIdx;
use wasm_bindgen::JsCast;
use web_sys::HtmlSelectElement;

const STEP_MS: f64 = 1000.0 / HZ as f64;
const TICKER_LINES: u32 = 14;

struct Watch {
    sim: GridSim,
    team: Team,
    views: Vec<Vec<CellIdx>>,
    boxes_map: Vec<Instance>,
    boxes_fp: Vec<Instance>,
    mems: Vec<Memory>,
    obs: CompactObs,
    follow: Option<usize>,
    paused: bool,
    step_once: u32,
    clock: Clock,
    prev: [(CellIdx, u8); N_AGENTS],
    session: Option<Session>,
    gfx: Gfx,
    ended_shown: bool,
    scene_key: u64,
}

impl Watch {
    /// One simulator step: the team's inputs go in, its chat goes to the chat
    /// log and the session log, the step's events to the ticker.
    fn step(&mut self) {
        let inputs = self.team.act(&self.sim);
        for line in self.team.chat() {
            let from = self.sim.agents()[line.from as usize].role.name();
            dom::chat_line(from, &line.text);
            if let Some(s) = self.session.as_mut() {
                s.chat(line.from as usize, &line.to, &line.text, dom::unix_ms());
            }
        }
        self.prev = std::array::from_fn(|i| {
            let a = &self.sim.agents()[i];
            (a.cell, a.dir as u8)
        });
        self.sim.step(&inputs);
        if let Some(s) = self.session.as_mut() {
            s.step(&self.sim, &inputs, dom::unix_ms());
            if self.sim.done() {
                s.stop(&self.sim, dom::unix_ms());
            }
        }
        let step = self.sim.step_count();
        let lines: Vec<String> = self
            .sim
            .events()
            .iter()
            .filter_map(|e| scene::event_text(&self.sim, e))
            .collect();
        let clock = scene::countdown(&self.sim);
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
        let t = if self.paused || self.sim.phase() == Phase::Ended {
            1.0
        } else {
            self.clock.fraction()
        };
        let a = &self.sim.agents()[i];
        let hfov = (2.0 * self.sim.config().fov.half_angle_deg).to_radians();
        let w = self.sim.building().width;
        camera::follow(w, self.prev[i], (a.cell, a.dir as u8), t, hfov, aspect)
    }
}

impl Page for Watch {
    fn advance(&mut self, t: f64) -> bool {
        let running = self.sim.phase() != Phase::Ended;
        let mut stepped = false;
        if running && self.paused {
            self.clock.hold();
            if self.step_once > 0 {
                self.step_once -= 1;
                self.step();
                stepped = true;
            }
        }
        // A paused clock keeps its frame time so resuming starts from now.
        let due = self.clock.due(t, running && !self.paused);
        for _ in 0..due {
            self.step();
            stepped = true;
        }
        stepped
    }

    fn refresh(&mut self) {
        self.scene_key += 1;
        for i in 0..N_AGENTS {
            self.views[i] = self.sim.visible(i).to_vec();
        }
        let refs: Vec<&[CellIdx]> = self.views.iter().map(|v| v.as_slice()).collect();
        scene::watch_map(&self.sim, &refs, &mut self.boxes_map);
        if let Some(i) = self.follow {
            self.sim.compact_obs(i, &mut self.obs);
            self.mems[i].update(&self.obs);
            let cell = self.sim.agents()[i].cell;
            scene::first_person(&self.mems[i], &self.obs, cell, &mut self.boxes_fp);
        } else {
            self.boxes_fp.clear();
        }
    }

    fn hud(&mut self) {
        let sim = &self.sim;
        let phase = scene::phase_name(sim);
        let paused = if self.paused { " (paused)" } else { "" };
        let text = format!("{phase} {}{paused}", scene::countdown(sim));
        shell::status(phase, sim.step_count(), &text);
        dom::set_text(SCORE, &sim.score().to_string());
        let tasks: Vec<String> = (0..N_AGENTS)
            .map(|i| format!("{} {}", sim.agents()[i].role.name(), self.team.task_name(i)))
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
            if let Some(s) = self.session.as_ref() {
                dom::set_attr(DOWNLOAD_LOG, "data-lines", &s.lines().to_string());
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
        let b = self.sim.building();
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
    let sim = GridSim::new(config, p.seed).map_err(|e| e.to_string())?;
    let team = Team::try_new(&sim, AgentParams::default()).map_err(|e| e.to_string())?;
    dom::set_text(ROLE, "spectator");
    dom::set_attr(ROLE, "data-role", "spectator");
    dom::set_text(MISSION, &sim.mission().name.clone());
    dom::set_text(
        AI_NOTE,
        "Watching an AI team: the three roles are faux-human agents",
    );
    dom::set_attr(AI_NOTE, "data-ai", "agents");
    let gfx = shell::gfx().await?;
    let session = Session::new(&sim, None, "", dom::unix_ms()).ok();
    let follow = None;
    let prev = std::array::from_fn(|i| {
        let a = &sim.agents()[i];
        (a.cell, a.dir as u8)
    });
    let mems = (0..N_AGENTS).map(|_| Memory::new(sim.building())).collect();
    let mut w = Watch {
        team,
        views: vec![Vec::new(); N_AGENTS],
        boxes_map: Vec::new(),
        boxes_fp: Vec::new(),
        mems,
        obs: CompactObs::default(),
        follow,
        paused: false,
        step_once: 0,
        clock: Clock::new(STEP_MS, MAX_STEPS_PER_FRAME, p.speed),
        prev,
        session,
        gfx,
        ended_shown: false,
        scene_key: 1,
        sim,
    };
    // The follow menu names the agents by role.
    if let Some(sel) = dom::select(FOLLOW) {
        for i in 0..N_AGENTS {
            if let Ok(o) = dom::doc().create_element("option") {
                let _ = o.set_attribute("value", &i.to_string());
                o.set_text_content(Some(&format!("follow {}", w.sim.agents()[i].role.name())));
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
        if let Some(s) = g.borrow().session.as_ref() {
            let _ = dom::download(&log_name, s.text());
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
