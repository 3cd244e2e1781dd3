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

use crate::audio::Beeper;
use crate::camera;
use crate::dom::{
    self, CARRIED, CHAT_INPUT, CUE, END, EVAC_A, EVAC_B, EVAC_C, EVACUATED, FINAL_SCORE, FP_LABELS,
    GAME, HELP_TOGGLE, KEYS, MAP_NOTES, MARKERS, POSE, ROLE_CARD, ROOM_LABELS, SCORE, STATUS,
    TARGET,
};
use crate::gfx::Gfx;
use crate::hud::{self, Hud};
use crate::keys::{self, KeyCommand};
use crate::render::{View, Viewport};
use crate::scene::{self, Instance, Memory, Palette};
use crate::target::{self, Outcome, Rules, Target};
use std::cell::Cell;
use std::rc::Rc;
use usar_core::grid::layout::{AGENT, object};
use usar_core::grid::{AgentInput, GridConfig, N_AGENTS, OwnEvent, Phase};
use usar_core::map::{Building, CellIdx};
use usar_core::role::Role;
use usar_core::trial::PlayerFrame;

/// Share of the canvas width the dynamic map takes (the left part).
const MAP_SHARE: f32 = 0.4;
/// Share of the canvas height the dynamic map takes (the side panel is below).
const MAP_HEIGHT_SHARE: f32 = 0.58;
/// How long a refusal stays on the target line (steps).
const REFUSAL_STEPS: u32 = 8;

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
    /// Canvas size, zoom and centre the room labels were laid out for.
    labels_for: (i32, i32, u32, (i32, i32)),
    /// Bumped whenever the boxes change (the renderer re-uploads them).
    scene_key: u64,
    ended_shown: bool,
    /// The mission's public rules (for the target line).
    pub rules: Rules,
    /// The mission's victims per type, when the page knows them (public).
    pub totals: Option<[u32; 3]>,
    /// The map's zoom (1: the whole building), changed by the mouse wheel.
    zoom: Rc<Cell<f32>>,
    /// The last refusal and the step it happened at.
    refusal: Option<(String, u32)>,
    /// The step whose signal readings were last played.
    signal_step: Option<u32>,
    cue_until: u32,
    beeper: Option<Beeper>,
    /// What the last `#target` and overlay writes were (skip unchanged ones).
    target_shown: String,
    target_xy: String,
    fp_labels_shown: String,
    notes_step: Option<u32>,
    role_card_shown: bool,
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
            labels_for: (0, 0, 0, (0, 0)),
            scene_key: 1,
            ended_shown: false,
            rules: Rules::default(),
            totals: None,
            zoom: Rc::new(Cell::new(1.0)),
            refusal: None,
            signal_step: None,
            cue_until: 0,
            beeper: None,
            target_shown: String::new(),
            target_xy: String::new(),
            fp_labels_shown: String::new(),
            notes_step: None,
            role_card_shown: false,
        }
    }

    /// Draws with `palette` (and styles the HUD's role colours to match).
    pub fn set_palette(&mut self, palette: Palette) {
        self.mem.palette = palette;
        if palette == Palette::ColourBlind {
            dom::add_class(GAME, "palette-cb");
        } else {
            dom::remove_class(GAME, "palette-cb");
        }
    }

    /// Sound for the signal beeps (unlocked by the participant's first
    /// key press or click), the map's mouse-wheel zoom and the help key.
    pub fn install_input(&mut self) {
        self.beeper = Some(Beeper::install());
        let zoom = self.zoom.clone();
        let cb = wasm_bindgen::closure::Closure::<dyn FnMut(web_sys::WheelEvent)>::new(
            move |ev: web_sys::WheelEvent| {
                let on_map = dom::el(dom::VIEW).is_some_and(|c| {
                    let r = c.get_bounding_client_rect();
                    let (x, y) = (
                        ev.client_x() as f64 - r.left(),
                        ev.client_y() as f64 - r.top(),
                    );
                    x >= 0.0
                        && x < r.width() * MAP_SHARE as f64
                        && y >= 0.0
                        && y < r.height() * MAP_HEIGHT_SHARE as f64
                });
                if !on_map {
                    return;
                }
                ev.prevent_default();
                let step = if ev.delta_y() < 0.0 { 1.25 } else { 0.8 };
                zoom.set((zoom.get() * step).clamp(1.0, 8.0));
                dom::set_attr(dom::VIEW, "data-zoom", &format!("{:.2}", zoom.get()));
            },
        );
        use wasm_bindgen::JsCast;
        // On the game's element, not the window: a wheel listener on the
        // window is passive, and could not keep the page from scrolling.
        if let Some(game) = dom::el(GAME) {
            let _ = game.add_event_listener_with_callback("wheel", cb.as_ref().unchecked_ref());
        }
        cb.forget();
        dom::on(HELP_TOGGLE, "click", |_| toggle_help());
        dom::on_keydown(&dom::window(), |ev| {
            if dom::in_text_field(&ev) || ev.ctrl_key() || ev.meta_key() || ev.alt_key() {
                return;
            }
            if matches!(ev.key().as_str(), "h" | "H" | "?") {
                toggle_help();
            }
        });
    }

    /// Shares the sound and the map's zoom of `old` (whose input handlers
    /// [`Participant::install_input`] installed), for a new view of the
    /// same page.
    pub fn adopt_input(&mut self, old: &Participant) {
        self.beeper = old.beeper.clone();
        self.zoom = old.zoom.clone();
    }

    /// Takes in the next frame (memory of what is seen, the pose).
    pub fn observe(&mut self, f: &PlayerFrame) {
        self.mem.update(f);
        if let Some(r) = target::refusal(f) {
            self.refusal = Some((r, f.step));
        }
        self.signals(f);
    }

    /// The frame's signal readings: beeps (one regular, two critical) and
    /// the on-screen cue, once per step.
    fn signals(&mut self, f: &PlayerFrame) {
        if self.signal_step == Some(f.step) {
            return;
        }
        self.signal_step = Some(f.step);
        for e in &f.events {
            if let OwnEvent::Signal { rooms, result, .. } = e {
                let (n, name, text) = hud::signal_cue(*result, rooms, &self.plan);
                if let Some(b) = &self.beeper {
                    b.beep(n);
                }
                dom::set_text(CUE, &text);
                dom::set_attr(CUE, "data-beeps", &n.to_string());
                dom::set_attr(CUE, "data-result", name);
                dom::set_attr(CUE, "data-step", &f.step.to_string());
                dom::show(CUE, true);
                self.cue_until = f.step + 12;
            }
        }
        if self.cue_until != 0 && f.step > self.cue_until {
            self.cue_until = 0;
            dom::show(CUE, false);
        }
    }

    /// `#target`: what is in front, what Space and E would do, and why the
    /// last action did nothing (for a few steps after it).
    fn target_line(&mut self, f: &PlayerFrame) {
        let t: Target = target::target(f, &self.plan, &self.rules);
        let refusal = self
            .refusal
            .as_ref()
            .filter(|(_, at)| f.step <= at + REFUSAL_STEPS)
            .map(|(r, _)| r.clone());
        let key = format!("{}|{:?}", t.text(), refusal);
        if key == self.target_shown {
            return;
        }
        self.target_shown = key;
        let Some(el) = dom::el(TARGET) else { return };
        el.set_text_content(None);
        let d = dom::doc();
        let class = |o: Outcome| match o {
            Outcome::Acts => "act",
            Outcome::Refused(_) => "no",
            Outcome::Depends => "depends",
        };
        let name = |o: Outcome| match o {
            Outcome::Acts => "acts",
            Outcome::Refused(_) => "refused",
            Outcome::Depends => "depends",
        };
        let parts = [
            ("what", t.what.clone()),
            (class(t.space.0), format!(" · {}", t.space.1)),
            (class(t.e.0), format!(" · {}", t.e.1)),
        ];
        for (c, text) in parts.iter().chain(
            refusal
                .iter()
                .map(|r| ("refusal", r.clone()))
                .collect::<Vec<_>>()
                .iter(),
        ) {
            if let Ok(span) = d.create_element("span") {
                let _ = span.set_attribute("class", c);
                span.set_text_content(Some(text));
                let _ = el.append_child(&span);
            }
        }
        let _ = el.set_attribute("data-object", t.object);
        let _ = el.set_attribute("data-space", name(t.space.0));
        let _ = el.set_attribute("data-e", name(t.e.0));
        let _ = el.set_attribute("data-refusal", refusal.as_deref().unwrap_or(""));
        let _ = el.set_attribute("data-text", &t.text());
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
        let [a, b, c] = hud.evacuated;
        dom::set_text(EVACUATED, &hud::evacuated_text(hud.evacuated, self.totals));
        dom::set_attr(EVACUATED, "data-a", &a.to_string());
        dom::set_attr(EVACUATED, "data-b", &b.to_string());
        dom::set_attr(EVACUATED, "data-c", &c.to_string());
        if !self.role_card_shown {
            self.role_card_shown = true;
            if let Some(card) = dom::el(ROLE_CARD) {
                card.set_text_content(None);
                let d = dom::doc();
                if let (Ok(b), Ok(rest)) = (d.create_element("b"), d.create_element("span")) {
                    b.set_text_content(Some(&format!("You are the {}", f.role.name())));
                    rest.set_text_content(Some(&format!(": {}", hud::role_card(f.role))));
                    let _ = card.append_child(&b);
                    let _ = card.append_child(&rest);
                }
                let _ = card.set_attribute("data-role", f.role.name());
            }
        }
        self.target_line(f);
        self.markers(&hud, gfx);
        self.map_notes(f, gfx);
        hud
    }

    /// `#map-notes`: each victim seen earlier and out of view now, with how
    /// long ago it was seen (rewritten once a second).
    fn map_notes(&mut self, f: &PlayerFrame, gfx: &Gfx) {
        let second = f.step / usar_core::grid::HZ;
        if self.notes_step == Some(second) {
            return;
        }
        self.notes_step = Some(second);
        let Some(root) = dom::el(MAP_NOTES) else {
            return;
        };
        root.set_text_content(None);
        let c = gfx.canvas();
        let (cw, ch) = (c.client_width() as f32, c.client_height() as f32);
        let (m, map_w, map_h) = self.map_projection(cw, ch);
        let d = dom::doc();
        let mut n = 0;
        for (k, l) in self.mem.last.iter().enumerate() {
            if l[0] != object::VICTIM || self.mem.in_view[k] {
                continue;
            }
            let (r, col) = self.plan.row_col(k as CellIdx);
            let Some((x, y)) = camera::to_screen(
                &m,
                [col as f32 + 0.5, 0.3, r as f32 + 0.5],
                (0.0, 0.0, map_w, map_h),
            ) else {
                continue;
            };
            if x < 0.0 || y < 0.0 || x > map_w || y > map_h {
                continue;
            }
            let ago = f.step.saturating_sub(self.mem.seen_step[k]) / usar_core::grid::HZ;
            let text = if ago < 60 {
                format!("{ago}s ago")
            } else {
                format!("{}m ago", ago / 60)
            };
            if let Ok(span) = d.create_element("span") {
                span.set_text_content(Some(&text));
                let _ = span.set_attribute("style", &format!("left:{x:.0}px;top:{y:.0}px"));
                let _ = root.append_child(&span);
                n += 1;
            }
        }
        dom::set_attr(MAP_NOTES, "data-count", &n.to_string());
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

    /// Where the world point `p` is drawn in the first-person view at the
    /// end of the step (CSS pixels in the canvas), if in front of the eye.
    pub fn fp_point(&self, f: &PlayerFrame, gfx: &Gfx, p: [f32; 3]) -> Option<(f32, f32)> {
        let c = gfx.canvas();
        let (cw, ch) = (c.client_width() as f32, c.client_height() as f32);
        let x0 = (cw * MAP_SHARE).floor();
        let m = self.camera(f, 1.0, (cw - x0) / ch.max(1.0));
        camera::to_screen(&m, p, (x0, 0.0, cw - x0, ch))
    }

    /// A hash of both views' boxes as last built (FNV-1a over the bits of
    /// their floats): equal scenes have equal hashes.
    pub fn scene_hash(&self) -> u64 {
        scene::instances_hash(self.boxes_fp.iter().chain(&self.boxes_map))
    }

    /// The first-person camera, `t` (0..=1) of the way from the previous
    /// pose to the current one.
    fn camera(&self, f: &PlayerFrame, t: f32, aspect: f32) -> camera::Mat4 {
        let t = if f.phase == Phase::Ended { 1.0 } else { t };
        let w = self.plan.width;
        camera::follow(w, self.mem.prev_pose, self.mem.pose, t, self.hfov, aspect)
    }

    /// The dynamic map's projection on a canvas of CSS (or physical) size
    /// `(cw, ch)`, and the map's width and height there: the whole building
    /// at zoom 1, else a part of it centred on the participant.
    fn map_projection(&self, cw: f32, ch: f32) -> (camera::Mat4, f32, f32) {
        let map_w = (cw * MAP_SHARE).floor();
        let map_h = (ch * MAP_HEIGHT_SHARE).floor().max(1.0);
        let b = &self.plan;
        let (bw, bh) = (b.width as f32, b.height as f32);
        let zoom = self.zoom.get();
        let aspect = map_w / map_h;
        if zoom <= 1.0 {
            return (camera::map_view(bw, bh, aspect), map_w, map_h);
        }
        let (r, c) = b.row_col(self.mem.pose.0);
        let (w, h) = (bw / zoom, bh / zoom);
        let x0 = (c as f32 + 0.5 - w / 2.0).clamp(0.0, bw - w);
        let z0 = (r as f32 + 0.5 - h / 2.0).clamp(0.0, bh - h);
        (camera::map_view_rect(x0, z0, w, h, aspect), map_w, map_h)
    }

    /// Places the room-name labels over the dynamic map (when the canvas size changes).
    fn labels(&mut self, gfx: &Gfx) {
        let c = gfx.canvas();
        let (cw, ch) = (c.client_width(), c.client_height());
        let zoom = self.zoom.get();
        let centre = if zoom > 1.0 {
            let (r, c) = self.plan.row_col(self.mem.pose.0);
            (r as i32, c as i32)
        } else {
            (0, 0)
        };
        let key = (cw, ch, (zoom * 100.0) as u32, centre);
        if key == self.labels_for || cw == 0 || ch == 0 {
            return;
        }
        self.labels_for = key;
        // The victims' notes follow the map.
        self.notes_step = None;
        let Some(root) = dom::el(ROOM_LABELS) else {
            return;
        };
        root.set_inner_html("");
        let (m, map_w, map_h) = self.map_projection(cw as f32, ch as f32);
        let d = dom::doc();
        for (name, x, z) in scene::room_labels(&self.plan) {
            let [nx, ny] = camera::project(&m, [x, 0.5, z]);
            let px = (nx + 1.0) / 2.0 * map_w;
            let py = (1.0 - ny) / 2.0 * map_h;
            if !(0.0..=map_w).contains(&px) || !(0.0..=map_h).contains(&py) {
                continue;
            }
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
            let (m, map_w, map_h) = self.map_projection(cw, ch);
            let (r, col) = self.plan.row_col(c);
            let [nx, ny] = camera::project(&m, [col as f32 + 0.5, 0.2, r as f32 + 0.5]);
            let x = (nx + 1.0) / 2.0 * map_w;
            let y = (1.0 - ny) / 2.0 * map_h;
            dom::set_attr(MARKERS, "data-last-cell", &format!("{r},{col}"));
            dom::set_attr(MARKERS, "data-last-x", &format!("{x:.1}"));
            dom::set_attr(MARKERS, "data-last-y", &format!("{y:.1}"));
        }
    }

    /// Draws the dynamic map (left 40%, top) and the first-person view of
    /// frame `f`, the camera `t` (0..=1) of the way into the step; true if a
    /// frame was presented.
    pub fn draw(&mut self, f: &PlayerFrame, gfx: &mut Gfx, t: f32) -> bool {
        self.labels(gfx);
        let Some((cw, ch)) = gfx.prepare() else {
            return false;
        };
        let (w, h) = (cw as f32, ch as f32);
        let (map_vp, map_w, map_h) = self.map_projection(w, h);
        let fp_aspect = (w - map_w) / h;
        let fp_vp = self.camera(f, t, fp_aspect);
        self.overlays(f, &fp_vp, gfx);
        let views = [
            View {
                viewport: Viewport {
                    x: 0.0,
                    y: 0.0,
                    w: map_w,
                    h: map_h,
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

    /// Over the first-person view: the teammates' role names above their
    /// heads, and where the cell in front is drawn (`#target[data-x, data-y]`).
    fn overlays(&mut self, f: &PlayerFrame, m: &camera::Mat4, gfx: &Gfx) {
        let c = gfx.canvas();
        let (cw, ch) = (c.client_width() as f32, c.client_height() as f32);
        let x0 = (cw * MAP_SHARE).floor();
        let vp = (x0, 0.0, cw - x0, ch);
        let w = self.plan.width;
        let at = |cell: CellIdx, y: f32| {
            let (r, col) = (cell as usize / w, cell as usize % w);
            camera::to_screen(m, [col as f32 + 0.5, y, r as f32 + 0.5], vp)
        };
        if let Some(front) = target::facing(&self.plan, f.cell, f.dir as u8)
            && let Some((x, y)) = at(front, 0.25)
        {
            let xy = format!("{x:.0},{y:.0}");
            if xy != self.target_xy {
                dom::set_attr(TARGET, "data-x", &format!("{x:.0}"));
                dom::set_attr(TARGET, "data-y", &format!("{y:.0}"));
                self.target_xy = xy;
            }
        }
        let mut labels = Vec::new();
        for (&cell, e) in f.obs.cells.iter().zip(&f.obs.contents) {
            if e[AGENT] == 0 || cell == f.cell {
                continue;
            }
            // Above the head; kept inside the view's top edge when the
            // teammate is close.
            if let Some((x, y)) = at(cell, 1.95)
                && x > vp.0
                && x < cw
                && y < ch
            {
                let y = y.max(22.0);
                let role = Role::ALL
                    .get(e[AGENT] as usize - 1)
                    .map_or("?", |r| r.name());
                labels.push((role, x, y));
            }
        }
        let key = format!("{labels:?}");
        if key == self.fp_labels_shown {
            return;
        }
        self.fp_labels_shown = key;
        let Some(root) = dom::el(FP_LABELS) else {
            return;
        };
        root.set_text_content(None);
        let d = dom::doc();
        for (role, x, y) in &labels {
            if let Ok(span) = d.create_element("span") {
                span.set_text_content(Some(role));
                let _ = span.set_attribute("data-role", role);
                let _ = span.set_attribute("style", &format!("left:{x:.0}px;top:{y:.0}px"));
                let _ = root.append_child(&span);
            }
        }
        dom::set_attr(FP_LABELS, "data-count", &labels.len().to_string());
    }
}

/// Opens or closes the fuller key help.
fn toggle_help() {
    let open = dom::el(KEYS).and_then(|k| k.get_attribute("data-open")) == Some("true".into());
    dom::set_attr(KEYS, "data-open", &(!open).to_string());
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
