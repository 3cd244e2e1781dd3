//! Graph mode (`?mode=graph&region=right&seed=N`): the graph simulator with
//! its greedy heuristic team moving room to room on the room graph, drawn over
//! the building plan; the last actions are listed in `#graph-actions`.

use crate::Params;
use crate::app::{doc, el, now, set_attr, set_text, show, window};
use crate::camera;
use crate::gfx::Gfx;
use crate::graph_scene;
use crate::pace::{Clock, FramePerf};
use crate::render::{View, Viewport};
use crate::scene::Instance;
use std::cell::RefCell;
use std::rc::Rc;
use std::sync::Arc;
use usar_core::catalog::Catalog;
use usar_core::graph::policy::{GreedyPolicy, Knowledge, TeamPolicy};
use usar_core::graph::{Action, BuildOptions, EnvConfig, EventKind, GraphEnv, GraphMap};
use wasm_bindgen::JsCast;
use wasm_bindgen::prelude::*;
use web_sys::HtmlCanvasElement;

/// Wall time of one graph step at speed 1 (a macro action: a move between rooms).
const GRAPH_STEP_MS: f64 = 500.0;
const ACTION_LINES: u32 = 24;
/// Most graph steps run in one animation frame.
const MAX_STEPS_PER_FRAME: u32 = 50;

struct GraphGame {
    env: GraphEnv,
    policy: GreedyPolicy,
    actions: Vec<u32>,
    pos: Vec<(f32, f32)>,
    plan: Vec<Instance>,
    boxes: Vec<Instance>,
    clock: Clock,
    gfx: Gfx,
    /// The region's bounding box on the plan (x0, z0, w, h), with a margin.
    bbox: (f32, f32, f32, f32),
    scene_key: u64,
    perf: FramePerf,
}

fn action_line(text: &str) {
    let (Some(list), d) = (el("graph-actions"), doc()) else {
        return;
    };
    if let Ok(li) = d.create_element("li") {
        li.set_text_content(Some(text));
        let _ = list.insert_before(&li, list.first_child().as_ref());
        while list.child_element_count() > ACTION_LINES {
            if let Some(l) = list.last_element_child() {
                l.remove();
            }
        }
    }
}

impl GraphGame {
    fn step(&mut self) {
        self.policy.act(&self.env, &mut self.actions);
        let g = self.env.n_nodes();
        let map = self.env.map().clone();
        let step = self.env.step_count() + 1;
        let mut lines = Vec::new();
        for (a, &act) in self.actions.iter().enumerate() {
            let who = self.env.role(a).name();
            let from = &map.nodes()[self.env.agent_node(a) as usize].name;
            let what = match Action::from_index(act, g) {
                Some(Action::Move(n)) => format!("{from} → {}", map.nodes()[n as usize].name),
                Some(Action::Still) | None => continue,
                Some(other) => format!("{other} in {from}"),
            };
            lines.push(format!("{step}: {who} {what}"));
        }
        if let Err(e) = self.env.step(&self.actions) {
            action_line(&format!("error: {e}"));
            return;
        }
        for e in self.env.events() {
            let who = self.env.role(e.agent as usize).name();
            let t = |v: usar_core::map::VictimType| ["A", "B", "C"][v.index()];
            let what = match e.kind {
                EventKind::RubbleCleared => "cleared rubble".to_string(),
                EventKind::Stabilized(v) => format!("stabilized a {} victim", t(v)),
                EventKind::PickedUp(v) => format!("picked up a {} victim", t(v)),
                EventKind::Evacuated(v) => format!("evacuated a {} victim (+{})", t(v), e.points),
            };
            lines.push(format!("{step}: {who} {what} ✓"));
        }
        for l in lines {
            action_line(&l);
        }
    }

    fn hud(&self) {
        let done = self.env.is_done();
        let phase = if done { "ended" } else { "mission" };
        let s = self.env.step_count();
        set_attr("status", "data-phase", phase);
        set_attr("status", "data-step", &s.to_string());
        set_text(
            "status",
            &format!("{phase} step {s} of {}", self.env.config().max_steps),
        );
        set_text("score", &self.env.stats().m1.to_string());
        let agents: Vec<String> = (0..self.env.n_agents())
            .map(|a| {
                let n = self.env.agent_node(a) as usize;
                format!(
                    "{} in {}",
                    self.env.role(a).name(),
                    self.env.map().nodes()[n].name
                )
            })
            .collect();
        set_text("pose", &agents.join(" · "));
    }

    fn rebuild(&mut self) {
        self.scene_key += 1;
        self.boxes.clear();
        self.boxes.extend_from_slice(&self.plan);
        graph_scene::graph(&self.env, &self.pos, &mut self.boxes);
    }

    fn frame(&mut self, t: f64) {
        let t0 = now();
        let due = self.clock.due(t, !self.env.is_done());
        let mut stepped = false;
        for _ in 0..due {
            if self.env.is_done() {
                break;
            }
            self.step();
            stepped = true;
        }
        if stepped {
            self.rebuild();
            self.hud();
        }
        let t1 = now();
        if let Some((cw, ch)) = self.gfx.prepare() {
            let (w, h) = (cw as f32, ch as f32);
            let (x0, z0, bw, bh) = self.bbox;
            let vp = camera::map_view_rect(x0, z0, bw, bh, w / h);
            let views = [View {
                viewport: Viewport {
                    x: 0.0,
                    y: 0.0,
                    w,
                    h,
                },
                view_proj: vp,
                boxes: &self.boxes,
                key: self.scene_key,
            }];
            self.gfx.draw((cw, ch), &views);
        }
        let end = now();
        self.perf.record(end - t0, end - t1, end);
    }
}

pub fn start(p: Params) {
    show("start", false);
    show("game", true);
    show("graph-panel", true);
    if let Some(g) = el("game") {
        let _ = g.class_list().add_1("graph-mode");
    }
    for id in [
        "chat-input",
        "keys",
        "carried-box",
        "chat-panel",
        "advisor-panel",
        "markers-box",
    ] {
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
    let cat = Catalog::shared();
    let mission = if p.mission.starts_with("saturn") {
        p.mission.clone()
    } else {
        usar_core::graph::DEFAULT_MISSION.to_string()
    };
    let map = GraphMap::build(cat, &mission, &p.region, &BuildOptions::default())
        .map_err(|e| e.to_string())?;
    let pos = graph_scene::layout(&cat.building, &map);
    let env =
        GraphEnv::new(Arc::new(map), EnvConfig::default(), p.seed).map_err(|e| e.to_string())?;
    let mut policy = GreedyPolicy::new(Knowledge::Observed);
    policy.reset(&env);
    set_text("role", "spectator (graph)");
    set_attr("role", "data-role", "spectator");
    set_text("mission", &format!("{mission}, region {}", p.region));
    set_text(
        "ai-note",
        &format!(
            "Graph simulator: {} nodes, {} edges; the greedy heuristic team",
            env.n_nodes(),
            env.map().n_edges()
        ),
    );
    set_attr("ai-note", "data-ai", "greedy");
    let canvas: HtmlCanvasElement = el("view")
        .ok_or("no #view canvas")?
        .dyn_into()
        .map_err(|_| "#view is not a canvas")?;
    let gfx = Gfx::new(canvas).await?;
    let b = &cat.building;
    let (mut x0, mut z0, mut x1, mut z1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
    for &(x, z) in &pos {
        (x0, z0, x1, z1) = (x0.min(x), z0.min(z), x1.max(x), z1.max(z));
    }
    let m = 8.0;
    let (x0, z0) = ((x0 - m).max(0.0), (z0 - m).max(0.0));
    let (x1, z1) = ((x1 + m).min(b.width as f32), (z1 + m).min(b.height as f32));
    let bbox = (x0, z0, x1 - x0, z1 - z0);
    let mut plan = Vec::new();
    graph_scene::plan(&cat.building, &mut plan);
    let mut g = GraphGame {
        actions: vec![0; env.n_agents()],
        env,
        policy,
        pos,
        plan,
        boxes: Vec::new(),
        clock: Clock::new(GRAPH_STEP_MS, MAX_STEPS_PER_FRAME, p.speed),
        gfx,
        bbox,
        scene_key: 0,
        perf: FramePerf::default(),
    };
    g.rebuild();
    g.hud();
    let g = Rc::new(RefCell::new(g));
    type Cb = Closure<dyn FnMut(f64)>;
    let slot: Rc<RefCell<Option<Cb>>> = Rc::new(RefCell::new(None));
    let next = slot.clone();
    *slot.borrow_mut() = Some(Closure::new(move |t: f64| {
        g.borrow_mut().frame(t);
        if let Some(cb) = next.borrow().as_ref() {
            let _ = window().request_animation_frame(cb.as_ref().unchecked_ref());
        }
    }));
    if let Some(cb) = slot.borrow().as_ref() {
        let _ = window().request_animation_frame(cb.as_ref().unchecked_ref());
    }
    Ok(())
}
