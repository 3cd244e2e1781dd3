//! Solo mode (`?mode=solo&role=…&mission=…&seed=…`): the participant plays one
//! role in first person next to the dynamic map; faux-human agents play the
//! other two.
//!
//! Where the simulation is touched: [`Solo::step`] is the one place it
//! advances (the participant's queued input, the AI teammates' inputs and
//! chat, the session log); [`Solo::refresh`], [`Solo::hud`] and [`Solo::draw`]
//! only read the `GridSim` to draw it; [`setup`] creates it, and the chat box
//! posts to the team.

use crate::camera::{self, Mat4};
use crate::dom::{
    self, AI_NOTE, CARRIED, CHAT_INPUT, DOWNLOAD_LOG, END, EVAC_A, EVAC_B, EVAC_C, FINAL_SCORE,
    MARKERS, MISSION, POSE, ROLE, ROOM_LABELS, SCORE,
};
use crate::gfx::Gfx;
use crate::keys::{self, KeyCommand};
use crate::render::{View, Viewport};
use crate::scene::{self, Instance, Memory};
use crate::session::Session;
use crate::shell::{self, Clock, MAX_STEPS_PER_FRAME, Page, Params};
use std::cell::RefCell;
use std::rc::Rc;
use usar_core::agents::{AgentParams, MsgKind, Team};
use usar_core::grid::sim::HZ;
use usar_core::grid::{
    AgentInput, CompactObs, EventKind, GridConfig, GridSim, N_AGENTS, Phase, obs,
};
use usar_core::map::CellIdx;
use usar_core::role::Role;

const STEP_MS: f64 = 1000.0 / HZ as f64;

struct Solo {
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
    /// Bumped whenever the boxes change (the renderer re-uploads them).
    scene_key: u64,
    ended_shown: bool,
}

impl Solo {
    fn pose(&self) -> (CellIdx, u8) {
        let a = &self.sim.agents()[self.me];
        (a.cell, a.dir as u8)
    }

    /// One simulator step: the participant's queued input and the teammates'
    /// inputs go in, their chat goes to the chat log and the session log.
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
                    dom::chat_line(from, &line.text);
                    if line.to.contains(&me) {
                        dom::advisor_line(&format!("{from} asks you: {}", line.text));
                    }
                    if let Some(s) = self.session.as_mut() {
                        s.chat(line.from as usize, &line.to, &line.text, dom::unix_ms());
                    }
                }
            }
        }
        self.prev_pose = self.pose();
        self.sim.step(&inputs);
        if let Some(s) = self.session.as_mut() {
            s.step(&self.sim, &inputs, dom::unix_ms());
            if self.sim.done() {
                s.stop(&self.sim, dom::unix_ms());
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

    /// The first-person camera, between the previous pose and the current one.
    fn camera(&self, aspect: f32) -> Mat4 {
        let t = if self.sim.phase() == Phase::Ended {
            1.0
        } else {
            self.clock.fraction()
        };
        let hfov = (2.0 * self.sim.config().fov.half_angle_deg).to_radians();
        let w = self.sim.building().width;
        camera::follow(w, self.prev_pose, self.pose(), t, hfov, aspect)
    }

    /// Places the room-name labels over the dynamic map (when the canvas size changes).
    fn labels(&mut self) {
        let c = self.gfx.canvas();
        let (cw, ch) = (c.client_width(), c.client_height());
        if (cw, ch) == self.labels_for || cw == 0 || ch == 0 {
            return;
        }
        self.labels_for = (cw, ch);
        let Some(root) = dom::el(ROOM_LABELS) else {
            return;
        };
        root.set_inner_html("");
        let map_w = (cw as f32 * 0.4).floor();
        let b = self.sim.building();
        let m = camera::map_view(b.width as f32, b.height as f32, map_w / ch as f32);
        let d = dom::doc();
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
        dom::set_attr(
            ROOM_LABELS,
            "data-count",
            &root.child_element_count().to_string(),
        );
    }
}

impl Page for Solo {
    fn advance(&mut self, t: f64) -> bool {
        let due = self.clock.due(t, self.sim.phase() != Phase::Ended);
        for _ in 0..due {
            self.step();
        }
        due > 0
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

    fn hud(&mut self) {
        let sim = &self.sim;
        let phase = scene::phase_name(sim);
        let text = format!("{phase} {}", scene::countdown(sim));
        shell::status(phase, sim.step_count(), &text);
        dom::set_text(SCORE, &sim.score().to_string());
        let a = &sim.agents()[self.me];
        let (r, c) = sim.building().row_col(a.cell);
        let dir = ["north", "east", "south", "west"][a.dir as usize];
        dom::set_attr(POSE, "data-cell", &format!("{r},{c}"));
        dom::set_attr(POSE, "data-dir", dir);
        dom::set_text(POSE, &format!("row {r}, col {c}, facing {dir}"));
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
        dom::set_text(CARRIED, &carried);
        let n = sim.marker_cells().len();
        if n != self.markers_shown {
            self.markers_shown = n;
            let mine = sim
                .marker_cells()
                .iter()
                .filter(|&&c| sim.marker_at(c).is_some_and(|(_, p)| p as usize == self.me))
                .count();
            dom::set_attr(MARKERS, "data-count", &n.to_string());
            dom::set_attr(MARKERS, "data-mine", &mine.to_string());
            dom::set_text(MARKERS, &format!("{n} ({mine} yours)"));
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
                dom::set_attr(MARKERS, "data-last-cell", &format!("{r},{col}"));
                dom::set_attr(MARKERS, "data-last-x", &format!("{x:.1}"));
                dom::set_attr(MARKERS, "data-last-y", &format!("{y:.1}"));
            }
        }
        if sim.phase() == Phase::Ended && !self.ended_shown {
            self.ended_shown = true;
            dom::set_text(FINAL_SCORE, &sim.score().to_string());
            let [a, b, c] = self.evacuated;
            dom::set_text(EVAC_A, &a.to_string());
            dom::set_text(EVAC_B, &b.to_string());
            dom::set_text(EVAC_C, &c.to_string());
            if let Some(s) = self.session.as_ref() {
                dom::set_attr(DOWNLOAD_LOG, "data-lines", &s.lines().to_string());
                if let Some(e) = s.error() {
                    dom::set_attr(DOWNLOAD_LOG, "data-error", e);
                }
            }
            dom::show(END, true);
        }
    }

    fn draw(&mut self) -> bool {
        self.labels();
        let Some((cw, ch)) = self.gfx.prepare() else {
            return false;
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
        self.gfx.draw((cw, ch), &views)
    }
}

pub fn start(p: Params) {
    shell::launch(setup(p));
}

async fn setup(p: Params) -> Result<Rc<RefCell<Solo>>, String> {
    let mut config = GridConfig {
        mission: p.mission.clone(),
        ..Default::default()
    };
    // The participant plays agent 0 in its chosen role; teammates take the other two.
    let others: Vec<_> = Role::ALL.into_iter().filter(|&r| r != p.role).collect();
    config.roles = [p.role, others[0], others[1]];
    let mut sim = GridSim::new(config, p.seed).map_err(|e| e.to_string())?;
    let me = 0;
    dom::set_text(ROLE, p.role.name());
    dom::set_attr(ROLE, "data-role", p.role.name());
    dom::set_text(MISSION, &sim.mission().name.clone());
    let team = match Team::try_new(&sim, AgentParams::default()) {
        Ok(t) => {
            dom::set_text(
                AI_NOTE,
                "AI teammates: faux-human agents play the other two roles",
            );
            dom::set_attr(AI_NOTE, "data-ai", "agents");
            Some(t)
        }
        Err(e) => {
            dom::set_text(
                AI_NOTE,
                &format!("AI teammates: not available ({e}); they stand still"),
            );
            dom::set_attr(AI_NOTE, "data-ai", "none");
            None
        }
    };
    let gfx = shell::gfx().await?;
    let session = match Session::new(
        &sim,
        Some(me),
        &format!("{} (you)", p.role.name()),
        dom::unix_ms(),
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
    let mut game = Solo {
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
        scene_key: 1,
        ended_shown: false,
    };
    game.refresh();
    game.hud();
    let game = Rc::new(RefCell::new(game));
    install_keys(&game, p.role.name());
    install_download(
        game.clone(),
        format!("usar-session-{}-seed{}.jsonl", p.mission, p.seed),
    );
    Ok(game)
}

/// Game keys on the window (queued for the next step), and the chat box.
fn install_keys(game: &Rc<RefCell<Solo>>, me: &'static str) {
    let key_game = game.clone();
    dom::on_keydown(&dom::window(), move |ev| {
        // Typing in the chat box (or any text field) never moves the player.
        if dom::in_text_field(&ev) {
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
                if let Some(c) = dom::input(CHAT_INPUT) {
                    let _ = c.focus();
                }
            }
            None => {}
        }
    });
    let Some(chat) = dom::input(CHAT_INPUT) else {
        return;
    };
    let input = chat.clone();
    let chat_game = game.clone();
    dom::on_keydown(&chat, move |ev| {
        ev.stop_propagation();
        match ev.key().as_str() {
            "Enter" => {
                ev.prevent_default();
                let text = input.value();
                let text = text.trim();
                if !text.is_empty() {
                    dom::chat_line(&format!("{me} (you)"), text);
                    let mut g = chat_game.borrow_mut();
                    let g = &mut *g;
                    if let Some(s) = g.session.as_mut() {
                        s.chat(g.me, &[], text, dom::unix_ms());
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
                        dom::set_attr(CHAT_INPUT, "data-posted", "team");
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
}

/// The end screen's button downloads the session log.
fn install_download(game: Rc<RefCell<Solo>>, name: String) {
    dom::on(DOWNLOAD_LOG, "click", move |_| {
        let g = game.borrow();
        let Some(s) = g.session.as_ref() else {
            shell::fail("no session log was recorded");
            return;
        };
        if let Err(e) = dom::download(&name, s.text()) {
            shell::fail(&e);
        }
    });
}
