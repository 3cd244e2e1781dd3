//! Solo mode (`?mode=solo&role=…&mission=…&seed=…`): the participant plays one
//! role in first person next to the dynamic map; faux-human agents play the
//! other two.
//!
//! The page runs a [`Trial`] with the participant in seat 0 and planning
//! agents in the others: stepping, the AI teammates, chat routing and the
//! session log all go through it ([`Solo::tick`]). What the page shows comes
//! from the participant's [`PlayerFrame`] of each tick, the page's
//! [`Memory`] of earlier frames, and the public plan (building, mission name,
//! the seats' roles) taken from the catalog at set-up; the page never reads
//! the simulator, so a page fed frames by a server could draw the same way.

use crate::camera;
use crate::dom::{
    self, AI_NOTE, CARRIED, CHAT_INPUT, DOWNLOAD_LOG, END, EVAC_A, EVAC_B, EVAC_C, FINAL_SCORE,
    MARKERS, MISSION, POSE, ROLE, ROOM_LABELS, SCORE, STATUS,
};
use crate::gfx::Gfx;
use crate::hud::Hud;
use crate::keys::{self, KeyCommand};
use crate::render::{View, Viewport};
use crate::scene::{self, Instance, Memory};
use crate::session::{self, Session};
use crate::shell::{self, Clock, MAX_STEPS_PER_FRAME, Page, Params};
use std::cell::RefCell;
use std::rc::Rc;
use usar_core::catalog::Catalog;
use usar_core::grid::{AgentInput, GridConfig, HZ, N_AGENTS, Phase};
use usar_core::map::Building;
use usar_core::role::Role;
use usar_core::trial::{PlayerFrame, Seat, Trial, TrialConfig, TrialError};

const STEP_MS: f64 = 1000.0 / HZ as f64;
/// The participant's seat.
const ME: usize = 0;

struct Solo {
    trial: Trial,
    /// The participant's frame of the latest tick.
    frame: PlayerFrame,
    mem: Memory,
    /// The building plan (public).
    plan: Building,
    /// Horizontal field of view of the first-person camera (radians).
    hfov: f32,
    /// Chat names of the seats' participant ids (the roster is public).
    names: Vec<(String, String)>,
    /// The participant's input for the next tick (keys pressed since the last).
    queued: Option<AgentInput>,
    clock: Clock,
    boxes_fp: Vec<Instance>,
    boxes_map: Vec<Instance>,
    session: Session,
    /// Markers and blackout as last written to `#markers`.
    markers_shown: Option<(usize, usize, bool)>,
    labels_for: (i32, i32),
    gfx: Gfx,
    /// Bumped whenever the boxes change (the renderer re-uploads them).
    scene_key: u64,
    ended_shown: bool,
}

impl Solo {
    /// The chat name of participant `id`.
    fn name_of<'a>(&'a self, id: &'a str) -> &'a str {
        self.names
            .iter()
            .find(|(pid, _)| pid == id)
            .map_or(id, |(_, n)| n.as_str())
    }

    /// One tick of the trial with the participant's queued input; the
    /// participant's new frame is taken in.
    fn tick(&mut self) {
        let mut human = [None; N_AGENTS];
        human[ME] = self.queued.take();
        match self.trial.step(&human, dom::unix_ms()) {
            Ok(report) => self.session.extend(&report.lines),
            Err(TrialError::Ended) => return,
            // The tick may have happened with its log lines lost: keep going,
            // the download carries the error.
            Err(e) => self.session.failed(&e),
        }
        if let Err(e) = self.trial.frame_into(ME, &mut self.frame) {
            shell::fail(&e.to_string());
            return;
        }
        self.observe();
    }

    /// Takes in the latest frame: memory, chat, interventions.
    fn observe(&mut self) {
        self.mem.update(&self.frame);
        let me = &self.trial.players()[ME].participant_id;
        for line in &self.frame.chat {
            // The participant's own lines were shown when sent.
            if &line.sender == me {
                continue;
            }
            let from = self.name_of(&line.sender);
            dom::chat_line(from, &line.text);
            if line.addressees.contains(me) {
                dom::advisor_line(&format!("{from} asks you: {}", line.text));
            }
        }
        for i in &self.frame.interventions {
            dom::advisor_line(&i.content);
        }
    }

    /// The first-person camera, between the previous pose and the current one.
    fn camera(&self, aspect: f32) -> camera::Mat4 {
        let t = if self.frame.phase == Phase::Ended {
            1.0
        } else {
            self.clock.fraction()
        };
        let w = self.plan.width;
        camera::follow(w, self.mem.prev_pose, self.mem.pose, t, self.hfov, aspect)
    }

    /// The dynamic map's projection on a canvas of CSS size `(cw, ch)` and the
    /// map's width.
    fn map_projection(&self, cw: f32, ch: f32) -> (camera::Mat4, f32) {
        let map_w = (cw * 0.4).floor();
        let b = &self.plan;
        let m = camera::map_view(b.width as f32, b.height as f32, map_w / ch);
        (m, map_w)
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
        let (m, map_w) = self.map_projection(cw as f32, ch as f32);
        let d = dom::doc();
        for (name, x, z) in scene::room_labels(&self.plan) {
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

    /// `#markers`: the frame's marker counts, and where the newest own marker
    /// is drawn on the map (CSS pixels in the canvas).
    fn markers(&mut self, hud: &Hud) {
        let shown = (hud.markers, hud.mine, hud.blackout);
        if self.markers_shown == Some(shown) {
            return;
        }
        self.markers_shown = Some(shown);
        dom::set_attr(MARKERS, "data-count", &hud.markers.to_string());
        dom::set_attr(MARKERS, "data-mine", &hud.mine.to_string());
        dom::set_attr(MARKERS, "data-blackout", &hud.blackout.to_string());
        dom::set_text(MARKERS, &hud.markers_text());
        if let Some(c) = hud.newest_mine {
            let canvas = self.gfx.canvas();
            let (cw, ch) = (canvas.client_width() as f32, canvas.client_height() as f32);
            let (m, map_w) = self.map_projection(cw, ch);
            let (r, col) = self.plan.row_col(c);
            let [nx, ny] = camera::project(&m, [col as f32 + 0.5, 0.2, r as f32 + 0.5]);
            let x = (nx + 1.0) / 2.0 * map_w;
            let y = (1.0 - ny) / 2.0 * ch;
            dom::set_attr(MARKERS, "data-last-cell", &format!("{r},{col}"));
            dom::set_attr(MARKERS, "data-last-x", &format!("{x:.1}"));
            dom::set_attr(MARKERS, "data-last-y", &format!("{y:.1}"));
        }
    }
}

impl Page for Solo {
    fn advance(&mut self, t: f64) -> bool {
        let due = self.clock.due(t, !self.trial.stopped());
        for _ in 0..due {
            if self.trial.stopped() {
                break;
            }
            self.tick();
        }
        due > 0
    }

    fn refresh(&mut self) {
        self.scene_key += 1;
        scene::first_person(&self.mem, &self.frame, &mut self.boxes_fp);
        scene::map(&self.plan, &self.mem, &self.frame, &mut self.boxes_map);
    }

    fn hud(&mut self) {
        let hud = Hud::from_frame(&self.frame, &self.plan);
        shell::status(hud.phase, hud.step, &hud.status);
        dom::set_attr(STATUS, "data-blackout", &hud.blackout.to_string());
        dom::set_text(SCORE, &hud.score.to_string());
        let (r, c) = hud.row_col;
        dom::set_attr(POSE, "data-cell", &format!("{r},{c}"));
        dom::set_attr(POSE, "data-dir", hud.dir);
        dom::set_text(POSE, &format!("row {r}, col {c}, facing {}", hud.dir));
        dom::set_text(CARRIED, hud.carried);
        self.markers(&hud);
        if hud.ended() && !self.ended_shown {
            self.ended_shown = true;
            dom::set_text(FINAL_SCORE, &hud.score.to_string());
            let [a, b, c] = hud.evacuated;
            dom::set_text(EVAC_A, &a.to_string());
            dom::set_text(EVAC_B, &b.to_string());
            dom::set_text(EVAC_C, &c.to_string());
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
        self.labels();
        let Some((cw, ch)) = self.gfx.prepare() else {
            return false;
        };
        let (w, h) = (cw as f32, ch as f32);
        let (map_vp, map_w) = self.map_projection(w, h);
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
    // The participant plays seat 0 in its chosen role; teammates take the other two.
    let others: Vec<_> = Role::ALL.into_iter().filter(|&r| r != p.role).collect();
    config.roles = [p.role, others[0], others[1]];
    // The public part of the mission: the plan and the mission's name.
    let plan = Catalog::shared()
        .plan(&config.mission, &config.region)
        .map_err(|e| e.to_string())?;
    let hfov = (2.0 * config.fov.half_angle_deg).to_radians();
    let roles = config.roles;
    let me_name = format!("{} (you)", p.role.name());
    let seats = [Seat::human(me_name.clone()), Seat::Planner, Seat::Planner];
    let log = session::log_spec("web", &p.mission, p.seed, dom::unix_ms());
    let mut trial = Trial::new(TrialConfig::new(config, p.seed, seats).logged(log))
        .map_err(|e| e.to_string())?;
    dom::set_text(ROLE, p.role.name());
    dom::set_attr(ROLE, "data-role", p.role.name());
    dom::set_text(MISSION, &plan.mission_name);
    dom::set_text(
        AI_NOTE,
        "AI teammates: faux-human agents play the other two roles",
    );
    dom::set_attr(AI_NOTE, "data-ai", "agents");
    let gfx = shell::gfx().await?;
    let mut session = Session::new();
    session.extend(&trial.take_lines());
    let names = trial
        .players()
        .iter()
        .zip(roles)
        .enumerate()
        .map(|(i, (p, role))| {
            let name = if i == ME {
                me_name.clone()
            } else {
                role.name().to_string()
            };
            (p.participant_id.clone(), name)
        })
        .collect();
    let frame = trial.frame(ME).map_err(|e| e.to_string())?;
    let mem = Memory::new(&plan.building, roles);
    let mut game = Solo {
        trial,
        frame,
        mem,
        plan: plan.building,
        hfov,
        names,
        queued: None,
        clock: Clock::new(STEP_MS, MAX_STEPS_PER_FRAME, p.speed),
        boxes_fp: Vec::new(),
        boxes_map: Vec::new(),
        session,
        markers_shown: None,
        labels_for: (0, 0),
        gfx,
        scene_key: 1,
        ended_shown: false,
    };
    game.observe();
    game.refresh();
    game.hud();
    let game = Rc::new(RefCell::new(game));
    install_keys(&game);
    install_download(
        game.clone(),
        format!("usar-session-{}-seed{}.jsonl", p.mission, p.seed),
    );
    Ok(game)
}

/// Game keys on the window (queued for the next tick), and the chat box.
fn install_keys(game: &Rc<RefCell<Solo>>) {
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
                g.queued = Some(keys::merge(g.queued.unwrap_or_default(), input));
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
                    let mut g = chat_game.borrow_mut();
                    // To everyone: logged now, and posted on the AI
                    // teammates' message board.
                    match g.trial.chat(ME, &[], text, dom::unix_ms()) {
                        Ok(()) => {
                            let g = &mut *g;
                            g.session.extend(&g.trial.take_lines());
                            let me = g.names[ME].1.clone();
                            dom::chat_line(&me, text);
                            dom::set_attr(CHAT_INPUT, "data-posted", "team");
                        }
                        Err(e) => dom::advisor_line(&format!("chat not sent: {e}")),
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
        if g.session.lines() == 0 {
            shell::fail("no session log was recorded");
            return;
        }
        if let Err(e) = dom::download(&name, g.session.text()) {
            shell::fail(&e);
        }
    });
}
