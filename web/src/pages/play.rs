//! Hosted play (`?mode=play&team=CODE&role=…&name=…`; the server's
//! `/play?team=CODE` redirects here): the participant plays one seat of a
//! trial that runs on the server, next to people or AI teammates.
//!
//! The page holds no `Trial` and no simulator: only what the server sends
//! (`crate::remote::Remote`: the seat, the lobby, the latest frame, rebuilt
//! from deltas). It draws with the solo page's code
//! (`crate::participant::Participant`), so teammates' markers, chat and
//! positions in view appear as the frames carry them. Around it: the lobby
//! panel (seats, moving to a free seat, Start, Leave), quick-chat buttons,
//! the connection status, the lag indicator, and reconnection: on a lost
//! connection the page retries with backoff and its resume token, which it
//! keeps in `sessionStorage` so a reload takes the seat back too. An
//! embedding page may hand over the token instead (the config's `resume`: a
//! study's server issues it, so the seat is the one the study assigned).

use crate::dom::{
    self, AI_NOTE, CHAT_INPUT, CONN, DOWNLOAD_LOG, END, END_REASON, GAME, LAG, LEAVE, LOBBY,
    LOBBY_CLASS, LOBBY_NOTE, LOBBY_SEATS, LOBBY_START, MISSION, NOTICE, PLAY_MODE_CLASS,
    QUICK_CHAT, ROLE,
};
use crate::gfx::Gfx;
use crate::hud;
use crate::lobby;
use crate::participant::{self, Participant};
use crate::remote::{Inputs, Join, Refusal, Remote, Then, Update};
use crate::scene::Palette;
use crate::shell::{self, Control, Page, Params, Socket, SocketEvent};
use crate::target::Rules;
use std::cell::RefCell;
use std::rc::Rc;
use usar_core::catalog::Catalog;
use usar_core::grid::GridConfig;
use usar_core::log::StopReason;
use usar_core::protocol::{ClientMsg, ErrorCode, MAX_CHAT_CHARS, PROTOCOL_VERSION, Teammates};
use usar_core::role::Role;
use usar_core::trial::PlayerFrame;
use wasm_bindgen::JsCast;
use wasm_bindgen::closure::Closure;

/// How often the page measures the round trip (ms).
const PING_MS: f64 = 2000.0;
/// How often a resumed hello is tried while the seat is still open elsewhere.
const REHELLO_TRIES: u32 = 4;

struct Play {
    join: Join,
    /// The `sessionStorage` key of this team's resume token.
    token_key: String,
    /// The resume token the embedding page gave (config `resume`), used in
    /// place of the stored one; such a seat is never joined afresh.
    given: Option<String>,
    socket: Socket,
    remote: Remote,
    inputs: Inputs,
    /// The participant's screen, once the server named the mission.
    view: Option<Participant>,
    /// The mission and region the view was made for (`mission/region`).
    view_mission: String,
    /// The views' colours (`palette`).
    palette: Palette,
    gfx: Gfx,
    /// Why the page no longer reconnects (the end, a final refusal, leaving).
    stopped: Option<String>,
    /// The server's last refusal on this connection: if it then closes the
    /// connection, the page believes it rather than reconnecting.
    refused: Option<Refusal>,
    last_ping: f64,
    /// Page time of the latest frame, and the time between ticks.
    last_frame_at: f64,
    step_ms: f64,
    /// A resumed hello refused because the seat is still open elsewhere (the
    /// old page of a reload may not have closed yet): when to say hello
    /// again, and how many times it was tried.
    rehello_at: Option<f64>,
    rehello_tries: u32,
    /// The lobby as last drawn (seats, started).
    lobby_drawn: Option<(Vec<usar_core::protocol::SeatInfo>, bool, Option<Role>)>,
    /// The embedding page's controls and the events it hears.
    control: Control,
}

impl Play {
    fn token(&self) -> Option<String> {
        self.given
            .clone()
            .or_else(|| dom::session_get(&self.token_key))
    }

    /// Sends `msg` if the connection is open; false if not.
    fn send(&self, msg: &ClientMsg) -> bool {
        self.socket.send(&msg.encode())
    }

    fn connect(&mut self) {
        self.refused = None;
        self.socket.connect();
        let n = self.socket.backoff.failures;
        let text = if n == 0 {
            format!("connecting to team {}\u{2026}", self.join.team)
        } else {
            format!("reconnecting (attempt {})\u{2026}", n + 1)
        };
        conn("connecting", &text);
    }

    /// Stops for good: no reconnection after this.
    fn stop(&mut self, why: &str) {
        self.stopped = Some(why.to_string());
        self.socket.close();
        conn("closed", why);
    }

    /// Takes in what the socket did; true if the screen changed.
    fn take(&mut self, ev: SocketEvent, now: f64) -> bool {
        match ev {
            SocketEvent::Open => {
                let hello = self.join.hello(self.token().as_deref());
                self.send(&hello);
                // "open" is kept for a seat the server has given (Welcome).
                conn(
                    "joining",
                    &format!("joining team {}\u{2026}", self.join.team),
                );
                false
            }
            SocketEvent::Text(text) => {
                let update = self.remote.receive(&text, now);
                self.update(update, now)
            }
            SocketEvent::Closed { code, reason } => {
                self.inputs.clear();
                if self.stopped.is_some() {
                    return false;
                }
                if let Some(r) = self.refused.take()
                    && matches!(r.then, Then::Continue | Then::Stop)
                {
                    self.stop(&format!("the server closed the connection: {}", r.text));
                    return true;
                }
                let delay = self.socket.retry(now);
                let why = if reason.is_empty() {
                    format!("code {code}")
                } else {
                    reason
                };
                conn(
                    "retrying",
                    &format!(
                        "connection lost ({why}); reconnecting in {:.0} s",
                        (delay / 1000.0).ceil()
                    ),
                );
                true
            }
        }
    }

    /// Acts on one server message; true if the screen changed.
    fn update(&mut self, update: Update, now: f64) -> bool {
        match update {
            Update::Welcome => {
                let Some(w) = self.remote.welcome.clone() else {
                    return false;
                };
                dom::session_set(&self.token_key, &w.resume);
                self.socket.backoff.reset();
                self.rehello_tries = 0;
                self.step_ms = 250.0 / w.speed.max(1) as f64;
                dom::set_text(ROLE, w.role.name());
                dom::set_attr(ROLE, "data-role", w.role.name());
                // The environment the team plays (its region and rules), as
                // the server says; an older server's is the mission's whole
                // building with the default rules.
                let config = w.config.clone().unwrap_or_else(|| GridConfig {
                    mission: w.mission.clone(),
                    ..GridConfig::default()
                });
                let key = format!("{}/{}", w.mission, config.region);
                if self.view.is_none() || self.view_mission != key {
                    match Catalog::shared().scenario(&w.mission, &config.region) {
                        Ok(scenario) => {
                            // Public facts: the victims of each type, the
                            // rules and points the briefing gives.
                            let totals = hud::victim_totals(&scenario.mission);
                            let rules = Rules::of_mission(&config, &scenario.mission);
                            let plan = scenario.into_plan();
                            dom::set_text(MISSION, &plan.mission_name);
                            let hfov = (2.0 * config.fov.half_angle_deg).to_radians();
                            let mut view =
                                Participant::with_fov(plan.building, self.remote.roles(), hfov);
                            view.rules = rules;
                            view.totals = Some(totals);
                            view.set_palette(self.palette);
                            // Sound, map zoom and key help are installed
                            // once; a new mission's view takes them over.
                            match self.view.take() {
                                Some(old) => view.adopt_input(&old),
                                None => view.install_input(),
                            }
                            self.view = Some(view);
                            self.view_mission = key;
                        }
                        Err(e) => {
                            let msg = format!("the server's mission cannot be drawn: {e}");
                            notice(&msg, "mission");
                            self.stop(&msg);
                            return true;
                        }
                    }
                }
                quick_chat(&w.quick_chat);
                conn(
                    "open",
                    &format!("connected: team {}, {}", w.team, w.role.name()),
                );
                dom::set_attr(CONN, "data-seat", &w.seat.to_string());
                self.draw_lobby();
                true
            }
            Update::Lobby => {
                if let Some(v) = self.view.as_mut() {
                    v.mem.roles = self.remote.roles();
                }
                self.draw_lobby();
                true
            }
            Update::Recall(cells) => {
                if let Some(v) = self.view.as_mut() {
                    v.mem.recall(&cells);
                    dom::set_attr(CONN, "data-recalled", &v.mem.seen_cells().to_string());
                }
                true
            }
            Update::Frame => {
                let (Some(f), Some(v)) = (self.remote.frame.as_ref(), self.view.as_mut()) else {
                    return false;
                };
                v.observe(f);
                let seats = &self.remote.seats;
                participant::show_messages(f, &self.join.name, false, |id| {
                    lobby::sender_name(seats, id)
                });
                self.control.frame(f, |id| lobby::sender_name(seats, id));
                if let Some(msg) = self.inputs.frame(f.step) {
                    self.send(&msg);
                }
                self.last_frame_at = now;
                if self.lobby_drawn.as_ref().is_some_and(|l| !l.1) {
                    self.draw_lobby();
                }
                true
            }
            Update::Log(_) => false,
            Update::Pong => {
                if let Some(l) = self.remote.lag {
                    dom::set_text(LAG, &l.text());
                    dom::set_attr(LAG, "data-rtt-ms", &format!("{:.0}", l.rtt_ms));
                    dom::set_attr(LAG, "data-behind", &l.behind.to_string());
                }
                self.send(&self.remote.report(page_hidden()));
                false
            }
            Update::Ended => {
                self.stopped = Some("the mission is over".to_string());
                conn("closed", "the mission is over");
                true
            }
            Update::Refused(r)
                if r.code == ErrorCode::RoleTaken
                    && self.remote.welcome.is_none()
                    && self.token().is_some()
                    && self.rehello_tries < REHELLO_TRIES =>
            {
                // Our own seat, still open in the page we reloaded from (or
                // in another tab): try again shortly, then believe it.
                self.rehello_tries += 1;
                self.rehello_at = Some(now + 1000.0);
                conn("joining", &format!("{} Trying again\u{2026}", r.text));
                false
            }
            Update::Refused(r) => {
                notice(&r.text, &format!("{:?}", r.code));
                match r.then {
                    Then::Continue => self.refused = Some(r),
                    Then::Stop => self.stop(&r.text),
                    // A seat the embedding page assigned is that seat or none.
                    Then::JoinAfresh if self.given.is_some() => {
                        let text = r.text.strip_suffix("; joining afresh.").map_or_else(
                            || r.text.clone(),
                            |t| format!("{t}; this page takes no other seat."),
                        );
                        notice(&text, &format!("{:?}", r.code));
                        self.stop(&text);
                    }
                    Then::JoinAfresh => {
                        dom::session_remove(&self.token_key);
                        if !self.send(&self.join.hello(None)) {
                            self.connect();
                        }
                    }
                    Then::Reconnect => {
                        self.socket.close();
                        self.socket.retry(now);
                        conn("retrying", &r.text);
                    }
                }
                true
            }
            Update::Broken(e) => {
                notice(
                    &format!("out of step with the server ({e}); reconnecting"),
                    "broken",
                );
                self.inputs.clear();
                self.socket.close();
                self.socket.retry(now);
                conn("retrying", "out of step with the server; reconnecting");
                true
            }
        }
    }

    /// The lobby panel: a row per seat, buttons for the free seats and Start
    /// before the mission, the note under them.
    fn draw_lobby(&mut self) {
        let started = self.remote.started();
        let me = self.remote.welcome.as_ref().map(|w| w.role);
        let key = (self.remote.seats.clone(), started, me);
        if self.lobby_drawn.as_ref() == Some(&key) {
            return;
        }
        self.lobby_drawn = Some(key);
        dom::show(LOBBY, true);
        dom::clear(LOBBY_SEATS);
        let Some(list) = dom::el(LOBBY_SEATS) else {
            return;
        };
        for row in lobby::rows(&self.remote.seats, me, started) {
            let Ok(li) = dom::doc().create_element("li") else {
                continue;
            };
            li.set_text_content(Some(&row.text()));
            for (k, v) in [
                ("data-role", row.role.name()),
                ("data-state", row.state),
                ("data-me", if row.me { "true" } else { "false" }),
                ("data-ready", if row.ready { "true" } else { "false" }),
            ] {
                let _ = li.set_attribute(k, v);
            }
            if row.can_take {
                let label = format!("take the {} seat", row.role.name());
                dom::button(&li, &label, &[("data-take", row.role.name())]);
            }
            let _ = list.append_child(&li);
        }
        dom::set_text(LOBBY_NOTE, &lobby::note(&self.remote.seats, started));
        dom::show(LOBBY_START, !started);
        // Before the start the lobby is the page: it sits in the middle.
        if started {
            dom::remove_class(GAME, LOBBY_CLASS);
        } else {
            dom::add_class(GAME, LOBBY_CLASS);
        }
    }

    /// The mission's end: the end screen from the server's `Ended` (or the
    /// last frame).
    fn show_end(&mut self) {
        let Some(view) = self.view.as_mut() else {
            return;
        };
        let (score, ev, reason) = match (&self.remote.ended, &self.remote.frame) {
            (Some(e), _) => (e.score, e.evacuated, Some(e.reason)),
            (None, Some(f)) => (f.score, f.evacuated, None),
            (None, None) => return,
        };
        self.control.end(
            reason.unwrap_or(StopReason::Completed),
            self.remote.frame.as_ref(),
            0,
        );
        if view.show_end(score, [ev.a, ev.b, ev.c]) {
            let reason = match reason {
                Some(StopReason::Completed) | None => "The mission clock ran out.",
                Some(StopReason::Aborted) => "The mission was stopped early.",
                Some(StopReason::Interrupted) => {
                    "The server was interrupted; the mission ended there."
                }
            };
            dom::set_text(END_REASON, reason);
            dom::set_attr(END, "data-score", &score.to_string());
        }
    }

    fn leave(&mut self) {
        self.send(&ClientMsg::Leave);
        dom::session_remove(&self.token_key);
        self.stop("you left the team");
    }
}

impl Page for Play {
    fn advance(&mut self, _t: f64, _run: bool) -> bool {
        let now = dom::now();
        let mut changed = false;
        if self.stopped.is_none() && self.socket.advance(now) {
            self.connect();
        }
        for ev in self.socket.poll() {
            changed |= self.take(ev, now);
        }
        if let Some(at) = self.rehello_at
            && now >= at
        {
            self.rehello_at = None;
            let hello = self.join.hello(self.token().as_deref());
            if !self.send(&hello) {
                self.connect();
            }
        }
        if let Some(at) = self.socket.retry_at() {
            let left = ((at - now) / 1000.0).ceil().max(0.0);
            dom::set_attr(CONN, "data-retry-s", &format!("{left:.0}"));
        }
        if self.socket.is_open() && self.remote.welcome.is_some() && now - self.last_ping >= PING_MS
        {
            self.last_ping = now;
            let ping = self.remote.ping(now);
            self.send(&ping);
        }
        changed
    }

    fn refresh(&mut self) {
        if let (Some(v), Some(f)) = (self.view.as_mut(), self.remote.frame.as_ref()) {
            v.refresh(f);
        }
    }

    fn hud(&mut self) {
        match (self.view.as_mut(), self.remote.frame.as_ref()) {
            (Some(v), Some(f)) => {
                let hud = v.hud(f, &self.gfx);
                shell::status(hud.phase, hud.step, &hud.status);
                if hud.ended() {
                    self.show_end();
                }
            }
            _ if self.remote.welcome.is_some() && self.remote.ended.is_none() => {
                shell::status("lobby", 0, "waiting in the lobby")
            }
            _ => {}
        }
        if self.remote.ended.is_some() {
            self.show_end();
        }
    }

    /// The server waits for a hello and the pings; a hidden tab still
    /// answers them.
    fn background(&self) -> bool {
        true
    }

    fn frame(&self) -> Option<&PlayerFrame> {
        self.remote.frame.as_ref()
    }

    /// Leaves the team (the server keeps the log and the mission goes on
    /// for the others).
    fn end(&mut self) {
        if self.stopped.is_none() {
            self.leave();
        }
        let (frame, reason) = (self.remote.frame.as_ref(), StopReason::Aborted);
        self.control.end(reason, frame, 0);
    }

    fn unpausable(&self) -> Option<&'static str> {
        Some("a hosted mission runs on the server's clock")
    }

    fn draw(&mut self) -> bool {
        let (Some(v), Some(f)) = (self.view.as_mut(), self.remote.frame.as_ref()) else {
            return false;
        };
        let t = ((dom::now() - self.last_frame_at) / self.step_ms).clamp(0.0, 1.0) as f32;
        v.draw(f, &mut self.gfx, t)
    }
}

/// The connection status line.
fn conn(state: &str, text: &str) {
    dom::set_attr(CONN, "data-state", state);
    dom::set_text(CONN, text);
}

/// A refusal or failure in words, where the participant looks.
fn notice(text: &str, code: &str) {
    dom::show(NOTICE, true);
    dom::set_text(NOTICE, text);
    dom::set_attr(NOTICE, "data-code", code);
}

/// The quick-chat buttons the server offers.
fn quick_chat(options: &[usar_core::protocol::QuickChatOption]) {
    dom::clear(QUICK_CHAT);
    let Some(root) = dom::el(QUICK_CHAT) else {
        return;
    };
    let buttons = lobby::quick_chat(options);
    dom::show(QUICK_CHAT, !buttons.is_empty());
    for (label, command) in buttons {
        dom::button(
            &root,
            &label,
            &[("data-command", &command), ("title", &command)],
        );
    }
}

pub async fn start(p: Params, control: Control) -> Result<(), String> {
    dom::add_class(GAME, PLAY_MODE_CLASS);
    dom::show(DOWNLOAD_LOG, false);
    dom::show(CONN, true);
    dom::show(LAG, true);
    dom::set_attr(AI_NOTE, "data-ai", "server");
    let note = if p.options.teammates == Some(Teammates::Learned) {
        dom::set_attr(AI_NOTE, "data-teammates", "learned");
        "Hosted play: your teammates are people, or learned teammates in the free seats \
         (if this page makes the team)"
    } else {
        "Hosted play: your teammates are people, or AI teammates in the free seats"
    };
    dom::set_text(AI_NOTE, note);
    conn("connecting", "connecting\u{2026}");
    if p.team.is_empty() {
        let no_team = async {
            Err::<Rc<RefCell<Play>>, String>(
                "no team code: open /play?team=CODE (any code; teammates use the same)".into(),
            )
        };
        return shell::launch(control, no_team).await;
    }
    shell::launch(control.clone(), setup(p, control)).await
}

async fn setup(p: Params, control: Control) -> Result<Rc<RefCell<Play>>, String> {
    let gfx = shell::gfx().await?;
    let join = Join {
        team: p.team.clone(),
        role: p.role_choice,
        name: p.name.clone(),
        options: Some(p.options.clone()),
        protocol: p.protocol.unwrap_or(PROTOCOL_VERSION),
    };
    let mut play = Play {
        token_key: format!("usar-resume-{}", p.team),
        given: p.resume.clone(),
        remote: Remote::claiming(join.protocol),
        join,
        // The team code in the URL lets a proxy route every member of a
        // team to the same server (docs/hosting.md); the server reads the hello.
        socket: Socket::at(
            p.server.as_deref(),
            &format!("/ws?{}", dom::query_arg("team", &p.team)),
        ),
        inputs: Inputs::default(),
        view: None,
        view_mission: String::new(),
        palette: Palette::parse(&p.palette).unwrap_or_default(),
        gfx,
        stopped: None,
        refused: None,
        last_ping: f64::NEG_INFINITY,
        last_frame_at: 0.0,
        step_ms: 250.0,
        rehello_at: None,
        rehello_tries: 0,
        lobby_drawn: None,
        control,
    };
    shell::status("connecting", 0, "connecting");
    play.connect();
    let play = Rc::new(RefCell::new(play));
    install(&play);
    Ok(play)
}

/// Keys and chat box (through the shared participant code), the lobby's
/// buttons, the quick-chat buttons and Leave.
/// The window's key handler holds the page weakly, so a destroyed mission
/// hears no more keys (the other handlers go with the mission's elements).
fn install(play: &Rc<RefCell<Play>>) {
    let keys = Rc::downgrade(play);
    let chat = play.clone();
    participant::install_keys(
        move |input| {
            let Some(g) = keys.upgrade() else { return };
            let mut g = g.borrow_mut();
            let held = match &g.remote.frame {
                Some(f) if g.remote.playing() => f.step,
                _ => return,
            };
            if let Some(msg) = g.inputs.press(held, input) {
                g.send(&msg);
            }
        },
        move |text| send_chat(&chat.borrow(), text),
    );
    let g = play.clone();
    dom::on(LOBBY_SEATS, "click", move |ev| {
        if let Some(role) = dom::target_attr(&ev, "data-take").and_then(|r| Role::from_name(&r)) {
            g.borrow().send(&ClientMsg::Role { role });
        }
    });
    let g = play.clone();
    dom::on(LOBBY_START, "click", move |_| {
        g.borrow().send(&ClientMsg::Start);
        dom::set_attr(LOBBY_START, "data-sent", "true");
    });
    let g = play.clone();
    dom::on(QUICK_CHAT, "click", move |ev| {
        if let Some(command) = dom::target_attr(&ev, "data-command") {
            send_chat(&g.borrow(), &command);
        }
    });
    let g = play.clone();
    dom::on(LEAVE, "click", move |_| g.borrow_mut().leave());
    // The console counts the times the page was hidden (another tab, a
    // minimized window); a hidden page draws no frames, so it is told here.
    let g = Rc::downgrade(play);
    if let Some(doc) = web_sys::window().and_then(|w| w.document()) {
        let cb = Closure::<dyn FnMut()>::new(move || {
            if let Some(g) = g.upgrade() {
                let g = g.borrow();
                if g.remote.welcome.is_some() {
                    g.send(&g.remote.report(page_hidden()));
                }
            }
        });
        let _ =
            doc.add_event_listener_with_callback("visibilitychange", cb.as_ref().unchecked_ref());
        cb.forget();
    }
}

/// The page is hidden now (`document.hidden`).
fn page_hidden() -> bool {
    web_sys::window()
        .and_then(|w| w.document())
        .is_some_and(|d| d.hidden())
}

/// A chat line (or slash command, which the server expands) to everyone.
fn send_chat(g: &Play, text: &str) {
    let chars = text.chars().count();
    if chars > MAX_CHAT_CHARS {
        dom::advisor_line(&format!(
            "chat not sent: {chars} characters, the limit is {MAX_CHAT_CHARS}"
        ));
        return;
    }
    let msg = ClientMsg::Chat {
        text: text.to_string(),
        to: Vec::new(),
    };
    if g.send(&msg) {
        dom::set_attr(CHAT_INPUT, "data-posted", "server");
    } else {
        dom::advisor_line("chat not sent: not connected");
    }
}
