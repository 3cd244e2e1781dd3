//! Watch mode (`?mode=watch`): a spectator view of an all-AI team. The whole
//! map with all three agents and the cells each one sees tinted by role, an
//! event ticker, pause / single step / playback speed, and a first-person view
//! that follows a chosen agent (or is hidden).

use crate::Params;
use crate::app::{
    MAX_STEPS_PER_FRAME, chat_line, doc, el, now, set_attr, set_text, show, status, unix_ms, window,
};
use crate::camera::{self, Mat4};
use crate::gfx::Gfx;
use crate::pace::{Clock, FramePerf};
use crate::render::{View, Viewport};
use crate::scene::{self, EYE_HEIGHT, Instance, Memory};
use crate::session::Session;
use std::cell::RefCell;
use std::rc::Rc;
use usar_core::agents::{AgentParams, Team};
use usar_core::grid::sim::HZ;
use usar_core::grid::{CompactObs, GridConfig, GridSim, N_AGENTS, Phase};
use usar_core::map::CellIdx;
use wasm_bindgen::JsCast;
use wasm_bindgen::prelude::*;
use web_sys::{Element, HtmlCanvasElement, HtmlSelectElement, KeyboardEvent};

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
    perf: FramePerf,
    drawn: u32,
    ended_shown: bool,
    scene_key: u64,
}

fn ticker(text: &str, step: u32, clock: &str) {
    let (Some(list), d) = (el("event-ticker"), doc()) else {
        return;
    };
    if let Ok(li) = d.create_element("li") {
        li.set_text_content(Some(&format!("{clock} {text}")));
        let _ = li.set_attribute("data-step", &step.to_string());
        let _ = list.insert_before(&li, list.first_child().as_ref());
        while list.child_element_count() > TICKER_LINES {
            if let Some(l) = list.last_element_child() {
                l.remove();
            }
        }
    }
}

impl Watch {
    fn step(&mut self) {
        let inputs = self.team.act(&self.sim);
        for line in self.team.chat() {
            let from = self.sim.agents()[line.from as usize].role.name();
            chat_line(from, &line.text);
            if let Some(s) = self.session.as_mut() {
                s.chat(line.from as usize, &line.to, &line.text, unix_ms());
            }
        }
        self.prev = std::array::from_fn(|i| {
            let a = &self.sim.agents()[i];
            (a.cell, a.dir as u8)
        });
        self.sim.step(&inputs);
        if let Some(s) = self.session.as_mut() {
            s.step(&self.sim, &inputs, unix_ms());
            if self.sim.done() {
                s.stop(&self.sim, unix_ms());
            }
        }
        let step = self.sim.step_count();
        let lines: Vec<String> = self
            .sim
            .events()
            .iter()
            .filter_map(|e| scene::event_text(&self.sim, e))
            .collect();
        let left = match self.sim.phase() {
            Phase::Planning => self.sim.planning_steps().saturating_sub(step),
            _ => self.sim.total_steps().saturating_sub(step),
        } / HZ;
        let clock = format!("{}:{:02}", left / 60, left % 60);
        for l in lines {
            ticker(&l, step, &clock);
        }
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
        let (phase, clock) = status(sim);
        let paused = if self.paused { " (paused)" } else { "" };
        set_text("status", &format!("{phase} {clock}{paused}"));
        set_text("score", &sim.score().to_string());
        let tasks: Vec<String> = (0..N_AGENTS)
            .map(|i| format!("{} {}", sim.agents()[i].role.name(), self.team.task_name(i)))
            .collect();
        set_text("pose", &tasks.join(" · "));
        let n = sim.marker_cells().len();
        set_attr("markers", "data-count", &n.to_string());
        set_text("markers", &n.to_string());
        if sim.phase() == Phase::Ended && !self.ended_shown {
            self.ended_shown = true;
            set_text("final-score", &sim.score().to_string());
            let ev = usar_core::log::VictimCounts::evacuated(sim);
            set_text("evac-a", &ev.a.to_string());
            set_text("evac-b", &ev.b.to_string());
            set_text("evac-c", &ev.c.to_string());
            if let Some(s) = self.session.as_ref() {
                set_attr("download-log", "data-lines", &s.lines().to_string());
            }
            show("end", true);
        }
    }

    fn set_paused(&mut self, p: bool) {
        self.paused = p;
        set_attr("pause", "data-paused", if p { "true" } else { "false" });
        if let Some(b) = el("pause") {
            b.set_text_content(Some(if p { "Resume (P)" } else { "Pause (P)" }));
        }
        self.hud();
    }

    fn frame(&mut self, t: f64) {
        let t0 = now();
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
        if stepped {
            self.refresh();
            self.hud();
        }
        let t1 = now();
        self.draw();
        let end = now();
        self.perf.record(end - t0, end - t1, end);
    }

    fn camera(&self, i: usize, aspect: f32) -> Mat4 {
        let w = self.sim.building().width;
        let t = if self.paused || self.sim.phase() == Phase::Ended {
            1.0
        } else {
            self.clock.fraction()
        };
        let centre = |c: CellIdx| ((c as usize % w) as f32 + 0.5, (c as usize / w) as f32 + 0.5);
        let a = &self.sim.agents()[i];
        let (x1, z1) = centre(a.cell);
        let (x0, z0) = centre(self.prev[i].0);
        let (x, z) = if (x1 - x0).abs() + (z1 - z0).abs() > 3.5 {
            (x1, z1)
        } else {
            (x0 + (x1 - x0) * t, z0 + (z1 - z0) * t)
        };
        let yaw = camera::lerp_yaw(
            camera::yaw_of(self.prev[i].1),
            camera::yaw_of(a.dir as u8),
            t,
        );
        let hfov = (2.0 * self.sim.config().fov.half_angle_deg).to_radians();
        camera::mul(
            &camera::perspective_h(hfov, aspect, 0.05, 200.0),
            &camera::fps_view([x, EYE_HEIGHT, z], yaw),
        )
    }

    fn draw(&mut self) {
        let Some((cw, ch)) = self.gfx.prepare() else {
            return;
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
        if self.gfx.draw((cw, ch), &views) {
            self.drawn += 1;
            if self.drawn.is_multiple_of(10) {
                set_attr("perf", "data-drawn", &self.drawn.to_string());
            }
        }
    }
}

pub fn start(p: Params) {
    show("start", false);
    show("game", true);
    for id in ["watch-controls", "event-panel"] {
        show(id, true);
    }
    if let Some(g) = el("game") {
        let _ = g.class_list().add_1("watch-mode");
    }
    for id in ["chat-input", "keys", "carried-box", "advisor-panel"] {
        show(id, false);
    }
    wasm_bindgen_futures::spawn_local(async move {
        if let Err(e) = run(p).await {
            web_sys::console::error_1(&e.clone().into());
            set_attr("status", "data-error", &e);
            set_text("status", &format!("error: {e}"));
        }
    });
}

async fn run(p: Params) -> Result<(), String> {
    let config = GridConfig {
        mission: p.mission.clone(),
        ..Default::default()
    };
    let sim = GridSim::new(config, p.seed).map_err(|e| e.to_string())?;
    let team = Team::try_new(&sim, AgentParams::default()).map_err(|e| e.to_string())?;
    set_text("role", "spectator");
    set_attr("role", "data-role", "spectator");
    set_text("mission", &sim.mission().name.clone());
    set_text(
        "ai-note",
        "Watching an AI team: the three roles are faux-human agents",
    );
    set_attr("ai-note", "data-ai", "agents");
    let canvas: HtmlCanvasElement = el("view")
        .ok_or("no #view canvas")?
        .dyn_into()
        .map_err(|_| "#view is not a canvas")?;
    let gfx = Gfx::new(canvas).await?;
    let session = Session::new(&sim, None, "", unix_ms()).ok();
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
        perf: FramePerf::default(),
        drawn: 0,
        ended_shown: false,
        scene_key: 1,
        sim,
    };
    // The follow menu names the agents by role.
    if let Some(sel) = el("follow").and_then(|e| e.dyn_into::<HtmlSelectElement>().ok()) {
        for i in 0..N_AGENTS {
            if let Ok(o) = doc().create_element("option") {
                let _ = o.set_attribute("value", &i.to_string());
                o.set_text_content(Some(&format!("follow {}", w.sim.agents()[i].role.name())));
                let _ = sel.append_child(&o);
            }
        }
    }
    if let Some(sel) = el("speed").and_then(|e| e.dyn_into::<HtmlSelectElement>().ok()) {
        let v = format!("{}", p.speed);
        sel.set_value(&v);
        if sel.value() != v {
            if let Ok(o) = doc().create_element("option") {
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
    install(
        w.clone(),
        format!("usar-watch-{}-seed{}.jsonl", p.mission, p.seed),
    );
    animate(w);
    Ok(())
}

fn on(id: &str, event: &str, f: impl FnMut(web_sys::Event) + 'static) {
    if let Some(e) = el(id) {
        let cb = Closure::<dyn FnMut(web_sys::Event)>::new(f);
        let _ = e.add_event_listener_with_callback(event, cb.as_ref().unchecked_ref());
        cb.forget();
    }
}

fn install(w: Rc<RefCell<Watch>>, log_name: String) {
    let g = w.clone();
    on("pause", "click", move |_: web_sys::Event| {
        let mut g = g.borrow_mut();
        let p = !g.paused;
        g.set_paused(p);
    });
    let g = w.clone();
    on("step-once", "click", move |_: web_sys::Event| {
        let mut g = g.borrow_mut();
        g.set_paused(true);
        g.step_once += 1;
    });
    let g = w.clone();
    on("speed", "change", move |ev: web_sys::Event| {
        if let Some(s) = ev
            .target()
            .and_then(|t| t.dyn_into::<HtmlSelectElement>().ok())
        {
            let v: f64 = s.value().parse().unwrap_or(1.0);
            g.borrow_mut().clock.speed = v.clamp(0.05, 1000.0);
        }
    });
    let g = w.clone();
    on("follow", "change", move |ev: web_sys::Event| {
        if let Some(s) = ev
            .target()
            .and_then(|t| t.dyn_into::<HtmlSelectElement>().ok())
        {
            let mut g = g.borrow_mut();
            g.follow = s.value().parse::<usize>().ok().filter(|&i| i < N_AGENTS);
            g.refresh();
        }
    });
    let g = w.clone();
    on("download-log", "click", move |_: web_sys::Event| {
        if let Some(s) = g.borrow().session.as_ref() {
            let _ = crate::app::download(&log_name, s.text());
        }
    });
    let g = w;
    let on_key = Closure::<dyn FnMut(KeyboardEvent)>::new(move |ev: KeyboardEvent| {
        if let Some(t) = ev.target().and_then(|t| t.dyn_into::<Element>().ok())
            && matches!(t.tag_name().as_str(), "INPUT" | "TEXTAREA" | "SELECT")
        {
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
    let _ = window().add_event_listener_with_callback("keydown", on_key.as_ref().unchecked_ref());
    on_key.forget();
}

fn animate(w: Rc<RefCell<Watch>>) {
    type Cb = Closure<dyn FnMut(f64)>;
    let slot: Rc<RefCell<Option<Cb>>> = Rc::new(RefCell::new(None));
    let next = slot.clone();
    *slot.borrow_mut() = Some(Closure::new(move |t: f64| {
        w.borrow_mut().frame(t);
        if let Some(cb) = next.borrow().as_ref() {
            let _ = window().request_animation_frame(cb.as_ref().unchecked_ref());
        }
    }));
    if let Some(cb) = slot.borrow().as_ref() {
        let _ = window().request_animation_frame(cb.as_ref().unchecked_ref());
    }
}
