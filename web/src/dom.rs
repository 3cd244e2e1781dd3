//! The DOM layer: the page's element ids and small helpers over `web_sys`.
//!
//! Every element id the Rust code touches is a constant here, so a renamed id
//! in `game.html` (or one the end-to-end tests look for) has one place to
//! change, and `grep` finds every user. This module imports nothing else from
//! the crate; everything above it (drawing, shell, pages) may use it.

use wasm_bindgen::JsCast;
use wasm_bindgen::prelude::*;
use web_sys::{
    Document, Element, EventTarget, HtmlElement, HtmlInputElement, HtmlSelectElement,
    KeyboardEvent, Window,
};

/// The mission's screen (the HUD, the canvas, the side panels, the end
/// screen), which `Mission.create` puts into the element it is given.
pub const GAME_HTML: &str = include_str!("game.html");

// The game screen and its HUD.
/// The game screen; its class selects the mode's layout.
pub const GAME: &str = "game";
/// Phase and countdown (text), `data-phase`, `data-step`, `data-error`.
pub const STATUS: &str = "status";
pub const SCORE: &str = "score";
/// The participant's role (`data-role`).
pub const ROLE: &str = "role";
pub const MISSION: &str = "mission";
/// Where the participant is (`data-cell`, `data-dir`), or what each agent does.
pub const POSE: &str = "pose";
pub const CARRIED_BOX: &str = "carried-box";
pub const CARRIED: &str = "carried";
pub const MARKERS_BOX: &str = "markers-box";
/// Marker count (`data-count`, `data-mine`, `data-last-*`).
pub const MARKERS: &str = "markers";
/// The graphics backend in use (`data-backend`).
pub const BACKEND: &str = "backend";
/// Frame statistics and context losses (`data-*`).
pub const PERF: &str = "perf";
/// The projected final score (`data-state`: off, waiting, loading, ready,
/// failed; `data-m1`, `data-low`, `data-high`, `data-window`).
pub const FORECAST: &str = "forecast";
pub const FORECAST_M1: &str = "forecast-m1";
/// Victims evacuated by type out of the mission's (`data-a`, `data-b`, `data-c`).
pub const EVACUATED: &str = "evacuated";
/// The sound toggle (`data-muted`; `data-audio`: locked until the
/// participant has interacted with the page, then ready or unavailable).
pub const MUTE: &str = "mute";
/// Opens the fuller key help.
pub const HELP_TOGGLE: &str = "help-toggle";
/// What is in front and what Space and E would do (`data-object`,
/// `data-space`, `data-e`: acts, refused, depends; `data-refusal`: why the
/// last action did nothing; `data-x`, `data-y`: where the cell in front is
/// drawn, CSS pixels in the canvas).
pub const TARGET: &str = "target";
/// The centre of the first-person view.
pub const CROSSHAIR: &str = "crosshair";
/// Teammates' role names over the first-person view (`data-count`).
pub const FP_LABELS: &str = "fp-labels";
/// Notes over the dynamic map: victims as last seen, how long ago (`data-count`).
pub const MAP_NOTES: &str = "map-notes";
/// The role's one-line card (`data-role`).
pub const ROLE_CARD: &str = "role-card";
/// The on-screen cue of a signal reading (`data-beeps`, `data-result`).
pub const CUE: &str = "cue";
/// The guided tutorial (`data-step`, `data-done`).
pub const TUTORIAL: &str = "tutorial";
pub const TUTORIAL_TEXT: &str = "tutorial-text";
/// Who the AI teammates are (`data-ai`).
pub const AI_NOTE: &str = "ai-note";

// Watch-mode controls.
pub const WATCH_CONTROLS: &str = "watch-controls";
/// Pause / resume button (`data-paused`).
pub const PAUSE: &str = "pause";
pub const STEP_ONCE: &str = "step-once";
/// Playback speed menu.
pub const SPEED: &str = "speed";
/// Which agent the first-person view follows.
pub const FOLLOW: &str = "follow";
/// Replay of a log: the step slider (`max`, `value`).
pub const SEEK: &str = "seek";
/// Where the watch view's trial comes from (`data-source`: `local`, `live`, `log`).
pub const WATCH_SOURCE: &str = "watch-source";

// Hosted play.
/// The connection's state (text; `data-state`: `connecting`, `open`,
/// `retrying`, `closed`).
pub const CONN: &str = "conn";
/// Round trip and ticks behind (text; `data-rtt-ms`, `data-behind`).
pub const LAG: &str = "lag";
/// What the server refused or what went wrong, in words (`data-code`).
pub const NOTICE: &str = "notice";
/// The lobby panel: seats, seat buttons, the Start and Leave buttons.
pub const LOBBY: &str = "lobby";
pub const LEAVE: &str = "leave";
/// One `li` per seat (`data-role`, `data-state`, `data-me`, `data-ready`).
pub const LOBBY_SEATS: &str = "lobby-seats";
pub const LOBBY_NOTE: &str = "lobby-note";
pub const LOBBY_START: &str = "lobby-start";
/// Quick-chat buttons (`data-command`).
pub const QUICK_CHAT: &str = "quick-chat";

// The views.
/// The canvas both views are drawn into.
pub const VIEW: &str = "view";
/// Room names over the dynamic map (`data-count`).
pub const ROOM_LABELS: &str = "room-labels";

// Side panels.
pub const EVENT_PANEL: &str = "event-panel";
pub const EVENT_TICKER: &str = "event-ticker";
pub const GRAPH_PANEL: &str = "graph-panel";
pub const GRAPH_ACTIONS: &str = "graph-actions";
/// The advisor panel (`data-mode`: off, rules, on; `data-gate`: off,
/// waiting, loading, ready, failed, and `data-gate-error`).
pub const ADVISOR_PANEL: &str = "advisor-panel";
/// The advisor's lines: interventions (class `intervention`, `data-type`,
/// `data-time`) and teammates' requests to the participant.
pub const ADVISOR_LOG: &str = "advisor-log";
pub const CHAT_PANEL: &str = "chat-panel";
pub const CHAT_LOG: &str = "chat-log";
/// The chat box (`data-posted`).
pub const CHAT_INPUT: &str = "chat-input";
/// The key help.
pub const KEYS: &str = "keys";

// End screen.
pub const END: &str = "end";
pub const FINAL_SCORE: &str = "final-score";
pub const EVAC_A: &str = "evac-a";
pub const EVAC_B: &str = "evac-b";
pub const EVAC_C: &str = "evac-c";
/// The session-log download (`data-lines`, `data-error`).
pub const DOWNLOAD_LOG: &str = "download-log";

/// The end screen's reason line.
pub const END_REASON: &str = "end-reason";

/// Classes of [`GAME`] that select a mode's layout (styled in `index.html`).
pub const WATCH_MODE_CLASS: &str = "watch-mode";
pub const GRAPH_MODE_CLASS: &str = "graph-mode";
pub const PLAY_MODE_CLASS: &str = "play-mode";
/// Hosted play before the mission starts (the lobby in the middle).
pub const LOBBY_CLASS: &str = "in-lobby";

pub fn window() -> Window {
    web_sys::window().expect("a browser window")
}

pub fn doc() -> Document {
    window().document().expect("a document")
}

pub fn el(id: &str) -> Option<Element> {
    doc().get_element_by_id(id)
}

/// The element `id` as a `<select>`.
pub fn select(id: &str) -> Option<HtmlSelectElement> {
    el(id).and_then(|e| e.dyn_into().ok())
}

/// The element `id` as an `<input>`.
pub fn input(id: &str) -> Option<HtmlInputElement> {
    el(id).and_then(|e| e.dyn_into().ok())
}

pub fn set_text(id: &str, text: &str) {
    if let Some(e) = el(id) {
        e.set_text_content(Some(text));
    }
}

pub fn set_attr(id: &str, name: &str, value: &str) {
    if let Some(e) = el(id) {
        let _ = e.set_attribute(name, value);
    }
}

pub fn show(id: &str, visible: bool) {
    if let Some(e) = el(id) {
        let _ = if visible {
            e.remove_attribute("hidden")
        } else {
            e.set_attribute("hidden", "")
        };
    }
}

pub fn remove_class(id: &str, class: &str) {
    if let Some(e) = el(id) {
        let _ = e.class_list().remove_1(class);
    }
}

pub fn add_class(id: &str, class: &str) {
    if let Some(e) = el(id) {
        let _ = e.class_list().add_1(class);
    }
}

/// Removes every child of the element `id`.
pub fn clear(id: &str) {
    if let Some(e) = el(id) {
        e.set_text_content(None);
    }
}

/// Appends a `<button>` labelled `label` (as text) to `parent`, with the
/// attributes `attrs` (its clicks are handled by a listener on a parent).
pub fn button(parent: &Element, label: &str, attrs: &[(&str, &str)]) -> Option<Element> {
    let b = doc().create_element("button").ok()?;
    let _ = b.set_attribute("type", "button");
    for (k, v) in attrs {
        let _ = b.set_attribute(k, v);
    }
    b.set_text_content(Some(label));
    let _ = parent.append_child(&b);
    Some(b)
}

/// The attribute `name` of the element an event came from.
pub fn target_attr(ev: &web_sys::Event, name: &str) -> Option<String> {
    ev.target()?.dyn_into::<Element>().ok()?.get_attribute(name)
}

/// `sessionStorage[key]` (per tab; survives a reload).
pub fn session_get(key: &str) -> Option<String> {
    window().session_storage().ok()??.get_item(key).ok()?
}

pub fn session_set(key: &str, value: &str) {
    if let Ok(Some(s)) = window().session_storage() {
        let _ = s.set_item(key, value);
    }
}

pub fn session_remove(key: &str) {
    if let Ok(Some(s)) = window().session_storage() {
        let _ = s.remove_item(key);
    }
}

/// `key=value` as a URL query argument, the value percent-encoded.
pub fn query_arg(key: &str, value: &str) -> String {
    format!("{key}={}", js_sys::encode_uri_component(value))
}

/// The WebSocket URL of `path` on the page's own origin (`wss:` when the page
/// is `https:`).
pub fn ws_url(path: &str) -> String {
    let loc = window().location();
    let scheme = match loc.protocol().as_deref() {
        Ok("https:") => "wss:",
        _ => "ws:",
    };
    format!("{scheme}//{}{path}", loc.host().unwrap_or_default())
}

/// Fetches `url` as text (an error names the URL and the HTTP status).
pub async fn fetch_text(url: &str) -> Result<String, String> {
    use wasm_bindgen_futures::JsFuture;
    let fail = |e: JsValue| {
        format!(
            "fetching {url}: {}",
            e.as_string().unwrap_or_else(|| format!("{e:?}"))
        )
    };
    let resp = JsFuture::from(window().fetch_with_str(url))
        .await
        .map_err(fail)?;
    let resp: web_sys::Response = resp.dyn_into().map_err(fail)?;
    if !resp.ok() {
        return Err(format!(
            "fetching {url}: HTTP {} {}",
            resp.status(),
            resp.status_text()
        ));
    }
    let text = JsFuture::from(resp.text().map_err(fail)?)
        .await
        .map_err(fail)?;
    text.as_string()
        .ok_or_else(|| format!("fetching {url}: the body is not text"))
}

/// Page time in milliseconds (`performance.now()`).
pub fn now() -> f64 {
    window().performance().map_or(0.0, |p| p.now())
}

/// Wall-clock time for log timestamps (unix milliseconds).
pub fn unix_ms() -> i64 {
    js_sys::Date::now() as i64
}

/// Calls `f` on every `event` of the element `id` (if there is one).
pub fn on(id: &str, event: &str, f: impl FnMut(web_sys::Event) + 'static) {
    if let Some(e) = el(id) {
        let cb = Closure::<dyn FnMut(web_sys::Event)>::new(f);
        let _ = e.add_event_listener_with_callback(event, cb.as_ref().unchecked_ref());
        cb.forget();
    }
}

/// Calls `f` on every `keydown` reaching `target`.
pub fn on_keydown(target: &EventTarget, f: impl FnMut(KeyboardEvent) + 'static) {
    let cb = Closure::<dyn FnMut(KeyboardEvent)>::new(f);
    let _ = target.add_event_listener_with_callback("keydown", cb.as_ref().unchecked_ref());
    cb.forget();
}

/// The event comes from a text field (typing there is not a game key).
pub fn in_text_field(ev: &web_sys::Event) -> bool {
    ev.target()
        .and_then(|t| t.dyn_into::<Element>().ok())
        .is_some_and(|t| matches!(t.tag_name().as_str(), "INPUT" | "TEXTAREA" | "SELECT"))
}

/// Puts a line with `text` at the top of the list `id`, keeping at most `keep`
/// lines; returns the new line (for attributes).
pub fn prepend_line(id: &str, text: &str, keep: u32) -> Option<Element> {
    let list = el(id)?;
    let li = doc().create_element("li").ok()?;
    li.set_text_content(Some(text));
    let _ = list.insert_before(&li, list.first_child().as_ref());
    while list.child_element_count() > keep {
        if let Some(l) = list.last_element_child() {
            l.remove();
        }
    }
    Some(li)
}

/// Appends a line to the chat log.
pub fn chat_line(from: &str, text: &str) {
    let (Some(log), d) = (el(CHAT_LOG), doc()) else {
        return;
    };
    if let Ok(li) = d.create_element("li") {
        let _ = li.set_attribute("data-from", from);
        li.set_text_content(Some(&format!("{from}: {text}")));
        let _ = log.append_child(&li);
        log.set_scroll_top(log.scroll_height());
    }
}

/// Appends a line to the advisor panel.
pub fn advisor_line(text: &str) {
    append_advisor(text);
}

/// Appends an advisor's intervention to the advisor panel: the mission time
/// (`timer`, the countdown) and `content`, as a line of class
/// `intervention` with `data-type` (its kind) and `data-time`.
pub fn intervention_line(timer: &str, kind: &str, content: &str) {
    if let Some(li) = append_advisor(&format!("[{timer}] {content}")) {
        let _ = li.set_attribute("class", "intervention");
        let _ = li.set_attribute("data-type", kind);
        let _ = li.set_attribute("data-time", timer);
    }
}

/// Appends a line to the advisor panel, keeping its last 30.
fn append_advisor(text: &str) -> Option<Element> {
    let log = el(ADVISOR_LOG)?;
    let li = doc().create_element("li").ok()?;
    li.set_text_content(Some(text));
    let _ = log.append_child(&li);
    while log.child_element_count() > 30 {
        if let Some(f) = log.first_element_child() {
            f.remove();
        }
    }
    log.set_scroll_top(log.scroll_height());
    Some(li)
}

/// Offers `text` as a file download named `name`.
pub fn download(name: &str, text: &str) -> Result<(), String> {
    let parts = js_sys::Array::of1(&JsValue::from_str(text));
    let opts = web_sys::BlobPropertyBag::new();
    opts.set_type("application/x-ndjson");
    let blob = web_sys::Blob::new_with_str_sequence_and_options(&parts, &opts)
        .map_err(|_| "cannot make a Blob")?;
    let url = web_sys::Url::create_object_url_with_blob(&blob).map_err(|_| "no object URL")?;
    let a: HtmlElement = doc()
        .create_element("a")
        .map_err(|_| "no anchor")?
        .dyn_into()
        .map_err(|_| "no anchor")?;
    let _ = a.set_attribute("href", &url);
    let _ = a.set_attribute("download", name);
    a.click();
    let _ = web_sys::Url::revoke_object_url(&url);
    Ok(())
}
