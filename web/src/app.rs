//! The solo-mode page: clock, input, simulation, HUD and rendering.

use crate::Params;
use crate::camera::{self, Mat4};
use crate::gfx::Gfx;
use crate::keys::{self, KeyCommand};
use crate::pace::{Clock, FramePerf};
use crate::render::{View, Viewport};
use crate::scene::{self, EYE_HEIGHT, Instance, Memory};
use crate::session::Session;
use std::cell::RefCell;
use std::rc::Rc;
use usar_core::agents::{AgentParams, MsgKind, Team};
use usar_core::grid::sim::HZ;
use usar_core::grid::{
    AgentInput, CompactObs, EventKind, GridConfig, GridSim, N_AGENTS, Phase, obs,
};
use usar_core::map::CellIdx;
use wasm_bindgen::JsCast;
use wasm_bindgen::prelude::*;
use web_sys::{
    Document, Element, HtmlCanvasElement, HtmlElement, HtmlInputElement, KeyboardEvent, Window,
};

const STEP_MS: f64 = 1000.0 / HZ as f64;
/// Most simulator steps run in one animation frame (keeps a slow frame from spiralling).
pub(crate) const MAX_STEPS_PER_FRAME: u32 = 400;

pub(crate) fn window() -> Window {
    web_sys::window().expect("a browser window")
}

pub(crate) fn doc() -> Document {
    window().document().expect("a document")
}

pub(crate) fn el(id: &str) -> Option<Element> {
    doc().get_element_by_id(id)
}

pub(crate) fn set_text(id: &str, text: &str) {
    if let Some(e) = el(id) {
        e.set_text_content(Some(text));
    }
}

pub(crate) fn set_attr(id: &str, name: &str, value: &str) {
    if let Some(e) = el(id) {
        let _ = e.set_attribute(name, value);
    }
}

pub(crate) fn show(id: &str, visible: bool) {
    if let Some(e) = el(id) {
        let _ = if visible {
            e.remove_attribute("hidden")
        } else {
            e.set_attribute("hidden", "")
        };
    }
}

/// Publishes the phase and step on `#status`; returns the phase's name and the
/// countdown of the current stage ("m:ss"), for the caller's status text.
pub(crate) fn status(sim: &GridSim) -> (&'static str, String) {
    let phase = match sim.phase() {
        Phase::Planning => "planning",
        Phase::Mission => "mission",
        Phase::Ended => "ended",
    };
    let step = sim.step_count();
    set_attr("status", "data-phase", phase);
    set_attr("status", "data-step", &step.to_string());
    let left = match sim.phase() {
        Phase::Planning => sim.planning_steps() - step,
        _ => sim.total_steps().saturating_sub(step),
    };
    let secs = left / HZ;
    (phase, format!("{}:{:02}", secs / 60, secs % 60))
}

pub(crate) fn now() -> f64 {
    window().performance().map_or(0.0, |p| p.now())
}

pub(crate) fn params() -> Params {
    let search = window().location().search().unwrap_or_default();
    let sp = web_sys::UrlSearchParams::new_with_str(&search).ok();
    let keys = ["mode", "mission", "role", "seed", "speed", "region"];
    let vals: Vec<(String, String)> = keys
        .iter()
        .filter_map(|k| Some((k.to_string(), sp.as_ref()?.get(k)?)))
        .collect();
    Params::from_pairs(vals.iter().map(|(k, v)| (k.as_str(), v.as_str())))
}

/// Appends a line to the chat log.
pub fn chat_line(from: &str, text: &str) {
    let (Some(log), d) = (el("chat-log"), doc()) else {
        return;
    };
    if let Ok(li) = d.create_element("li") {
        let _ = li.set_attribute("data-from", from);
        li.set_text_content(Some(&format!("{from}: {text}")));
        let _ = log.append_child(&li);
        log.set_scroll_top(log.scroll_height());
    }
}

struct Game {
    sim: GridSim,
    /// The faux-human agents playing the other two roles.
    team: Option<Team>,
    me: usize,
    obs: CompactObs,
    mem: Memory,
    queued: AgentInput,
    clock: Clock,
    prev_pose: (CellIdx, u8),
    boxes_fp: Vec<Instance>,
    boxes_map: Vec<Instance>,
    evacuated: [u32; 3],
    gfx: Gfx,
    /// The session log (None if recording could not start).
    session: Option<Session>,
    markers_shown: usize,
    labels_for: (i32, i32),
    /// Frame CPU time; the draw part is scene upload and wgpu calls, the rest
    /// simulation and HUD.
    perf: FramePerf,
    drawn: u32,
    /// Bumped whenever the boxes change (the renderer re-uploads them).
    scene_key: u64,
    ended_shown: bool,
}

impl Game {
    fn pose(&self) -> (CellIdx, u8) {
        let a = &self.sim.agents()[self.me];
        (a.cell, a.dir as u8)
    }

    fn refresh(&mut self) {
        self.scene_key += 1;
        self.sim.compact_obs(self.me, &mut self.obs);
        self.mem.update(&self.obs);
        let cell = self.sim.agents()[self.me].cell;
        scene::first_person(&self.mem, &self.obs, cell, &mut self.boxes_fp);
        scene::map(
            &self.sim,
            self.me,
            &self.mem,
            &self.obs,
            &mut self.boxes_map,
        );
    }

    fn step(&mut self) {
        let mut inputs = [AgentInput::default(); N_AGENTS];
        inputs[self.me] = std::mem::take(&mut self.queued);
        if let Some(team) = self.team.as_mut() {
            for i in (0..N_AGENTS).filter(|&i| i != self.me) {
                inputs[i] = team.act_for(&self.sim, i);
            }
            let me = self.me as u8;
            for line in team.chat() {
                if line.from as usize != self.me {
                    let from = self.sim.agents()[line.from as usize].role.name();
                    chat_line(from, &line.text);
                    if line.to.contains(&me) {
                        advisor_line(&format!("{from} asks you: {}", line.text));
                    }
                    if let Some(s) = self.session.as_mut() {
                        s.chat(line.from as usize, &line.to, &line.text, unix_ms());
                    }
                }
            }
        }
        self.prev_pose = self.pose();
        self.sim.step(&inputs);
        if let Some(s) = self.session.as_mut() {
            s.step(&self.sim, &inputs, unix_ms());
            if self.sim.done() {
                s.stop(&self.sim, unix_ms());
            }
        }
        for e in self.sim.events() {
            if let EventKind::VictimEvacuated {
                victim_type,
                success: true,
                ..
            } = e.kind
            {
                self.evacuated[victim_type.index()] += 1;
            }
        }
    }

    fn hud(&mut self) {
        let sim = &self.sim;
        let (phase, clock) = status(sim);
        set_text("status", &format!("{phase} {clock}"));
        set_text("score", &sim.score().to_string());
        let a = &sim.agents()[self.me];
        let (r, c) = sim.building().row_col(a.cell);
        let dir = ["north", "east", "south", "west"][a.dir as usize];
        set_attr("pose", "data-cell", &format!("{r},{c}"));
        set_attr("pose", "data-dir", dir);
        set_text("pose", &format!("row {r}, col {c}, facing {dir}"));
        let carried = a.carrying.map_or("nothing".to_string(), |v| {
            match obs::victim_code(sim, v, Some(a.role)) {
                1 | 4 => "victim A (abrasion)",
                2 | 5 => "victim B (bone damage)",
                3 | 6 => "victim C (critical)",
                7 => "regular victim (A or B)",
                _ => "stabilized victim",
            }
            .to_string()
        });
        set_text("carried", &carried);
        let n = sim.marker_cells().len();
        if n != self.markers_shown {
            self.markers_shown = n;
            let mine = sim
                .marker_cells()
                .iter()
                .filter(|&&c| sim.marker_at(c).is_some_and(|(_, p)| p as usize == self.me))
                .count();
            set_attr("markers", "data-count", &n.to_string());
            set_attr("markers", "data-mine", &mine.to_string());
            set_text("markers", &format!("{n} ({mine} yours)"));
            // Where the newest own marker is drawn on the map (CSS pixels in the canvas).
            let last = sim
                .marker_cells()
                .iter()
                .rev()
                .find(|&&c| sim.marker_at(c).is_some_and(|(_, p)| p as usize == self.me));
            if let Some(&c) = last {
                let canvas = self.gfx.canvas();
                let (cw, ch) = (canvas.client_width() as f32, canvas.client_height() as f32);
                let map_w = (cw * 0.4).floor();
                let b = sim.building();
                let m = camera::map_view(b.width as f32, b.height as f32, map_w / ch);
                let (r, col) = b.row_col(c);
                let [nx, ny] = camera::project(&m, [col as f32 + 0.5, 0.2, r as f32 + 0.5]);
                let x = (nx + 1.0) / 2.0 * map_w;
                let y = (1.0 - ny) / 2.0 * ch;
                set_attr("markers", "data-last-cell", &format!("{r},{col}"));
                set_attr("markers", "data-last-x", &format!("{x:.1}"));
                set_attr("markers", "data-last-y", &format!("{y:.1}"));
            }
        }
        if sim.phase() == Phase::Ended && !self.ended_shown {
            self.ended_shown = true;
            set_text("final-score", &sim.score().to_string());
            let [a, b, c] = self.evacuated;
            set_text("evac-a", &a.to_string());
            set_text("evac-b", &b.to_string());
            set_text("evac-c", &c.to_string());
            if let Some(s) = self.session.as_ref() {
                set_attr("download-log", "data-lines", &s.lines().to_string());
                if let Some(e) = s.error() {
                    set_attr("download-log", "data-error", e);
                }
            }
            show("end", true);
        }
    }

    fn frame(&mut self, t: f64) {
        let t0 = now();
        let due = self.clock.due(t, self.sim.phase() != Phase::Ended);
        for _ in 0..due {
            self.step();
        }
        if due > 0 {
            self.refresh();
            self.hud();
        }
        let t1 = now();
        self.draw();
        let end = now();
        self.perf.record(end - t0, end - t1, end);
    }

    fn camera(&self, aspect: f32) -> Mat4 {
        let w = self.sim.building().width;
        let t = if self.sim.phase() == Phase::Ended {
            1.0
        } else {
            self.clock.fraction()
        };
        let centre = |c: CellIdx| ((c as usize % w) as f32 + 0.5, (c as usize / w) as f32 + 0.5);
        let (cell, dir) = self.pose();
        let (x1, z1) = centre(cell);
        let (x0, z0) = centre(self.prev_pose.0);
        let (x, z) = if (x1 - x0).abs() + (z1 - z0).abs() > 3.5 {
            (x1, z1)
        } else {
            (x0 + (x1 - x0) * t, z0 + (z1 - z0) * t)
        };
        let yaw = camera::lerp_yaw(camera::yaw_of(self.prev_pose.1), camera::yaw_of(dir), t);
        let hfov = (2.0 * self.sim.config().fov.half_angle_deg).to_radians();
        camera::mul(
            &camera::perspective_h(hfov, aspect, 0.05, 200.0),
            &camera::fps_view([x, EYE_HEIGHT, z], yaw),
        )
    }

    /// Places the room-name labels over the dynamic map (when the canvas size changes).
    fn labels(&mut self) {
        let c = self.gfx.canvas();
        let (cw, ch) = (c.client_width(), c.client_height());
        if (cw, ch) == self.labels_for || cw == 0 || ch == 0 {
            return;
        }
        self.labels_for = (cw, ch);
        let Some(root) = el("room-labels") else {
            return;
        };
        root.set_inner_html("");
        let map_w = (cw as f32 * 0.4).floor();
        let b = self.sim.building();
        let m = camera::map_view(b.width as f32, b.height as f32, map_w / ch as f32);
        let d = doc();
        for (name, x, z) in scene::room_labels(b) {
            let [nx, ny] = camera::project(&m, [x, 0.5, z]);
            let px = (nx + 1.0) / 2.0 * map_w;
            let py = (1.0 - ny) / 2.0 * ch as f32;
            if let Ok(span) = d.create_element("span") {
                span.set_text_content(Some(scene::short_name(&name)));
                let _ = span.set_attribute("title", &name);
                let _ = span.set_attribute("style", &format!("left:{px:.0}px;top:{py:.0}px"));
                let _ = root.append_child(&span);
            }
        }
        set_attr(
            "room-labels",
            "data-count",
            &root.child_element_count().to_string(),
        );
    }

    fn draw(&mut self) {
        self.labels();
        let Some((cw, ch)) = self.gfx.prepare() else {
            return;
        };
        let (w, h) = (cw as f32, ch as f32);
        let map_w = (w * 0.4).floor();
        let b = self.sim.building();
        let map_vp = camera::map_view(b.width as f32, b.height as f32, map_w / h);
        let fp_vp = self.camera((w - map_w) / h);
        let views = [
            View {
                viewport: Viewport {
                    x: 0.0,
                    y: 0.0,
                    w: map_w,
                    h,
                },
                view_proj: map_vp,
                boxes: &self.boxes_map,
                key: self.scene_key * 2 + 1,
            },
            View {
                viewport: Viewport {
                    x: map_w,
                    y: 0.0,
                    w: w - map_w,
                    h,
                },
                view_proj: fp_vp,
                boxes: &self.boxes_fp,
                key: self.scene_key * 2 + 2,
            },
        ];
        if self.gfx.draw((cw, ch), &views) {
            self.drawn += 1;
            if self.drawn.is_multiple_of(10) {
                set_attr("perf", "data-drawn", &self.drawn.to_string());
            }
        }
    }
}

/// Wall-clock time for log timestamps (unix milliseconds).
pub(crate) fn unix_ms() -> i64 {
    js_sys::Date::now() as i64
}

/// Appends a line to the advisor panel.
pub fn advisor_line(text: &str) {
    let (Some(log), d) = (el("advisor-log"), doc()) else {
        return;
    };
    if let Ok(li) = d.create_element("li") {
        li.set_text_content(Some(text));
        let _ = log.append_child(&li);
        while log.child_element_count() > 30 {
            if let Some(f) = log.first_element_child() {
                f.remove();
            }
        }
        log.set_scroll_top(log.scroll_height());
    }
}

/// Offers `text` as a file download named `name`.
pub(crate) fn download(name: &str, text: &str) -> Result<(), String> {
    let parts = js_sys::Array::of1(&JsValue::from_str(text));
    let opts = web_sys::BlobPropertyBag::new();
    opts.set_type("application/x-ndjson");
    let blob = web_sys::Blob::new_with_str_sequence_and_options(&parts, &opts)
        .map_err(|_| "cannot make a Blob")?;
    let url = web_sys::Url::create_object_url_with_blob(&blob).map_err(|_| "no object URL")?;
    let a: HtmlElement = doc()
        .create_element("a")
        .map_err(|_| "no anchor")?
        .dyn_into()
        .map_err(|_| "no anchor")?;
    let _ = a.set_attribute("href", &url);
    let _ = a.set_attribute("download", name);
    a.click();
    let _ = web_sys::Url::revoke_object_url(&url);
    Ok(())
}

fn fail(msg: &str) {
    web_sys::console::error_1(&msg.into());
    set_attr("status", "data-error", msg);
    set_text("status", &format!("error: {msg}"));
}

pub fn start() {
    let p = params();
    if p.mode == "watch" {
        crate::watch::start(p);
        return;
    }
    if p.mode == "graph" {
        crate::graph_mode::start(p);
        return;
    }
    if p.mode != "solo" {
        if !p.mode.is_empty() {
            set_text(
                "start-note",
                &format!(
                    "Mode \u{201c}{}\u{201d} is not available; modes: solo, watch, graph.",
                    p.mode
                ),
            );
        }
        show("start", true);
        set_text("status", "choose a role and mission");
        return;
    }
    show("start", false);
    show("game", true);
    wasm_bindgen_futures::spawn_local(async move {
        if let Err(e) = run(p).await {
            fail(&e);
        }
    });
}

async fn run(p: Params) -> Result<(), String> {
    let mut config = GridConfig {
        mission: p.mission.clone(),
        ..Default::default()
    };
    // The participant plays agent 0 in its chosen role; teammates take the other two.
    let others: Vec<_> = usar_core::role::Role::ALL
        .into_iter()
        .filter(|&r| r != p.role)
        .collect();
    config.roles = [p.role, others[0], others[1]];
    let mut sim = GridSim::new(config, p.seed).map_err(|e| e.to_string())?;
    let me = 0;
    set_text("role", p.role.name());
    set_attr("role", "data-role", p.role.name());
    set_text("mission", &sim.mission().name.clone());
    let team = match Team::try_new(&sim, AgentParams::default()) {
        Ok(t) => {
            set_text(
                "ai-note",
                "AI teammates: faux-human agents play the other two roles",
            );
            set_attr("ai-note", "data-ai", "agents");
            Some(t)
        }
        Err(e) => {
            set_text(
                "ai-note",
                &format!("AI teammates: not available ({e}); they stand still"),
            );
            set_attr("ai-note", "data-ai", "none");
            None
        }
    };
    let canvas: HtmlCanvasElement = el("view")
        .ok_or("no #view canvas")?
        .dyn_into()
        .map_err(|_| "#view is not a canvas")?;
    let gfx = Gfx::new(canvas).await?;
    let session = match Session::new(
        &sim,
        Some(me),
        &format!("{} (you)", p.role.name()),
        unix_ms(),
    ) {
        Ok(s) => Some(s),
        Err(e) => {
            web_sys::console::error_1(&format!("session log: {e}").into());
            None
        }
    };
    let mut obs = CompactObs::default();
    sim.compact_obs(me, &mut obs);
    let mem = Memory::new(sim.building());
    let a = &sim.agents()[me];
    let prev_pose = (a.cell, a.dir as u8);
    let mut game = Game {
        sim,
        team,
        me,
        obs,
        mem,
        queued: AgentInput::default(),
        clock: Clock::new(STEP_MS, MAX_STEPS_PER_FRAME, p.speed),
        prev_pose,
        boxes_fp: Vec::new(),
        boxes_map: Vec::new(),
        evacuated: [0; 3],
        gfx,
        session,
        markers_shown: usize::MAX,
        labels_for: (0, 0),
        perf: FramePerf::default(),
        drawn: 0,
        scene_key: 1,
        ended_shown: false,
    };
    game.refresh();
    game.hud();
    let game = Rc::new(RefCell::new(game));
    install_keys(game.clone(), p.role.name());
    install_download(
        game.clone(),
        format!("usar-session-{}-seed{}.jsonl", p.mission, p.seed),
    );
    animate(game);
    Ok(())
}

fn install_keys(game: Rc<RefCell<Game>>, me: &'static str) {
    let chat: Option<HtmlInputElement> = el("chat-input").and_then(|e| e.dyn_into().ok());
    let key_game = game.clone();
    let on_key = Closure::<dyn FnMut(KeyboardEvent)>::new(move |ev: KeyboardEvent| {
        // Typing in the chat box (or any text field) never moves the player.
        if let Some(t) = ev.target().and_then(|t| t.dyn_into::<Element>().ok())
            && matches!(t.tag_name().as_str(), "INPUT" | "TEXTAREA" | "SELECT")
        {
            return;
        }
        if ev.ctrl_key() || ev.meta_key() || ev.alt_key() {
            return;
        }
        let code = ev.code();
        let key = match code.strip_prefix("Digit") {
            Some(d) => d.to_string(),
            None => ev.key(),
        };
        match keys::map_key(&key, ev.shift_key()) {
            Some(KeyCommand::Act(input)) => {
                ev.prevent_default();
                let mut g = key_game.borrow_mut();
                g.queued = keys::merge(g.queued, input);
            }
            Some(KeyCommand::FocusChat) => {
                ev.prevent_default();
                if let Some(c) =
                    el("chat-input").and_then(|e| e.dyn_into::<HtmlInputElement>().ok())
                {
                    let _ = c.focus();
                }
            }
            None => {}
        }
    });
    let _ = window().add_event_listener_with_callback("keydown", on_key.as_ref().unchecked_ref());
    on_key.forget();
    if let Some(chat) = chat {
        let input = chat.clone();
        let chat_game = game;
        let on_chat = Closure::<dyn FnMut(KeyboardEvent)>::new(move |ev: KeyboardEvent| {
            ev.stop_propagation();
            match ev.key().as_str() {
                "Enter" => {
                    ev.prevent_default();
                    let text = input.value();
                    let text = text.trim();
                    if !text.is_empty() {
                        chat_line(&format!("{me} (you)"), text);
                        let mut g = chat_game.borrow_mut();
                        let g = &mut *g;
                        if let Some(s) = g.session.as_mut() {
                            s.chat(g.me, &[], text, unix_ms());
                        }
                        // Free text reaches the AI teammates as a message on their board.
                        if let Some(team) = g.team.as_mut() {
                            team.post(
                                &g.sim,
                                g.me,
                                None,
                                MsgKind::Plan {
                                    text: text.to_string(),
                                },
                            );
                            set_attr("chat-input", "data-posted", "team");
                        }
                    }
                    input.set_value("");
                    let _ = input.blur();
                }
                "Escape" => {
                    let _ = input.blur();
                }
                _ => {}
            }
        });
        let _ = chat.add_event_listener_with_callback("keydown", on_chat.as_ref().unchecked_ref());
        on_chat.forget();
    }
}

fn install_download(game: Rc<RefCell<Game>>, name: String) {
    let Some(button) = el("download-log") else {
        return;
    };
    let on_click = Closure::<dyn FnMut()>::new(move || {
        let g = game.borrow();
        let Some(s) = g.session.as_ref() else {
            fail("no session log was recorded");
            return;
        };
        if let Err(e) = download(&name, s.text()) {
            fail(&e);
        }
    });
    let _ = button.add_event_listener_with_callback("click", on_click.as_ref().unchecked_ref());
    on_click.forget();
}

fn animate(game: Rc<RefCell<Game>>) {
    type Cb = Closure<dyn FnMut(f64)>;
    let slot: Rc<RefCell<Option<Cb>>> = Rc::new(RefCell::new(None));
    let next = slot.clone();
    *slot.borrow_mut() = Some(Closure::new(move |t: f64| {
        game.borrow_mut().frame(t);
        if let Some(cb) = next.borrow().as_ref() {
            let _ = window().request_animation_frame(cb.as_ref().unchecked_ref());
        }
    }));
    if let Some(cb) = slot.borrow().as_ref() {
        let _ = window().request_animation_frame(cb.as_ref().unchecked_ref());
    }
}
