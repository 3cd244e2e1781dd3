//! Graph mode (`?mode=graph&region=right&seed=N`): the graph simulator with
//! its greedy heuristic team moving room to room on the room graph, drawn over
//! the building plan; the last actions are listed in `#graph-actions`.

use crate::camera;
use crate::dom::{
    self, ADVISOR_PANEL, AI_NOTE, CARRIED_BOX, CHAT_INPUT, CHAT_PANEL, GAME, GRAPH_ACTIONS,
    GRAPH_MODE_CLASS, GRAPH_PANEL, KEYS, MARKERS_BOX, MISSION, POSE, ROLE, SCORE,
};
use crate::gfx::Gfx;
use crate::graph_scene;
use crate::render::{View, Viewport};
use crate::scene::Instance;
use crate::shell::{self, Clock, Control, Page, Params};
use std::cell::RefCell;
use std::rc::Rc;
use std::sync::Arc;
use usar_core::catalog::Catalog;
use usar_core::graph::policy::{GreedyPolicy, Knowledge, TeamPolicy};
use usar_core::graph::{Action, BuildOptions, EnvConfig, EventKind, GraphEnv, GraphMap};

/// Wall time of one graph step at speed 1 (a macro action: a move between rooms).
const GRAPH_STEP_MS: f64 = 500.0;
const ACTION_LINES: u32 = 24;
/// Most graph steps run in one animation frame.
const MAX_STEPS_PER_FRAME: u32 = 50;

struct Graph {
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
}

fn action_line(text: &str) {
    dom::prepend_line(GRAPH_ACTIONS, text, ACTION_LINES);
}

impl Graph {
    /// One graph step: the policy's actions go in, they and the step's events
    /// go to the action list.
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
}

impl Page for Graph {
    fn advance(&mut self, t: f64, run: bool) -> bool {
        let due = self.clock.due(t, run && !self.env.is_done());
        let mut stepped = false;
        for _ in 0..due {
            if self.env.is_done() {
                break;
            }
            self.step();
            stepped = true;
        }
        stepped
    }

    fn refresh(&mut self) {
        self.scene_key += 1;
        self.boxes.clear();
        self.boxes.extend_from_slice(&self.plan);
        graph_scene::graph(&self.env, &self.pos, &mut self.boxes);
    }

    fn hud(&mut self) {
        let done = self.env.is_done();
        let phase = if done { "ended" } else { "mission" };
        let s = self.env.step_count();
        let text = format!("{phase} step {s} of {}", self.env.config().max_steps);
        shell::status(phase, s, &text);
        dom::set_text(SCORE, &self.env.stats().m1.to_string());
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
        dom::set_text(POSE, &agents.join(" · "));
    }

    fn draw(&mut self) -> bool {
        let Some((cw, ch)) = self.gfx.prepare() else {
            return false;
        };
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
        self.gfx.draw((cw, ch), &views)
    }
}

pub async fn start(p: Params, control: Control) -> Result<(), String> {
    dom::show(GRAPH_PANEL, true);
    dom::add_class(GAME, GRAPH_MODE_CLASS);
    for id in [
        CHAT_INPUT,
        KEYS,
        CARRIED_BOX,
        CHAT_PANEL,
        ADVISOR_PANEL,
        MARKERS_BOX,
    ] {
        dom::show(id, false);
    }
    shell::launch(control, setup(p)).await
}

async fn setup(p: Params) -> Result<Rc<RefCell<Graph>>, String> {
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
    dom::set_text(ROLE, "spectator (graph)");
    dom::set_attr(ROLE, "data-role", "spectator");
    dom::set_text(MISSION, &format!("{mission}, region {}", p.region));
    dom::set_text(
        AI_NOTE,
        &format!(
            "Graph simulator: {} nodes, {} edges; the greedy heuristic team",
            env.n_nodes(),
            env.map().n_edges()
        ),
    );
    dom::set_attr(AI_NOTE, "data-ai", "greedy");
    let gfx = shell::gfx().await?;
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
    let mut g = Graph {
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
    };
    g.refresh();
    g.hud();
    Ok(Rc::new(RefCell::new(g)))
}
