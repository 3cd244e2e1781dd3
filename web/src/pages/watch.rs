//! Watch mode, the spectator's view: the whole map with all three agents and
//! the cells each one sees tinted by role, an event ticker, the chat, and a
//! first-person view that follows a chosen agent (or is hidden). Its trial
//! comes from one of three sources:
//!
//! - `?mode=watch&mission=…&seed=…`: the page's own all-AI [`Trial`]
//!   (planning agents in every seat), with pause, single step and speed;
//! - `?mode=watch&session=ID`: a live session on the server, re-simulated
//!   from the session-log lines it streams (`ClientMsg::Watch`), read-only;
//! - `?mode=watch&log=URL`: a finished session log, fetched and played with
//!   pause, speed and a seek slider.
//!
//! The spectator is the trusted view: the map, the HUD and the ticker read
//! the whole simulator, whichever source steps it (`Trial::sim`, or the
//! `log::Replayer` inside [`Playback`]); the followed agent's first-person
//! view is drawn from its frame (`spectate::agent_frame`) as a
//! participant's page draws theirs. One drawing path serves all three.

use crate::camera::{self, Mat4};
use crate::dom::{
    self, ADVISOR_PANEL, AI_NOTE, CARRIED_BOX, CHAT_INPUT, CHAT_LOG, CONN, DOWNLOAD_LOG, END,
    EVAC_A, EVAC_B, EVAC_C, EVENT_PANEL, EVENT_TICKER, FINAL_SCORE, FOLLOW, GAME, KEYS, MARKERS,
    MISSION, NOTICE, PAUSE, POSE, ROLE, SCORE, SEEK, SPEED, STEP_ONCE, WATCH_CONTROLS,
    WATCH_MODE_CLASS, WATCH_SOURCE,
};
use crate::forecast::Forecast;
use crate::gfx::Gfx;
use crate::remote::{self, Then};
use crate::render::{View, Viewport};
use crate::scene::{self, Instance, Memory};
use crate::session::{self, Session};
use crate::shell::{self, Clock, Control, MAX_STEPS_PER_FRAME, Page, Params, Socket, SocketEvent};
use crate::spectate::{self, Playback};
use std::cell::RefCell;
use std::rc::Rc;
use usar_core::features::FeatureRow;
use usar_core::grid::{GridConfig, GridSim, HZ, N_AGENTS, Phase, Visibility};
use usar_core::log::{ChatData, parse_log};
use usar_core::map::CellIdx;
use usar_core::protocol::{ClientMsg, PROTOCOL_VERSION, ServerMsg};
use usar_core::trial::{PlayerFrame, Seat, Trial, TrialConfig, TrialError};
use wasm_bindgen::JsCast;
use web_sys::{HtmlInputElement, HtmlSelectElement};

const STEP_MS: f64 = 1000.0 / HZ as f64;
const TICKER_LINES: u32 = 14;

/// Where the watched trial comes from.
enum Source {
    /// The page's own all-AI trial.
    Local(Box<Trial>),
    /// A live session, from the server's stream of its log.
    Live(Live),
    /// A fetched session log.
    Log(Playback),
}

/// A live session followed over the server's socket.
struct Live {
    socket: Socket,
    session: String,
    protocol: u32,
    play: Playback,
    /// Lines received on this connection (a reconnection sends the log from
    /// its start again; the lines already known are skipped).
    received: usize,
    /// Why the page no longer reconnects.
    stopped: Option<String>,
}

struct Watch {
    source: Source,
    /// Field of view of the watched trial's agents (for their frames).
    vis: Option<Visibility>,
    /// Every agent's frame of the latest refresh (its view is tinted on the map).
    frames: [PlayerFrame; N_AGENTS],
    boxes_map: Vec<Instance>,
    boxes_fp: Vec<Instance>,
    /// What each agent has seen, and its previous pose (for the followed one).
    mems: Vec<Memory>,
    /// Chat names of the seats' participant ids.
    names: Vec<(String, String)>,
    follow: Option<usize>,
    paused: bool,
    step_once: u32,
    /// A step the seek slider asked for (log replays).
    seek_to: Option<u32>,
    clock: Clock,
    /// The log of what was watched (the page's trial, or the lines received).
    session: Session,
    gfx: Gfx,
    ended_shown: bool,
    scene_key: u64,
    /// The projected final score of the watched team.
    forecast: Forecast,
}

/// The simulator of the watched trial (none before a live session's first line).
/// The forecasting features at each window end of the watched trial so far.
fn windows_of(source: &Source) -> &[FeatureRow] {
    match source {
        Source::Local(t) => t.feature_windows(),
        Source::Live(l) => l.play.feature_windows(),
        Source::Log(p) => p.feature_windows(),
    }
}

fn sim_of(source: &Source) -> Option<&GridSim> {
    match source {
        Source::Local(t) => Some(t.sim()),
        Source::Live(l) => l.play.sim(),
        Source::Log(p) => p.sim(),
    }
}

impl Watch {
    fn sim(&self) -> Option<&GridSim> {
        sim_of(&self.source)
    }

    /// Steps the source could take now without waiting for anything.
    fn can_step(&self) -> bool {
        match &self.source {
            Source::Local(t) => !t.stopped(),
            Source::Live(l) => l.play.pending() > 0,
            Source::Log(p) => p.pending() > 0,
        }
    }

    /// The chat name of participant `id`.
    fn name_of<'a>(&'a self, id: &'a str) -> &'a str {
        self.names
            .iter()
            .find(|(pid, _)| pid == id)
            .map_or(id, |(_, n)| n.as_str())
    }

    /// Builds what depends on the trial (memories, names, the follow menu)
    /// once its simulator exists.
    fn ensure_view(&mut self) {
        if self.vis.is_some() {
            return;
        }
        let names: Vec<(String, String)> = match &self.source {
            Source::Local(t) => {
                let roles = t.sim().config().roles;
                (t.players().iter().zip(roles))
                    .map(|(p, r)| (p.participant_id.clone(), r.name().to_string()))
                    .collect()
            }
            Source::Live(Live { play, .. }) | Source::Log(play) => play
                .start()
                .map(|s| spectate::player_names(s).to_vec())
                .unwrap_or_default(),
        };
        let Some(sim) = self.sim() else {
            return;
        };
        let roles = sim.config().roles;
        let mems = (0..N_AGENTS)
            .map(|_| Memory::new(sim.building(), roles))
            .collect();
        let vis = spectate::visibility(sim);
        dom::set_text(MISSION, &sim.mission().name.clone());
        // The follow menu names the agents by role.
        if let Some(sel) = dom::select(FOLLOW) {
            for (i, role) in roles.iter().enumerate() {
                if let Ok(o) = dom::doc().create_element("option") {
                    let _ = o.set_attribute("value", &i.to_string());
                    o.set_text_content(Some(&format!("follow {}", role.name())));
                    let _ = sel.append_child(&o);
                }
            }
        }
        self.mems = mems;
        self.vis = Some(vis);
        self.names = names;
    }

    /// One step of the source: the tick's chat to the chat log, its events
    /// to the ticker. False if nothing stepped.
    fn tick(&mut self) -> bool {
        let (stepped, chat): (bool, Vec<ChatData>) = match &mut self.source {
            Source::Local(trial) => match trial.step(&[None; N_AGENTS], dom::unix_ms()) {
                Ok(r) => {
                    self.session.extend(&r.lines);
                    (true, r.chat)
                }
                Err(TrialError::Ended) => return false,
                Err(e) => {
                    self.session.failed(&e);
                    return false;
                }
            },
            Source::Live(Live { play, .. }) | Source::Log(play) => match play.step() {
                Ok(s) => (s.stepped, s.chat),
                Err(e) => {
                    shell::fail(&format!("the session log does not replay: {e}"));
                    // Nothing more can be taken from a log that diverged.
                    *play = Playback::new();
                    return false;
                }
            },
        };
        self.ensure_view();
        for line in &chat {
            dom::chat_line(self.name_of(&line.sender), &line.text);
        }
        if stepped && let Some(sim) = self.sim() {
            let step = sim.step_count();
            let clock = scene::countdown(scene::stage_steps_left(sim));
            let lines: Vec<String> = (sim.events().iter())
                .filter_map(|e| scene::event_text(sim, e))
                .collect();
            for l in lines {
                if let Some(li) =
                    dom::prepend_line(EVENT_TICKER, &format!("{clock} {l}"), TICKER_LINES)
                {
                    let _ = li.set_attribute("data-step", &step.to_string());
                }
            }
        }
        stepped || !chat.is_empty()
    }

    /// Re-simulates a log replay to `step`; seeking back starts the
    /// memories, ticker and chat afresh.
    fn seek(&mut self, step: u32) {
        let Source::Log(play) = &mut self.source else {
            return;
        };
        let back = step < play.step_count();
        if let Err(e) = play.seek(step) {
            shell::fail(&format!("the session log does not replay: {e}"));
            return;
        }
        if back {
            if let Some(sim) = play.sim() {
                let roles = sim.config().roles;
                for m in &mut self.mems {
                    *m = Memory::new(sim.building(), roles);
                }
            }
            dom::clear(EVENT_TICKER);
            dom::clear(CHAT_LOG);
            if self.ended_shown {
                self.ended_shown = false;
                dom::show(END, false);
            }
        }
    }

    /// Takes in what the live session's socket did.
    fn poll_live(&mut self) -> bool {
        let Source::Live(live) = &mut self.source else {
            return false;
        };
        let now = dom::now();
        if live.stopped.is_none() && live.socket.advance(now) {
            live.received = 0;
            conn("connecting", "reconnecting\u{2026}");
        }
        let mut changed = false;
        for ev in live.socket.poll() {
            match ev {
                SocketEvent::Open => {
                    let hello = ClientMsg::Watch {
                        protocol: live.protocol,
                        session: live.session.clone(),
                    };
                    live.socket.send(&hello.encode());
                    live.received = 0;
                    conn("open", &format!("following session {}", live.session));
                }
                SocketEvent::Text(text) => match ServerMsg::decode(&text) {
                    Ok(ServerMsg::Log { lines }) => {
                        live.socket.backoff.reset();
                        let known = live.play.known();
                        let skip = known.saturating_sub(live.received).min(lines.len());
                        live.received += lines.len();
                        let new = &lines[skip..];
                        self.session.extend(new);
                        live.play.extend(new.iter().cloned());
                        changed = true;
                    }
                    Ok(ServerMsg::Error { code, message }) => {
                        let r = remote::refusal(code, &message, false, "", live.protocol);
                        notice(&r.text, &format!("{code:?}"));
                        if matches!(r.then, Then::Stop) {
                            live.stopped = Some(r.text.clone());
                            live.socket.close();
                            conn("closed", &r.text);
                        }
                    }
                    Ok(_) => {}
                    Err(e) => notice(&format!("unreadable message from the server: {e}"), "bad"),
                },
                SocketEvent::Closed { code, reason } => {
                    if live.stopped.is_some() || live.play.stopped() {
                        conn("closed", "the session is over");
                        continue;
                    }
                    let d = live.socket.retry(now);
                    let why = if reason.is_empty() {
                        format!("code {code}")
                    } else {
                        reason
                    };
                    conn(
                        "retrying",
                        &format!(
                            "connection lost ({why}); reconnecting in {:.0} s",
                            (d / 1000.0).ceil()
                        ),
                    );
                }
            }
        }
        changed
    }

    fn set_paused(&mut self, p: bool) {
        self.paused = p;
        dom::set_attr(PAUSE, "data-paused", if p { "true" } else { "false" });
        dom::set_text(PAUSE, if p { "Resume (P)" } else { "Pause (P)" });
        self.hud();
    }

    /// The first-person camera following agent `i`, between its previous pose
    /// and the current one.
    fn camera(&self, sim: &GridSim, i: usize, aspect: f32) -> Mat4 {
        let live = matches!(self.source, Source::Live(_));
        let t = if self.paused || live || sim.phase() == Phase::Ended {
            1.0
        } else {
            self.clock.fraction()
        };
        let hfov = (2.0 * sim.config().fov.half_angle_deg).to_radians();
        let m = &self.mems[i];
        camera::follow(sim.building().width, m.prev_pose, m.pose, t, hfov, aspect)
    }
}

impl Page for Watch {
    fn advance(&mut self, t: f64, run: bool) -> bool {
        // The embedding page's pause holds the clock as the page's own does.
        let paused = self.paused || !run;
        let mut stepped = self.poll_live();
        if let Some(step) = self.seek_to.take() {
            self.seek(step);
            stepped = true;
        }
        let can = self.can_step();
        if can && paused {
            self.clock.hold();
            if self.step_once > 0 {
                self.step_once -= 1;
                stepped |= self.tick();
            }
        }
        if matches!(self.source, Source::Live(_)) {
            // Live: take what has arrived (a late joiner catches up over a
            // few frames).
            let mut n = 0;
            while !paused && self.can_step() && n < MAX_STEPS_PER_FRAME {
                stepped |= self.tick();
                n += 1;
            }
            return stepped;
        }
        // A paused clock keeps its frame time so resuming starts from now.
        let due = self.clock.due(t, can && !paused);
        for _ in 0..due {
            if !self.can_step() {
                break;
            }
            stepped |= self.tick();
        }
        stepped
    }

    /// The log of the trial watched (the page's own, a live one's or the
    /// one fetched).
    fn log(&self) -> Option<&str> {
        Some(self.session.text())
    }

    fn refresh(&mut self) {
        self.scene_key += 1;
        let (Some(vis), Some(sim)) = (self.vis.as_ref(), sim_of(&self.source)) else {
            return;
        };
        let mut frames = std::mem::take(&mut self.frames);
        for (i, f) in frames.iter_mut().enumerate() {
            spectate::agent_frame(sim, vis, i, f);
        }
        let views: Vec<&[CellIdx]> = frames.iter().map(|f| f.obs.cells.as_slice()).collect();
        let mut boxes_map = std::mem::take(&mut self.boxes_map);
        scene::watch_map(sim, &views, &mut boxes_map);
        self.boxes_map = boxes_map;
        match self.follow {
            Some(i) => {
                self.mems[i].update(&frames[i]);
                scene::first_person(&self.mems[i], &frames[i], &mut self.boxes_fp);
            }
            None => self.boxes_fp.clear(),
        }
        self.frames = frames;
    }

    fn hud(&mut self) {
        let Some(sim) = sim_of(&self.source) else {
            shell::status("waiting", 0, "waiting for the session\u{2026}");
            return;
        };
        let phase = scene::phase_name(sim.phase());
        let paused = if self.paused { " (paused)" } else { "" };
        let left = scene::countdown(scene::stage_steps_left(sim));
        let text = format!("{phase} {left}{paused}");
        shell::status(phase, sim.step_count(), &text);
        dom::set_text(SCORE, &sim.score().to_string());
        self.forecast.update(
            windows_of(&self.source),
            sim.score(),
            sim.mission().max_score(),
        );
        let team = match &self.source {
            Source::Local(t) => t.team(),
            _ => None,
        };
        let tasks: Vec<String> = (0..N_AGENTS)
            .map(|i| {
                let task = team.map_or("", |t| t.task_name(i));
                format!("{} {task}", sim.agents()[i].role.name())
            })
            .collect();
        dom::set_text(POSE, tasks.join(" · ").trim());
        let n = sim.marker_cells().len();
        dom::set_attr(MARKERS, "data-count", &n.to_string());
        dom::set_text(MARKERS, &n.to_string());
        if let Source::Log(p) = &self.source
            && let Some(seek) = dom::el(SEEK).and_then(|e| e.dyn_into::<HtmlInputElement>().ok())
        {
            seek.set_max(&p.steps().to_string());
            seek.set_value(&p.step_count().to_string());
        }
        let ended =
            sim.phase() == Phase::Ended || matches!(&self.source, Source::Log(p) if p.stopped());
        if ended && !self.ended_shown {
            self.ended_shown = true;
            dom::set_text(FINAL_SCORE, &sim.score().to_string());
            let ev = usar_core::log::VictimCounts::evacuated(sim);
            dom::set_text(EVAC_A, &ev.a.to_string());
            dom::set_text(EVAC_B, &ev.b.to_string());
            dom::set_text(EVAC_C, &ev.c.to_string());
            dom::set_attr(END, "data-score", &sim.score().to_string());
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
        let Some((cw, ch)) = self.gfx.prepare() else {
            return false;
        };
        let Some(sim) = self.sim() else {
            return false;
        };
        let (w, h) = (cw as f32, ch as f32);
        let map_w = if self.follow.is_some() {
            (w * 0.6).floor()
        } else {
            w
        };
        let b = sim.building();
        let map_vp = camera::map_view(b.width as f32, b.height as f32, map_w / h);
        let fp = self.follow.map(|i| self.camera(sim, i, (w - map_w) / h));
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
        if let Some(view_proj) = fp {
            views.push(View {
                viewport: Viewport {
                    x: map_w,
                    y: 0.0,
                    w: w - map_w,
                    h,
                },
                view_proj,
                boxes: &self.boxes_fp,
                key: self.scene_key * 2 + 2,
            });
        }
        let drew = self.gfx.draw((cw, ch), &views);
        if drew {
            self.forecast.drawn();
        }
        drew
    }
}

/// The connection status line (live sessions).
fn conn(state: &str, text: &str) {
    dom::set_attr(CONN, "data-state", state);
    dom::set_text(CONN, text);
}

fn notice(text: &str, code: &str) {
    dom::show(NOTICE, true);
    dom::set_text(NOTICE, text);
    dom::set_attr(NOTICE, "data-code", code);
}

pub async fn start(p: Params, control: Control) -> Result<(), String> {
    for id in [WATCH_CONTROLS, EVENT_PANEL] {
        dom::show(id, true);
    }
    dom::add_class(GAME, WATCH_MODE_CLASS);
    for id in [CHAT_INPUT, KEYS, CARRIED_BOX, ADVISOR_PANEL] {
        dom::show(id, false);
    }
    shell::launch(control, setup(p)).await
}

/// The source the URL names: a log to fetch, a live session, or the page's
/// own trial; with the download's file name.
async fn source(p: &Params) -> Result<(Source, Session, String), String> {
    let mut session = Session::new();
    if let Some(url) = &p.log {
        dom::set_attr(WATCH_SOURCE, "data-source", "log");
        dom::set_text(WATCH_SOURCE, &format!("replay of {url}"));
        dom::show(SEEK, true);
        let text = dom::fetch_text(url).await?;
        let lines = parse_log(&text).map_err(|e| format!("{url}: {e}"))?;
        session.extend(&lines);
        let mut play = Playback::new();
        play.extend(lines);
        play.seek(0)
            .map_err(|e| format!("{url} does not replay: {e}"))?;
        return Ok((Source::Log(play), session, "usar-replay.jsonl".to_string()));
    }
    if let Some(id) = &p.session {
        dom::set_attr(WATCH_SOURCE, "data-source", "live");
        dom::set_text(WATCH_SOURCE, &format!("live session {id}"));
        dom::show(CONN, true);
        for el in [SPEED, SEEK] {
            dom::show(el, false);
        }
        // The session id in the URL lets a proxy route by instance.
        let mut socket = Socket::new(&format!("/ws?{}", dom::query_arg("session", id)));
        socket.connect();
        conn("connecting", &format!("connecting to session {id}\u{2026}"));
        let live = Live {
            socket,
            session: id.clone(),
            protocol: p.protocol.unwrap_or(PROTOCOL_VERSION),
            play: Playback::new(),
            received: 0,
            stopped: None,
        };
        return Ok((
            Source::Live(live),
            session,
            format!("usar-session-{id}.jsonl"),
        ));
    }
    dom::set_attr(WATCH_SOURCE, "data-source", "local");
    let config = GridConfig {
        mission: p.mission.clone(),
        ..Default::default()
    };
    let seats = [Seat::Planner, Seat::Planner, Seat::Planner];
    let log = session::log_spec("web", &p.mission, p.seed, dom::unix_ms());
    let mut trial = Trial::new(TrialConfig::new(config, p.seed, seats).logged(log))
        .map_err(|e| e.to_string())?;
    session.extend(&trial.take_lines());
    let name = format!("usar-watch-{}-seed{}.jsonl", p.mission, p.seed);
    Ok((Source::Local(Box::new(trial)), session, name))
}

async fn setup(p: Params) -> Result<Rc<RefCell<Watch>>, String> {
    dom::set_text(ROLE, "spectator");
    dom::set_attr(ROLE, "data-role", "spectator");
    let (source, session, log_name) = source(&p).await?;
    let note = match &source {
        Source::Local(_) => "Watching an AI team: the three roles are faux-human agents",
        Source::Live(_) => "Watching a live session: people and AI teammates",
        Source::Log(_) => "Replaying a session log",
    };
    dom::set_text(AI_NOTE, note);
    dom::set_attr(AI_NOTE, "data-ai", "agents");
    let gfx = shell::gfx().await?;
    let mut w = Watch {
        source,
        vis: None,
        frames: Default::default(),
        boxes_map: Vec::new(),
        boxes_fp: Vec::new(),
        mems: Vec::new(),
        names: Vec::new(),
        follow: None,
        paused: false,
        step_once: 0,
        seek_to: None,
        clock: Clock::new(STEP_MS, MAX_STEPS_PER_FRAME, p.speed),
        session,
        gfx,
        ended_shown: false,
        forecast: Forecast::new(p.forecast),
        scene_key: 1,
    };
    w.ensure_view();
    if let Some(sel) = dom::select(SPEED) {
        let v = format!("{}", p.speed);
        sel.set_value(&v);
        if sel.value() != v {
            if let Ok(o) = dom::doc().create_element("option") {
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
    install(&w, log_name);
    Ok(w)
}

/// The `<select>` an event came from.
fn target_select(ev: &web_sys::Event) -> Option<HtmlSelectElement> {
    ev.target().and_then(|t| t.dyn_into().ok())
}

/// The playback controls, the follow menu, the seek slider, the log
/// download and the P / `.` keys.
fn install(w: &Rc<RefCell<Watch>>, log_name: String) {
    let g = w.clone();
    dom::on(PAUSE, "click", move |_| {
        let mut g = g.borrow_mut();
        let p = !g.paused;
        g.set_paused(p);
    });
    let g = w.clone();
    dom::on(STEP_ONCE, "click", move |_| {
        let mut g = g.borrow_mut();
        g.set_paused(true);
        g.step_once += 1;
    });
    let g = w.clone();
    dom::on(SPEED, "change", move |ev| {
        if let Some(s) = target_select(&ev) {
            let v: f64 = s.value().parse().unwrap_or(1.0);
            g.borrow_mut().clock.speed = v.clamp(0.05, 1000.0);
        }
    });
    let g = w.clone();
    dom::on(SEEK, "input", move |ev| {
        let v = ev
            .target()
            .and_then(|t| t.dyn_into::<HtmlInputElement>().ok())
            .and_then(|i| i.value().parse::<u32>().ok());
        if let Some(step) = v {
            g.borrow_mut().seek_to = Some(step);
        }
    });
    let g = w.clone();
    dom::on(FOLLOW, "change", move |ev| {
        if let Some(s) = target_select(&ev) {
            let mut g = g.borrow_mut();
            g.follow = s.value().parse::<usize>().ok().filter(|&i| i < N_AGENTS);
            g.refresh();
        }
    });
    let g = w.clone();
    dom::on(DOWNLOAD_LOG, "click", move |_| {
        if let Err(e) = dom::download(&log_name, g.borrow().session.text()) {
            shell::fail(&e);
        }
    });
    let g = w.clone();
    dom::on_keydown(&dom::window(), move |ev| {
        if dom::in_text_field(&ev) {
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
}
