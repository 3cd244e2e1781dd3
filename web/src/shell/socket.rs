//! A WebSocket to the page's own server, written once for every mode that
//! talks to one (hosted play, the live watch view).
//!
//! The socket's callbacks only queue what happened; the page takes the queue
//! with [`Socket::poll`] in its `Page::advance`, so the page's state is never
//! borrowed from inside a callback. A reconnection is the page's decision
//! (it knows whether one makes sense): [`Socket::retry`] schedules one after
//! the [`Backoff`]'s delay and [`Socket::advance`] opens it when due. Events
//! of an earlier connection are dropped, so a page never sees two.

use super::Backoff;
use crate::dom;
use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;
use wasm_bindgen::JsCast;
use wasm_bindgen::prelude::*;
use web_sys::{CloseEvent, MessageEvent, WebSocket};

/// What happened to the socket.
#[derive(Clone, Debug, PartialEq)]
pub enum SocketEvent {
    /// The connection is open: send the greeting.
    Open,
    /// One text message.
    Text(String),
    /// The connection closed (or never opened).
    Closed { code: u16, reason: String },
}

type Inbox = Rc<RefCell<VecDeque<(u32, SocketEvent)>>>;

/// One WebSocket at a time to `url`, reopened on request.
pub struct Socket {
    url: String,
    ws: Option<WebSocket>,
    /// Connection number: events of other connections are dropped.
    generation: u32,
    inbox: Inbox,
    /// Page time (ms) of the scheduled reconnection.
    retry_at: Option<f64>,
    pub backoff: Backoff,
    _handlers: Vec<Closure<dyn FnMut(JsValue)>>,
}

impl std::fmt::Debug for Socket {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Socket")
            .field("url", &self.url)
            .field("generation", &self.generation)
            .field("retry_at", &self.retry_at)
            .finish()
    }
}

impl Socket {
    /// A socket to `path` on the page's origin (not yet open).
    pub fn new(path: &str) -> Socket {
        Socket::at(None, path)
    }

    /// A socket to `path` on `server` (`https://host:port`, or `ws://…`;
    /// the page's origin without one).
    pub fn at(server: Option<&str>, path: &str) -> Socket {
        let url = match server {
            Some(s) => server_ws_url(s, path),
            None => dom::ws_url(path),
        };
        Socket {
            url,
            ws: None,
            generation: 0,
            inbox: Rc::default(),
            retry_at: None,
            backoff: Backoff::new(500.0, 8000.0),
            _handlers: Vec::new(),
        }
    }

    /// Opens a new connection, closing the current one.
    pub fn connect(&mut self) {
        self.close();
        self.retry_at = None;
        self.generation += 1;
        let generation = self.generation;
        let ws = match WebSocket::new(&self.url) {
            Ok(ws) => ws,
            Err(e) => {
                self.inbox.borrow_mut().push_back((
                    generation,
                    SocketEvent::Closed {
                        code: 0,
                        reason: format!("cannot open {}: {e:?}", self.url),
                    },
                ));
                return;
            }
        };
        let push = |f: fn(JsValue) -> Option<SocketEvent>| {
            let inbox = self.inbox.clone();
            Closure::<dyn FnMut(JsValue)>::new(move |ev: JsValue| {
                if let Some(e) = f(ev) {
                    inbox.borrow_mut().push_back((generation, e));
                }
            })
        };
        let on_open = push(|_| Some(SocketEvent::Open));
        let on_message = push(|ev| {
            let text = ev.dyn_into::<MessageEvent>().ok()?.data().as_string()?;
            Some(SocketEvent::Text(text))
        });
        let on_close = push(|ev| {
            let ev = ev.dyn_into::<CloseEvent>().ok()?;
            Some(SocketEvent::Closed {
                code: ev.code(),
                reason: ev.reason(),
            })
        });
        ws.set_onopen(Some(on_open.as_ref().unchecked_ref()));
        ws.set_onmessage(Some(on_message.as_ref().unchecked_ref()));
        ws.set_onclose(Some(on_close.as_ref().unchecked_ref()));
        self._handlers = vec![on_open, on_message, on_close];
        self.ws = Some(ws);
    }

    /// Closes the connection (no event follows) and cancels a reconnection.
    pub fn close(&mut self) {
        self.retry_at = None;
        if let Some(ws) = self.ws.take() {
            ws.set_onopen(None);
            ws.set_onmessage(None);
            ws.set_onclose(None);
            let _ = ws.close();
        }
        // Late events of this connection are dropped.
        self.generation += 1;
    }

    /// Sends one text message; false when the connection is not open.
    pub fn send(&self, text: &str) -> bool {
        match &self.ws {
            Some(ws) if ws.ready_state() == WebSocket::OPEN => ws.send_with_str(text).is_ok(),
            _ => false,
        }
    }

    pub fn is_open(&self) -> bool {
        self.ws
            .as_ref()
            .is_some_and(|ws| ws.ready_state() == WebSocket::OPEN)
    }

    /// What happened since the last call, in order (this connection only).
    pub fn poll(&mut self) -> Vec<SocketEvent> {
        let generation = self.generation;
        let events: Vec<SocketEvent> = self
            .inbox
            .borrow_mut()
            .drain(..)
            .filter(|(g, _)| *g == generation)
            .map(|(_, e)| e)
            .collect();
        if events
            .iter()
            .any(|e| matches!(e, SocketEvent::Closed { .. }))
        {
            self.ws = None;
        }
        events
    }

    /// Schedules a reconnection after the backoff's next delay, from page
    /// time `now`; returns the delay (ms).
    pub fn retry(&mut self, now: f64) -> f64 {
        let d = self.backoff.next_delay();
        self.retry_at = Some(now + d);
        d
    }

    /// Page time of the scheduled reconnection.
    pub fn retry_at(&self) -> Option<f64> {
        self.retry_at
    }

    /// Opens the scheduled reconnection when it is due at page time `now`;
    /// true if it did.
    pub fn advance(&mut self, now: f64) -> bool {
        match self.retry_at {
            Some(t) if now >= t => {
                self.connect();
                true
            }
            _ => false,
        }
    }
}

/// The WebSocket URL of `path` on the server at `base` (`http:` becomes
/// `ws:`, `https:` `wss:`; a trailing `/` of `base` is dropped).
fn server_ws_url(base: &str, path: &str) -> String {
    let base = base.trim_end_matches('/');
    let base = match base.split_once("://") {
        Some(("https", rest)) => format!("wss://{rest}"),
        Some(("http", rest)) => format!("ws://{rest}"),
        _ => base.to_string(),
    };
    format!("{base}{path}")
}
