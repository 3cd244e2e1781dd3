//! A participant's screen, written once for the solo page (frames from its
//! own `Trial`) and the hosted play page (frames from a server): the
//! first-person view and the dynamic map on the canvas, the room labels, the
//! HUD, the marker readout, the chat and advisor lines, the end screen and
//! the game keys.
//!
//! Everything here is drawn from the participant's latest [`PlayerFrame`],
//! the [`Memory`] of their earlier frames and the public building plan;
//! nothing reads a simulator, which is what lets a page with no simulator at
//! all use it. The frame is passed in, not held, so each page keeps its
//! frame where its source puts it.

use crate::camera;
use crate::dom::{
    self, CARRIED, CHAT_INPUT, END, EVAC_A, EVAC_B, EVAC_C, FINAL_SCORE, MARKERS, POSE,
    ROOM_LABELS, SCORE, STATUS,
};
use crate::gfx::Gfx;
use crate::hud::Hud;
use crate::keys::{self, KeyCommand};
use crate::render::{View, Viewport};
use crate::scene::{self, Instance, Memory};
use usar_core::grid::{AgentInput, GridConfig, N_AGENTS, Phase};
use usar_core::map::Building;
use usar_core::role::Role;
use usar_core::trial::PlayerFrame;

/// What a participant's screen keeps between frames.
#[derive(Debug)]
pub struct Participant {
    pub mem: Memory,
    /// The building plan (public).
    pub plan: Building,
    /// Horizontal field of view of the first-person camera (radians).
    hfov: f32,
    boxes_fp: Vec<Instance>,
    boxes_map: Vec<Instance>,
    /// Markers and blackout as last written to `#markers`.
    markers_shown: Option<(usize, usize, bool)>,
    labels_for: (i32, i32),
    /// Bumped whenever the boxes change (the renderer re-uploads them).
    scene_key: u64,
    ended_shown: bool,
}

impl Participant {
    /// The screen for the plan `plan`, the seats' roles `roles` and the
    /// default field of view.
    pub fn new(plan: Building, roles: [Role; N_AGENTS]) -> Participant {
        let hfov = (2.0 * GridConfig::default().fov.half_angle_deg).to_radians();
        Participant::with_fov(plan, roles, hfov)
    }

    /// The screen with a first-person camera of `hfov` radians.
    pub fn with_fov(plan: Building, roles: [Role; N_AGENTS], hfov: f32) -> Participant {
        Participant {
            mem: Memory::new(&plan, roles),
            plan,
            hfov,
            boxes_fp: Vec::new(),
            boxes_map: Vec::new(),
            markers_shown: None,
            labels_for: (0, 0),
            scene_key: 1,
            ended_shown: false,
        }
    }

    /// Takes in the next frame (memory of what is seen, the pose).
    pub fn observe(&mut self, f: &PlayerFrame) {
        self.mem.update(f);
    }

    /// Rebuilds both views' boxes from the frame and the memory.
    pub fn refresh(&mut self, f: &PlayerFrame) {
        self.scene_key += 1;
        scene::first_person(&self.mem, f, &mut self.boxes_fp);
        scene::map(&self.plan, &self.mem, f, &mut self.boxes_map);
    }

    /// Writes the HUD of frame `f` (score, pose, carried, markers) and
    /// returns it; the page writes the status line (`shell::status`).
    pub fn hud(&mut self, f: &PlayerFrame, gfx: &Gfx) -> Hud {
        let hud = Hud::from_frame(f, &self.plan);
        dom::set_attr(STATUS, "data-blackout", &hud.blackout.to_string());
        dom::set_text(SCORE, &hud.score.to_string());
        let (r, c) = hud.row_col;
        dom::set_attr(POSE, "data-cell", &format!("{r},{c}"));
        dom::set_attr(POSE, "data-dir", hud.dir);
        dom::set_text(POSE, &format!("row {r}, col {c}, facing {}", hud.dir));
        dom::set_text(CARRIED, hud.carried);
        self.markers(&hud, gfx);
        hud
    }

    /// Shows the end screen with `score` and the evacuations `[a, b, c]`
    /// once; true the first time.
    pub fn show_end(&mut self, score: u32, evacuated: [u32; 3]) -> bool {
        if self.ended_shown {
            return false;
        }
        self.ended_shown = true;
        dom::set_text(FINAL_SCORE, &score.to_string());
        let [a, b, c] = evacuated;
        dom::set_text(EVAC_A, &a.to_string());
        dom::set_text(EVAC_B, &b.to_string());
        dom::set_text(EVAC_C, &c.to_string());
        dom::show(END, true);
        true
    }

    /// The first-person camera, `t` (0..=1) of the way from the previous
    /// pose to the current one.
    fn camera(&self, f: &PlayerFrame, t: f32, aspect: f32) -> camera::Mat4 {
        let t = if f.phase == Phase::Ended { 1.0 } else { t };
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
    fn labels(&mut self, gfx: &Gfx) {
        let c = gfx.canvas();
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
    fn markers(&mut self, hud: &Hud, gfx: &Gfx) {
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
            let canvas = gfx.canvas();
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

    /// Draws the dynamic map (left 40%) and the first-person view of frame
    /// `f`, the camera `t` (0..=1) of the way into the step; true if a frame
    /// was presented.
    pub fn draw(&mut self, f: &PlayerFrame, gfx: &mut Gfx, t: f32) -> bool {
        self.labels(gfx);
        let Some((cw, ch)) = gfx.prepare() else {
            return false;
        };
        let (w, h) = (cw as f32, ch as f32);
        let (map_vp, map_w) = self.map_projection(w, h);
        let fp_vp = self.camera(f, t, (w - map_w) / h);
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
        gfx.draw((cw, ch), &views)
    }
}

/// Shows the chat and interventions of frame `f`: every chat line (but the
/// participant's own when `skip_own` names their id, for a page that showed
/// them when sent), named by `name_of`; lines addressed to `me` also go to
/// the advisor panel.
pub fn show_messages(f: &PlayerFrame, me: &str, skip_own: bool, name_of: impl Fn(&str) -> String) {
    for line in &f.chat {
        if skip_own && line.sender == me {
            continue;
        }
        let from = name_of(&line.sender);
        dom::chat_line(&from, &line.text);
        if line.addressees.iter().any(|a| a == me) {
            dom::advisor_line(&format!("{from} asks you: {}", line.text));
        }
    }
    // A frame carries only the interventions given to this participant:
    // what an advisor held back reaches the log, never a frame.
    for i in &f.interventions {
        dom::intervention_line(&i.mission_timer, &i.kind, &i.content);
    }
}

/// The game keys on the window and the chat box: `on_input` gets each key's
/// input (typing in a text field never moves the player), `on_chat` each
/// line entered in the chat box (trimmed, not empty).
pub fn install_keys(
    on_input: impl FnMut(AgentInput) + 'static,
    on_chat: impl FnMut(&str) + 'static,
) {
    let mut on_input = on_input;
    dom::on_keydown(&dom::window(), move |ev| {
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
                on_input(input);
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
    let mut on_chat = on_chat;
    dom::on_keydown(&chat, move |ev| {
        ev.stop_propagation();
        match ev.key().as_str() {
            "Enter" => {
                ev.prevent_default();
                let text = input.value();
                let text = text.trim();
                if !text.is_empty() {
                    on_chat(text);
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
