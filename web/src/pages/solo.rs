//! Solo mode (`?mode=solo&role=…&mission=…&seed=…`): the participant plays one
//! role in first person next to the dynamic map; faux-human agents play the
//! other two.
//!
//! The page runs a [`Trial`] with the participant in seat 0 and planning
//! agents in the others: stepping, the AI teammates, chat routing and the
//! session log all go through it ([`Solo::tick`]). What the page shows comes
//! from the participant's [`PlayerFrame`] of each tick, the memory of earlier
//! frames, and the public plan (building, mission name, the seats' roles)
//! taken from the catalog at set-up; the page never reads the simulator. It
//! draws through [`Participant`], as the hosted play page does with frames
//! from a server.
//!
//! `&advisor=on|off|rules` (default `on`) adds the advisor engine to the
//! trial ([`crate::advisor`]): its interventions reach the participant
//! through their frames (the advisor panel, with the mission time) and the
//! AI teammates through the message board, and both the interventions and
//! the candidates it held back are in the downloaded log. A value naming no
//! condition stops the page with an error before anything starts.
//!
//! `&teammates=learned` makes the two AI seats `Seat::Learned`
//! ([`crate::learned`]): the page reads the model card, draws its first
//! frame from the card's environment, then loads the model and only then
//! makes the trial (the mission does not start before; a model that cannot
//! load is an error on the status line, never the planning agents instead).

use crate::advisor::{self, GateSlot, PageAdvisor, ProjectionSlot};
use crate::dom::{self, AI_NOTE, CHAT_INPUT, DOWNLOAD_LOG, MISSION, ROLE, TUTORIAL, TUTORIAL_TEXT};
use crate::forecast::Forecast;
use crate::gfx::Gfx;
use crate::hud;
use crate::keys;
use crate::learned::{self, Card, JsPolicy};
use crate::participant::{self, Participant};
use crate::scene::Palette;
use crate::session::{self, Session};
use crate::shell::{self, Clock, Control, MAX_STEPS_PER_FRAME, Page, Params};
use crate::target::Rules;
use crate::tutorial::Tutorial;
use std::cell::RefCell;
use std::rc::{Rc, Weak};
use std::sync::Arc;
use usar_core::advisor::AdvisorMode;
use usar_core::catalog::Catalog;
use usar_core::grid::{Action, AgentInput, GridConfig, HZ, N_AGENTS};
use usar_core::log::StopReason;
use usar_core::role::Role;
use usar_core::trial::{LogSpec, PlayerFrame, Seat, Trial, TrialConfig, TrialError};
use wasm_bindgen::JsValue;

const STEP_MS: f64 = 1000.0 / HZ as f64;
/// The participant's seat.
const ME: usize = 0;

/// A learned team waiting for its model: what its trial is made of. Until
/// the model has loaded the page holds a trial of the same mission and
/// seed with nobody playing (never stepped, no log), for the first frame.
struct Waiting {
    config: GridConfig,
    seed: u64,
    seats: [Seat; N_AGENTS],
    log: LogSpec,
    card: Card,
    /// The advisor to add to the trial, and the slots it reads.
    mode: AdvisorMode,
    gate: GateSlot,
    projection: Option<ProjectionSlot>,
    /// The loading was started (after the first frame).
    asked: bool,
    /// What the loader gave, taken in by [`Solo::advance`].
    loaded: Rc<RefCell<Option<Result<JsValue, String>>>>,
    /// Why the model could not be used (shown on the status line).
    failed: Option<String>,
}

struct Solo {
    trial: Trial,
    /// `teammates=learned` before its model has loaded.
    waiting: Option<Waiting>,
    /// The participant's display name and the seats' roles (for the names).
    me_name: String,
    roles: [Role; N_AGENTS],
    /// The participant's frame of the latest tick.
    frame: PlayerFrame,
    /// The participant's screen (views, HUD, memory), drawn from `frame`.
    view: Participant,
    /// Chat names of the seats' participant ids (the roster is public).
    names: Vec<(String, String)>,
    /// The participant's input for the next tick (keys pressed since the last).
    queued: Option<AgentInput>,
    clock: Clock,
    session: Session,
    gfx: Gfx,
    /// The projected final score (an advisor's output, from the trial's
    /// feature windows; it reaches the HUD only).
    forecast: Forecast,
    /// The mission's highest possible score (public: the victims' count).
    max_score: u32,
    /// Which advisor runs, and the loading of its learned gate.
    advisor: PageAdvisor,
    /// The embedding page's controls and the events it hears.
    control: Control,
    /// The guided tutorial (`tutorial=on`), fed the participant's frames.
    tutorial: Option<Tutorial>,
    /// The participant's action of the latest tick, and whether they
    /// chatted since (for the tutorial).
    sent: Option<Action>,
    chatted: bool,
}

impl Solo {
    /// One tick of the trial with the participant's queued input; the
    /// participant's new frame is taken in.
    fn tick(&mut self) {
        let mut human = [None; N_AGENTS];
        human[ME] = self.queued.take();
        self.sent = human[ME].map(|i: AgentInput| i.action);
        let ended = match self.trial.step(&human, dom::unix_ms()) {
            Ok(report) => {
                self.session.extend(&report.lines);
                report.ended
            }
            Err(TrialError::Ended) => return,
            // The tick may have happened with its log lines lost: keep going,
            // the download carries the error.
            Err(e) => {
                self.session.failed(&e);
                self.trial.stopped()
            }
        };
        if let Err(e) = self.trial.frame_into(ME, &mut self.frame) {
            shell::fail(&e.to_string());
            return;
        }
        self.observe();
        if ended {
            let lines = self.session.lines();
            self.control
                .end(StopReason::Completed, Some(&self.frame), lines);
        }
    }

    /// The display name of a participant id (the roster is public).
    fn name_of(names: &[(String, String)], id: &str) -> String {
        names
            .iter()
            .find(|(pid, _)| pid == id)
            .map_or(id, |(_, n)| n.as_str())
            .to_string()
    }

    /// Takes in the latest frame: memory, chat, interventions.
    fn observe(&mut self) {
        self.view.observe(&self.frame);
        if let Some(t) = &mut self.tutorial {
            t.update(
                &self.frame,
                self.sent.take(),
                std::mem::take(&mut self.chatted),
            );
            dom::set_text(TUTORIAL_TEXT, &t.prompt());
            dom::set_attr(TUTORIAL, "data-step", t.step.name());
            dom::set_attr(TUTORIAL, "data-done", &t.done().to_string());
        }
        let me = &self.trial.players()[ME].participant_id;
        let names = &self.names;
        // The participant's own lines were shown when sent.
        participant::show_messages(&self.frame, me, true, |id| Solo::name_of(names, id));
        self.control
            .frame(&self.frame, |id| Solo::name_of(names, id));
    }
}

impl Solo {
    /// The learned team's model, if it has come: the trial is made with it
    /// (true), or the page says why it cannot be (false).
    fn take_model(&mut self) -> bool {
        let Some(w) = self.waiting.as_mut() else {
            return false;
        };
        if w.failed.is_some() {
            return false;
        }
        let Some(got) = w.loaded.borrow_mut().take() else {
            return false;
        };
        match Solo::learned_trial(w, got) {
            Ok(trial) => {
                self.waiting = None;
                self.start_trial(trial);
                dom::set_attr(AI_NOTE, "data-learned", "ready");
                true
            }
            Err(e) => {
                let msg = format!("the learned teammates could not be loaded: {e}");
                dom::set_attr(AI_NOTE, "data-learned", "failed");
                dom::set_attr(AI_NOTE, "data-learned-error", &e);
                shell::fail(&msg);
                w.failed = Some(msg);
                false
            }
        }
    }

    /// The learned team's trial, with the model the loader gave.
    fn learned_trial(w: &Waiting, got: Result<JsValue, String>) -> Result<Trial, String> {
        let (policy, card_text) = JsPolicy::new(got?, w.card.grid)?;
        // The model's own card must be the one the first frame was drawn from.
        if learned::card(&card_text)? != w.card {
            return Err("the model's card is not the one the page read first".to_string());
        }
        let config = TrialConfig::new(w.config.clone(), w.seed, w.seats.clone())
            .with_policy(Arc::new(policy))
            .logged(w.log.clone());
        let mut trial = Trial::new(config).map_err(|e| e.to_string())?;
        if let Some(engine) = advisor::engine(w.mode, &w.gate, w.projection.as_ref()) {
            trial.add_advisor(Box::new(engine));
        }
        Ok(trial)
    }

    /// Takes `trial` as the page's (its first frame, log lines and names).
    fn start_trial(&mut self, mut trial: Trial) {
        self.session = Session::new();
        self.session.extend(&trial.take_lines());
        self.names = names(&trial, self.roles, &self.me_name);
        match trial.frame(ME) {
            Ok(f) => self.frame = f,
            Err(e) => shell::fail(&e.to_string()),
        }
        self.trial = trial;
        self.observe();
    }
}

/// Chat names of the seats' participant ids: the participant's, and the
/// teammates' roles.
fn names(trial: &Trial, roles: [Role; N_AGENTS], me_name: &str) -> Vec<(String, String)> {
    trial
        .players()
        .iter()
        .zip(roles)
        .enumerate()
        .map(|(i, (p, role))| {
            let name = if i == ME {
                me_name.to_string()
            } else {
                role.name().to_string()
            };
            (p.participant_id.clone(), name)
        })
        .collect()
}

impl Page for Solo {
    fn advance(&mut self, t: f64, run: bool) -> bool {
        if self.waiting.is_some() {
            // The mission's time stands still until the model is there.
            self.clock.due(t, false);
            return self.take_model();
        }
        let due = self.clock.due(t, run && !self.trial.stopped());
        for _ in 0..due {
            if self.trial.stopped() {
                break;
            }
            self.tick();
        }
        due > 0
    }

    fn refresh(&mut self) {
        self.view.refresh(&self.frame);
    }

    fn hud(&mut self) {
        let hud = self.view.hud(&self.frame, &self.gfx);
        match &self.waiting {
            // The error stays on the status line.
            Some(w) if w.failed.is_some() => return,
            Some(_) => {
                shell::status("loading", hud.step, learned::LOADING);
                return;
            }
            None => shell::status(hud.phase, hud.step, &hud.status),
        }
        self.forecast
            .update(self.trial.feature_windows(), hud.score, self.max_score);
        if hud.ended() {
            dom::set_attr(
                DOWNLOAD_LOG,
                "data-lines",
                &self.session.lines().to_string(),
            );
            if let Some(e) = self.session.error() {
                dom::set_attr(DOWNLOAD_LOG, "data-error", e);
            }
            self.view.show_end(hud.score, hud.evacuated);
        }
    }

    fn draw(&mut self) -> bool {
        let t = self.clock.fraction();
        let drew = self.view.draw(&self.frame, &mut self.gfx, t);
        if drew {
            self.forecast.drawn();
            self.advisor.drawn();
            if let Some(w) = self.waiting.as_mut().filter(|w| !w.asked) {
                w.asked = true;
                dom::set_attr(AI_NOTE, "data-learned", "loading");
                let slot = w.loaded.clone();
                wasm_bindgen_futures::spawn_local(async move {
                    let got = learned::load_policy().await;
                    *slot.borrow_mut() = Some(got);
                });
            }
        }
        drew
    }

    fn frame(&self) -> Option<&PlayerFrame> {
        Some(&self.frame)
    }

    fn log(&self) -> Option<&str> {
        Some(self.session.text())
    }

    /// Stops the trial (logged as aborted) and shows the end screen.
    fn end(&mut self) {
        if self.trial.stopped() {
            return;
        }
        // A learned team whose model had not come: nothing started, and
        // nothing will.
        self.waiting = None;
        match self.trial.stop(StopReason::Aborted, dom::unix_ms()) {
            Ok(lines) => self.session.extend(&lines),
            Err(e) => self.session.failed(&e),
        }
        let lines = self.session.lines();
        self.control
            .end(StopReason::Aborted, Some(&self.frame), lines);
        let f = &self.frame;
        shell::status("ended", f.step, "ended");
        dom::set_attr(DOWNLOAD_LOG, "data-lines", &lines.to_string());
        let e = &f.evacuated;
        self.view.show_end(f.score, [e.a, e.b, e.c]);
    }
}

pub async fn start(p: Params, control: Control) -> Result<(), String> {
    shell::launch(control.clone(), setup(p, control)).await
}

async fn setup(p: Params, control: Control) -> Result<Rc<RefCell<Solo>>, String> {
    let mode = p.advisor.clone()?;
    // A learned team plays the environment its model was trained in (the
    // card's config), read before the first frame.
    let card = if p.teammates == Seat::Learned {
        dom::set_attr(AI_NOTE, "data-learned", "card");
        shell::status("loading", 0, learned::LOADING);
        let text = learned::load_card()
            .await
            .map_err(|e| format!("the learned teammates could not be loaded: {e}"))?;
        Some(learned::card(&text)?)
    } else {
        None
    };
    let config = match &card {
        Some(c) => learned::solo_config(c, p.role),
        None => {
            let mut config = GridConfig {
                mission: p.mission.clone(),
                mission_steps: p.options.mission_steps,
                ..Default::default()
            };
            // The participant plays seat 0 in its chosen role; teammates take the other two.
            let others: Vec<_> = Role::ALL.into_iter().filter(|&r| r != p.role).collect();
            config.roles = [p.role, others[0], others[1]];
            config
        }
    };
    let mission_id = config.mission.clone();
    // The public part of the mission: the plan and the mission's name.
    let scenario = Catalog::shared()
        .scenario(&config.mission, &config.region)
        .map_err(|e| e.to_string())?;
    let max_score = scenario.mission.max_score();
    // Public facts of the mission: how many victims of each type, the
    // points and how many players a critical victim needs.
    let totals = hud::victim_totals(&scenario.mission);
    let rules = Rules::of_mission(&config, &scenario.mission);
    let plan = scenario.into_plan();
    let hfov = (2.0 * config.fov.half_angle_deg).to_radians();
    let roles = config.roles;
    let me_name = format!("{} (you)", p.role.name());
    let seats = [
        Seat::human(me_name.clone()),
        p.teammates.clone(),
        p.teammates.clone(),
    ];
    let log = session::log_spec("web", &mission_id, p.seed, dom::unix_ms());
    // The advisor reads the learned gate and the HUD's forecast through
    // slots the page fills as they load.
    let gate = GateSlot::new();
    let projection = p.forecast.then(ProjectionSlot::new);
    let (mut trial, waiting) = match card {
        None => {
            let mut trial = Trial::new(TrialConfig::new(config, p.seed, seats).logged(log))
                .map_err(|e| e.to_string())?;
            if let Some(engine) = advisor::engine(mode, &gate, projection.as_ref()) {
                trial.add_advisor(Box::new(engine));
            }
            (trial, None)
        }
        Some(card) => {
            // Nobody plays this one: it only draws the first frame.
            let nobody = [
                Seat::human(me_name.clone()),
                Seat::human("waiting-1"),
                Seat::human("waiting-2"),
            ];
            let first = Trial::new(TrialConfig::new(config.clone(), p.seed, nobody))
                .map_err(|e| e.to_string())?;
            let waiting = Waiting {
                config,
                seed: p.seed,
                seats,
                log,
                card,
                mode,
                gate: gate.clone(),
                projection: projection.clone(),
                asked: false,
                loaded: Rc::new(RefCell::new(None)),
                failed: None,
            };
            (first, Some(waiting))
        }
    };
    dom::set_text(ROLE, p.role.name());
    dom::set_attr(ROLE, "data-role", p.role.name());
    dom::set_text(MISSION, &plan.mission_name);
    let (ai, note) = match p.teammates {
        Seat::Random => (
            "random",
            "AI teammates: random actions in the other two roles",
        ),
        Seat::Learned => (
            "learned",
            "AI teammates: learned teammates (a trained model) play the other two roles",
        ),
        _ => (
            "agents",
            "AI teammates: faux-human agents play the other two roles",
        ),
    };
    dom::set_text(AI_NOTE, note);
    dom::set_attr(AI_NOTE, "data-ai", ai);
    let gfx = shell::gfx().await?;
    let mut session = Session::new();
    session.extend(&trial.take_lines());
    let names = names(&trial, roles, &me_name);
    let frame = trial.frame(ME).map_err(|e| e.to_string())?;
    let mut forecast = Forecast::new(p.forecast);
    if let Some(slot) = projection {
        forecast.publish_to(slot);
    }
    let mut view = Participant::with_fov(plan.building, roles, hfov);
    view.rules = rules;
    view.totals = Some(totals);
    view.set_palette(Palette::parse(&p.palette).unwrap_or_default());
    view.install_input();
    let tutorial = p.tutorial.then(|| Tutorial::new(p.role));
    dom::show(TUTORIAL, tutorial.is_some());
    let mut game = Solo {
        trial,
        waiting,
        me_name,
        roles,
        frame,
        view,
        names,
        queued: None,
        clock: Clock::new(STEP_MS, MAX_STEPS_PER_FRAME, p.speed),
        session,
        gfx,
        forecast,
        max_score,
        advisor: PageAdvisor::new(mode, gate),
        control,
        tutorial,
        sent: None,
        chatted: false,
    };
    game.observe();
    game.refresh();
    game.hud();
    let game = Rc::new(RefCell::new(game));
    install_keys(&game);
    install_download(
        Rc::downgrade(&game),
        format!("usar-session-{mission_id}-seed{}.jsonl", p.seed),
    );
    Ok(game)
}

/// Game keys (queued for the next tick) and the chat box (to everyone:
/// logged now, and posted on the AI teammates' message board). The
/// handlers hold the page weakly: once the mission is destroyed, they do
/// nothing.
fn install_keys(game: &Rc<RefCell<Solo>>) {
    let key_game = Rc::downgrade(game);
    let chat_game = Rc::downgrade(game);
    participant::install_keys(
        move |input| {
            let Some(g) = key_game.upgrade() else { return };
            let mut g = g.borrow_mut();
            g.queued = Some(keys::merge(g.queued.unwrap_or_default(), input));
        },
        move |text| {
            let Some(g) = chat_game.upgrade() else { return };
            let mut g = g.borrow_mut();
            match g.trial.chat(ME, &[], text, dom::unix_ms()) {
                Ok(()) => {
                    let g = &mut *g;
                    g.session.extend(&g.trial.take_lines());
                    dom::chat_line(&g.names[ME].1, text);
                    g.chatted = true;
                    dom::set_attr(CHAT_INPUT, "data-posted", "team");
                }
                Err(e) => dom::advisor_line(&format!("chat not sent: {e}")),
            }
        },
    );
}

/// The end screen's button downloads the session log.
fn install_download(game: Weak<RefCell<Solo>>, name: String) {
    dom::on(DOWNLOAD_LOG, "click", move |_| {
        let Some(g) = game.upgrade() else { return };
        let g = g.borrow();
        if g.session.lines() == 0 {
            shell::fail("no session log was recorded");
            return;
        }
        if let Err(e) = dom::download(&name, g.session.text()) {
            shell::fail(&e);
        }
    });
}
