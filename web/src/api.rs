//! The JavaScript API: the one entry point of the wasm package, used by the
//! page's own `index.html` and by any page that embeds a mission (jsPsych,
//! Empirica, a plain page; `docs/embedding.md`).
//!
//! `Mission.create(element, config)` checks a plain config object
//! ([`Config`]), puts the mission's screen into `element` and sets the mode
//! up; `start`, `pause`, `end` and `destroy` control it; `on` subscribes to
//! its events ([`crate::shell::Event`]); `frame`, `log` and `summary` read it.
//! Everything crosses the boundary with `serde_wasm_bindgen`, so JavaScript
//! gets plain objects. A bad config is a JS `Error` whose message names the
//! field and the allowed values (and whose `field` property is the field),
//! never a panic.
//!
//! The screen's element ids are the page's (`crate::dom`), so a document
//! holds one mission at a time: a second `create` is refused until the first
//! is destroyed (or failed).

use crate::dom;
use crate::pages;
use crate::shell::{self, Config, ConfigError, Control, State};
use serde::Serialize;
use std::cell::RefCell;
use usar_core::log::StopReason;
use wasm_bindgen::JsCast;
use wasm_bindgen::prelude::*;

/// The API's version (semantic versioning: a new major version breaks
/// configs or events written for the old one).
pub const API_VERSION: &str = "1.0.0";

#[wasm_bindgen(typescript_custom_section)]
const TS_TYPES: &str = include_str!("api.d.ts");

thread_local! {
    /// The mission in this document, if any.
    static CURRENT: RefCell<Option<Control>> = const { RefCell::new(None) };
}

/// The version of this API, `MAJOR.MINOR.PATCH`.
#[wasm_bindgen(js_name = apiVersion)]
pub fn api_version() -> String {
    API_VERSION.to_string()
}

/// A JS `Error` with `message` and a `field` property.
fn field_error(e: &ConfigError) -> JsValue {
    let err = js_sys::Error::new(&e.message);
    let _ = js_sys::Reflect::set(&err, &"field".into(), &e.field.as_str().into());
    err.into()
}

fn error(msg: &str) -> JsValue {
    js_sys::Error::new(msg).into()
}

/// A plain JS object (maps as objects, 64-bit integers as numbers).
fn to_js(value: &impl Serialize) -> Result<JsValue, JsValue> {
    value
        .serialize(&serde_wasm_bindgen::Serializer::json_compatible())
        .map_err(|e| error(&e.to_string()))
}

/// Reads a config object (`undefined` or `null` is the empty config).
fn read_config(config: JsValue) -> Result<Config, ConfigError> {
    if config.is_undefined() || config.is_null() {
        return Ok(Config::default());
    }
    if !config.is_object() || js_sys::Array::is_array(&config) {
        let got = config.js_typeof().as_string().unwrap_or_default();
        return Err(ConfigError::from_serde("", &format!("got a {got}")));
    }
    // serde_wasm_bindgen reads an object by the struct's field names, so it
    // never sees a misspelt key: look for one first.
    let obj: &js_sys::Object = config.unchecked_ref();
    for key in js_sys::Object::keys(obj).iter() {
        let key = key.as_string().unwrap_or_default();
        if !shell::FIELDS.contains(&key.as_str()) {
            return Err(ConfigError::from_serde(
                "",
                &format!("unknown field `{key}`"),
            ));
        }
    }
    let de = serde_wasm_bindgen::Deserializer::from(config);
    serde_path_to_error::deserialize(de).map_err(|e| {
        // serde_wasm_bindgen's errors are JS Errors, which print as "Error: …".
        let inner = e.inner().to_string();
        let inner = inner.strip_prefix("Error: ").unwrap_or(&inner);
        ConfigError::from_serde(&e.path().to_string(), inner)
    })
}

/// Checks `config` and returns it with the defaults filled in (a seed drawn
/// from the browser's entropy when it names none), as `Mission.config`
/// would; throws an `Error` naming the field otherwise. Starts nothing.
#[wasm_bindgen(js_name = resolveConfig, unchecked_return_type = "MissionConfig")]
pub fn resolve_config(
    #[wasm_bindgen(unchecked_param_type = "MissionConfig")] config: JsValue,
) -> Result<JsValue, JsValue> {
    let c = read_config(config).map_err(|e| field_error(&e))?;
    let (resolved, _) = c
        .resolve(shell::entropy_seed())
        .map_err(|e| field_error(&e))?;
    to_js(&resolved)
}

/// One mission in the page: create it with `Mission.create`.
#[wasm_bindgen]
#[derive(Debug)]
pub struct Mission {
    control: Control,
    config: Config,
}

#[wasm_bindgen]
impl Mission {
    /// Checks `config`, puts the mission's screen into `element` and sets
    /// the mission up (graphics, trial, or the connection to the server).
    /// Resolves once it is drawn and waiting for `start()`; rejects with an
    /// `Error` naming the field of a bad config (also shown on the screen's
    /// status line), or saying why the set-up failed.
    pub async fn create(
        element: web_sys::Element,
        #[wasm_bindgen(unchecked_param_type = "MissionConfig")] config: JsValue,
    ) -> Result<Mission, JsValue> {
        if let Some(current) = CURRENT.with(|c| c.borrow().clone()) {
            match current.state() {
                State::Failed | State::Destroyed => {}
                s => {
                    return Err(error(&format!(
                        "a mission is already in this page ({}): destroy() it before creating another",
                        s.name()
                    )));
                }
            }
        }
        mount(&element);
        let checked = read_config(config).and_then(|c| c.resolve(shell::entropy_seed()));
        let (resolved, params) = match checked {
            Ok(r) => r,
            Err(e) => {
                shell::fail(&e.message);
                return Err(field_error(&e));
            }
        };
        let control = Control::new(
            &params.mode,
            resolved.mission.clone(),
            resolved.role.clone(),
            resolved.seed,
        );
        CURRENT.with(|c| *c.borrow_mut() = Some(control.clone()));
        pages::start(params, control.clone())
            .await
            .map_err(|e| error(&e))?;
        Ok(Mission {
            control,
            config: resolved,
        })
    }

    /// The config the mission runs with, defaults filled in.
    #[wasm_bindgen(getter, unchecked_return_type = "MissionConfig")]
    pub fn config(&self) -> Result<JsValue, JsValue> {
        to_js(&self.config)
    }

    /// `loading`, `ready`, `running`, `paused`, `ended`, `failed` or
    /// `destroyed`.
    #[wasm_bindgen(getter, unchecked_return_type = "MissionState")]
    pub fn state(&self) -> String {
        self.control.state().name().to_string()
    }

    /// Starts the mission's clock (or resumes it after `pause`).
    pub fn start(&self) -> Result<(), JsValue> {
        self.control.start().map_err(|e| error(&e))
    }

    /// Holds the mission's clock (not in hosted play, whose clock is the
    /// server's). `start()` resumes it.
    pub fn pause(&self) -> Result<(), JsValue> {
        if let Some(page) = self.control.page()
            && let Some(why) = page.borrow().unpausable()
        {
            return Err(error(&format!("pause: {why}")));
        }
        self.control.pause().map_err(|e| error(&e))
    }

    /// Ends the mission now: a solo trial is stopped and its log closed
    /// (reason `aborted`), a hosted seat is left. Fires `end` with the
    /// summary, unless the mission had already ended.
    pub fn end(&self) {
        if let Some(page) = self.control.page() {
            let mut p = page.borrow_mut();
            p.end();
            let lines = p.log().map_or(0, |l| l.lines().count());
            self.control.end(StopReason::Aborted, p.frame(), lines);
        }
        self.control.flush();
    }

    /// Ends the mission if it has not ended, and removes its screen from
    /// the page; a new mission may then be created.
    pub fn destroy(&self) {
        if self.control.state() != State::Destroyed {
            self.end();
        }
        self.control.destroy();
        if let Some(game) = dom::el(dom::GAME) {
            game.remove();
        }
    }

    /// Calls `listener` with each `event` (`phase`, `score`, `evacuated`,
    /// `chat`, `intervention`, `end`); throws for another name.
    pub fn on(
        &self,
        #[wasm_bindgen(unchecked_param_type = "MissionEventName")] event: &str,
        #[wasm_bindgen(unchecked_param_type = "(event: MissionEvent) => void")]
        listener: js_sys::Function,
    ) -> Result<(), JsValue> {
        self.control.on(event, listener).map_err(|e| error(&e))
    }

    /// Removes a listener `on` added; true if it was one.
    pub fn off(
        &self,
        #[wasm_bindgen(unchecked_param_type = "MissionEventName")] event: &str,
        #[wasm_bindgen(unchecked_param_type = "(event: MissionEvent) => void")]
        listener: &js_sys::Function,
    ) -> bool {
        self.control.off(event, listener)
    }

    /// The participant's latest frame (what they may know now), or
    /// `undefined` before the first (and in watch and graph mode).
    #[wasm_bindgen(unchecked_return_type = "PlayerFrame | undefined")]
    pub fn frame(&self) -> Result<JsValue, JsValue> {
        let Some(page) = self.control.page() else {
            return Ok(JsValue::UNDEFINED);
        };
        let p = page.borrow();
        p.frame().map_or(Ok(JsValue::UNDEFINED), to_js)
    }

    /// The session log so far, JSON Lines (`docs/session-log.md`; `usar
    /// replay` reproduces it), or `undefined` where the page holds none
    /// (hosted play: the server keeps it).
    pub fn log(&self) -> Option<String> {
        let page = self.control.page()?;
        let p = page.borrow();
        p.log().map(str::to_string)
    }

    /// How the mission ended, or `undefined` before the end.
    #[wasm_bindgen(unchecked_return_type = "MissionSummary | undefined")]
    pub fn summary(&self) -> Result<JsValue, JsValue> {
        self.control
            .summary()
            .map_or(Ok(JsValue::UNDEFINED), |s| to_js(&s))
    }
}

/// Puts the mission's screen into `element`, replacing the screen of a
/// mission that failed or was destroyed.
fn mount(element: &web_sys::Element) {
    if let Some(old) = dom::el(dom::GAME) {
        old.remove();
    }
    let _ = element.insert_adjacent_html("beforeend", dom::GAME_HTML);
}

#[cfg(test)]
mod tests {
    use super::*;
    use wasm_bindgen_test::wasm_bindgen_test;

    fn js(json: &str) -> JsValue {
        js_sys::JSON::parse(json).unwrap()
    }

    fn message(e: &JsValue) -> (String, String) {
        let err: &js_sys::Error = e.unchecked_ref();
        let field = js_sys::Reflect::get(e, &"field".into())
            .ok()
            .and_then(|f| f.as_string())
            .unwrap_or_default();
        (String::from(err.message()), field)
    }

    #[wasm_bindgen_test]
    fn a_config_round_trips_through_javascript() {
        let config = js(
            r#"{"mode":"solo","mission":"saturn-b","role":"engineer","seed":7,"speed":50,"advisor":"rules","missionSteps":600}"#,
        );
        let resolved = resolve_config(config).unwrap();
        let again = resolve_config(resolved.clone()).unwrap();
        assert_eq!(
            js_sys::JSON::stringify(&resolved).unwrap(),
            js_sys::JSON::stringify(&again).unwrap()
        );
        let get = |k: &str| js_sys::Reflect::get(&resolved, &k.into()).unwrap();
        assert_eq!(get("role").as_string().as_deref(), Some("engineer"));
        assert_eq!(get("seed").as_f64(), Some(7.0));
        assert_eq!(get("missionSteps").as_f64(), Some(600.0));
        assert_eq!(get("teammates").as_string().as_deref(), Some("agents"));
        assert!(
            resolved.is_object() && !resolved.is_instance_of::<js_sys::Map>(),
            "a plain object"
        );
        let drawn = resolve_config(JsValue::UNDEFINED).unwrap();
        let seed = js_sys::Reflect::get(&drawn, &"seed".into()).unwrap();
        assert!(seed.as_f64().is_some(), "a seed is drawn");
        assert_eq!(api_version(), API_VERSION);
    }

    #[wasm_bindgen_test]
    fn bad_configs_are_errors_naming_the_field() {
        let cases = [
            (
                r#"{"role":"pilot"}"#,
                "role",
                "role must be medic, engineer or transporter",
            ),
            (
                r#"{"mode":"duet"}"#,
                "mode",
                "mode must be solo, play, watch, graph or scene",
            ),
            (r#"{"seed":"7"}"#, "seed", "seed: invalid type: string"),
            (r#"{"seed":1.5}"#, "seed", "seed: invalid type"),
            (r#"{"speed":-1}"#, "speed", "speed must be a number above 0"),
            (
                r#"{"advisor":"maybe"}"#,
                "advisor",
                "advisor must be on, off or rules, not \"maybe\"",
            ),
            (r#"{"colour":1}"#, "colour", "colour is not a config field"),
            (r#"{"mode":"play"}"#, "team", "team must be a team code"),
            (r#""solo""#, "config", "the config must be an object"),
            (r#"[1]"#, "config", "the config must be an object"),
        ];
        for (json, field, start) in cases {
            let e = resolve_config(js(json)).unwrap_err();
            assert!(e.is_instance_of::<js_sys::Error>(), "{json}: not an Error");
            let (msg, f) = message(&e);
            assert_eq!(f, field, "{json}: {msg}");
            assert!(msg.starts_with(start), "{json}: {msg}");
        }
    }

    /// Resolves after `ms` milliseconds.
    async fn sleep(ms: i32) {
        let p = js_sys::Promise::new(&mut |resolve, _| {
            let _ = web_sys::window()
                .unwrap()
                .set_timeout_with_callback_and_timeout_and_arguments_0(&resolve, ms);
        });
        let _ = wasm_bindgen_futures::JsFuture::from(p).await;
    }

    /// A whole short mission through the API: it waits for `start`, fires
    /// its events in order, ends once with a summary that matches its log,
    /// holds the document until destroyed, and a second one can follow.
    #[wasm_bindgen_test]
    async fn a_mission_fires_its_events_in_order_and_a_second_follows() {
        let doc = web_sys::window().unwrap().document().unwrap();
        let box_ = doc.create_element("div").unwrap();
        doc.body().unwrap().append_child(&box_).unwrap();
        let config = js(
            r#"{"mission":"saturn-a","role":"engineer","seed":4,"speed":1000,"missionSteps":40,"advisor":"rules","forecast":false}"#,
        );
        let m = Mission::create(box_.clone(), config.clone()).await.unwrap();
        assert_eq!(m.state(), "ready");
        let seen: std::rc::Rc<RefCell<Vec<JsValue>>> = Default::default();
        for name in ["phase", "score", "evacuated", "chat", "intervention", "end"] {
            let seen = seen.clone();
            let f = Closure::<dyn FnMut(JsValue)>::new(move |e: JsValue| seen.borrow_mut().push(e));
            m.on(name, f.into_js_value().unchecked_into()).unwrap();
        }
        let bad = m
            .on("victory", js_sys::Function::new_no_args(""))
            .unwrap_err();
        assert!(
            message(&bad)
                .0
                .starts_with("event must be one of phase, score")
        );
        sleep(300).await;
        assert!(seen.borrow().is_empty(), "events before start()");
        let step0 = js_sys::Reflect::get(&m.frame().unwrap(), &"step".into()).unwrap();
        assert_eq!(step0.as_f64(), Some(0.0), "the clock waits for start()");
        let again = Mission::create(box_.clone(), config.clone())
            .await
            .unwrap_err();
        assert!(
            message(&again).0.contains("destroy() it before"),
            "{:?}",
            message(&again)
        );
        m.start().unwrap();
        let mut waited = 0;
        while m.state() != "ended" && waited < 120_000 {
            sleep(100).await;
            waited += 100;
        }
        assert_eq!(m.state(), "ended");
        sleep(100).await;
        let types: Vec<String> = seen
            .borrow()
            .iter()
            .map(|e| {
                js_sys::Reflect::get(e, &"type".into())
                    .unwrap()
                    .as_string()
                    .unwrap()
            })
            .collect();
        let phases: Vec<String> = seen
            .borrow()
            .iter()
            .filter_map(|e| {
                js_sys::Reflect::get(e, &"phase".into())
                    .unwrap()
                    .as_string()
            })
            .collect();
        assert_eq!(phases, ["planning", "mission", "ended"], "{types:?}");
        assert_eq!(types.first().map(String::as_str), Some("phase"));
        assert_eq!(types.last().map(String::as_str), Some("end"), "{types:?}");
        assert_eq!(types.iter().filter(|t| *t == "end").count(), 1);
        let summary = m.summary().unwrap();
        let get = |o: &JsValue, k: &str| js_sys::Reflect::get(o, &k.into()).unwrap();
        assert_eq!(
            get(&summary, "reason").as_string().as_deref(),
            Some("completed")
        );
        assert_eq!(
            get(&summary, "role").as_string().as_deref(),
            Some("engineer")
        );
        let log = m.log().unwrap();
        assert_eq!(
            get(&summary, "logLines").as_f64(),
            Some(log.lines().count() as f64)
        );
        let frame = m.frame().unwrap();
        assert_eq!(get(&frame, "phase").as_string().as_deref(), Some("ended"));
        assert_eq!(
            get(&summary, "steps").as_f64(),
            get(&frame, "step").as_f64()
        );
        m.destroy();
        assert_eq!(m.state(), "destroyed");
        assert!(
            doc.get_element_by_id(dom::GAME).is_none(),
            "the screen is removed"
        );
        // The next mission, and end() before the clock ran out.
        let n = Mission::create(box_, config).await.unwrap();
        n.start().unwrap();
        n.pause().unwrap();
        assert_eq!(n.state(), "paused");
        n.end();
        let s = n.summary().unwrap();
        assert_eq!(get(&s, "reason").as_string().as_deref(), Some("aborted"));
        assert!(n.log().unwrap().contains("aborted"));
        assert!(n.start().is_err(), "an ended mission does not start again");
        n.destroy();
    }
}
