//! Scene mode (`mode=scene&scene=victim|rubble|door|zone|teammate|signal|row,col,dir`):
//! a scripted first-person scene for the view's screenshot tests and the
//! documentation's pictures. The mission (planning skipped) is staged with
//! the participant in seat 0 in front of the thing asked for
//! (`crate::staging`); teammates stand still, and each game key steps the
//! simulator once with that input, so a test can walk onto a signal plate
//! or try an action and read the target line.
//!
//! The scene draws through the same [`Participant`] as solo and hosted
//! play, from the seat's frame only. `#view` publishes what the tests
//! sample: `data-scene` (the scene), `data-scene-hash` (a hash of the
//! instance buffers), and `data-probe-front` / `data-probe-floor` (where
//! the middle of the thing in front and the floor beside it are drawn, CSS
//! pixels in the canvas).

use crate::dom::{self, MISSION, ROLE, VIEW};
use crate::gfx::Gfx;
use crate::keys;
use crate::participant::{self, Participant};
use crate::scene::Palette;
use crate::shell::{self, Control, Page, Params};
use crate::spectate;
use crate::staging;
use crate::target::{self, Rules};
use std::cell::RefCell;
use std::rc::Rc;
use usar_core::grid::{AgentInput, GridConfig, GridSim, N_AGENTS, Visibility};
use usar_core::role::Role;
use usar_core::trial::PlayerFrame;

struct Scene {
    sim: GridSim,
    vis: Visibility,
    frame: PlayerFrame,
    view: Participant,
    gfx: Gfx,
    queued: Option<AgentInput>,
    /// The probes as last published (`#view[data-probe-*]`).
    probes: String,
}

impl Scene {
    fn publish(&mut self) {
        let f = &self.frame;
        let Some(front) = target::facing(self.sim.building(), f.cell, f.dir as u8) else {
            return;
        };
        let (r, c) = self.sim.building().row_col(front);
        let (x, z) = (c as f32 + 0.5, r as f32 + 0.5);
        // The middle of what stands in front (a victim's body, a rubble
        // block, a door's threshold), and the floor near the cell's corner
        // nearest the eye's right (off a zone's letter and the grid lines).
        let (dr, dc) = f.dir.delta();
        let (rx, rz) = (-dr as f32, dc as f32);
        let (fx, fz) = (dc as f32, dr as f32);
        // A teammate's torso, a doorway's threshold, the middle of a zone's
        // letter, else low on what lies on the floor.
        let y = if self.sim.agent_at(front).is_some() {
            1.1
        } else if self.sim.building().cell(front) == usar_core::map::Cell::Door
            || self.sim.zone_type(front).is_some()
        {
            0.0
        } else {
            0.15
        };
        let front_p = [x, y, z];
        let floor_p = [x + 0.33 * rx - 0.3 * fx, 0.0, z + 0.33 * rz - 0.3 * fz];
        let fmt =
            |p: Option<(f32, f32)>| p.map_or(String::new(), |(x, y)| format!("{x:.0},{y:.0}"));
        let probes = format!(
            "{}|{}",
            fmt(self.view.fp_point(f, &self.gfx, front_p)),
            fmt(self.view.fp_point(f, &self.gfx, floor_p))
        );
        if probes != self.probes {
            let (a, b) = probes.split_once('|').unwrap_or_default();
            dom::set_attr(VIEW, "data-probe-front", a);
            dom::set_attr(VIEW, "data-probe-floor", b);
            self.probes = probes;
        }
        dom::set_attr(
            VIEW,
            "data-scene-hash",
            &format!("{:016x}", self.view.scene_hash()),
        );
    }
}

impl Page for Scene {
    fn advance(&mut self, _t: f64, run: bool) -> bool {
        let Some(input) = self.queued.take().filter(|_| run) else {
            return false;
        };
        let mut inputs = [AgentInput::default(); N_AGENTS];
        inputs[0] = input;
        self.sim.step(&inputs);
        staging::frame(&self.sim, &self.vis, &mut self.frame);
        self.view.observe(&self.frame);
        true
    }

    fn refresh(&mut self) {
        self.view.refresh(&self.frame);
    }

    fn hud(&mut self) {
        let hud = self.view.hud(&self.frame, &self.gfx);
        shell::status(hud.phase, hud.step, &hud.status);
        self.publish();
    }

    fn draw(&mut self) -> bool {
        self.view.draw(&self.frame, &mut self.gfx, 1.0)
    }

    fn frame(&self) -> Option<&PlayerFrame> {
        Some(&self.frame)
    }
}

pub async fn start(p: Params, control: Control) -> Result<(), String> {
    shell::launch(control, setup(p)).await
}

async fn setup(p: Params) -> Result<Rc<RefCell<Scene>>, String> {
    let scene = p.scene.clone().ok_or("scene mode needs a scene")?;
    let others: Vec<Role> = Role::ALL.into_iter().filter(|&r| r != p.role).collect();
    let config = GridConfig {
        mission: p.mission.clone(),
        roles: [p.role, others[0], others[1]],
        planning: false,
        ..GridConfig::default()
    };
    let rules = {
        let m = usar_core::catalog::Catalog::shared()
            .scenario(&config.mission, &config.region)
            .map_err(|e| e.to_string())?
            .mission;
        Rules::new(
            &config,
            m.critical_players,
            (m.points.regular, m.points.critical),
        )
    };
    let hfov = (2.0 * config.fov.half_angle_deg).to_radians();
    let mut sim = GridSim::new(config, p.seed).map_err(|e| e.to_string())?;
    staging::stage(&mut sim, &scene)?;
    let vis = spectate::visibility(&sim);
    let mut frame = PlayerFrame::default();
    staging::frame(&sim, &vis, &mut frame);
    dom::set_text(ROLE, p.role.name());
    dom::set_attr(ROLE, "data-role", p.role.name());
    dom::set_text(MISSION, &format!("{} (scene: {scene})", p.mission));
    dom::set_attr(VIEW, "data-scene", &scene);
    let gfx = shell::gfx().await?;
    let mut totals = [0u32; 3];
    for v in sim.victims() {
        totals[v.victim_type.index()] += 1;
    }
    let mut view = Participant::with_fov(sim.building().clone(), sim.config().roles, hfov);
    view.rules = rules;
    view.totals = Some(totals);
    view.set_palette(Palette::parse(&p.palette).unwrap_or_default());
    view.install_input();
    view.observe(&frame);
    let mut page = Scene {
        sim,
        vis,
        frame,
        view,
        gfx,
        queued: None,
        probes: String::new(),
    };
    page.refresh();
    page.hud();
    let page = Rc::new(RefCell::new(page));
    let keyed = Rc::downgrade(&page);
    participant::install_keys(
        move |input| {
            if let Some(g) = keyed.upgrade() {
                let mut g = g.borrow_mut();
                g.queued = Some(keys::merge(g.queued.unwrap_or_default(), input));
            }
        },
        |_| {},
    );
    Ok(page)
}
