//! One WebSocket connection: read, check, forward to its session; write
//! what the session sends.
//!
//! The first message decides what the connection is: a participant
//! (`hello`, bound to the seat the session gives it) or a spectator
//! (`watch`). Everything after acts for that seat or nothing. The reader
//! refuses what it can on its own (version, shape, size, rate) so a
//! misbehaving client costs its session nothing.

use crate::session::{self, Conn, Event};
use crate::{Shared, session_for};
use axum::extract::ws::{CloseFrame, Message, WebSocket};
use futures_util::{SinkExt, StreamExt};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};
use tokio::sync::{mpsc, oneshot, watch};
use usar_core::protocol::{
    ClientMsg, ErrorCode, PROTOCOL_VERSION, ProtocolError, ServerMsg, peek_protocol,
};

/// Room in a connection's outbox besides its frames (lobby, chat, errors).
const OUTBOX_SLACK: usize = 64;
/// How long the close of a connection that is not reading may take.
const CLOSE_TIMEOUT: Duration = Duration::from_secs(2);
/// How long a new connection may take to say who it is.
const HELLO_TIMEOUT: Duration = Duration::from_secs(30);
/// Messages per second a client may send on average, and in a burst. A
/// person makes at most four inputs a second; pings and chat are rare.
const RATE: f64 = 20.0;
const BURST: f64 = 40.0;
/// Refused messages in a row after which the connection is closed.
const MAX_REFUSED: u32 = 100;

static NEXT_ID: AtomicU64 = AtomicU64::new(1);

/// What this connection is.
enum Role {
    Fresh,
    Player { handle: session::Handle },
    Spectator { handle: session::Handle },
}

/// A token bucket; a team playing `speed` times real time may send that
/// much faster.
struct Rate {
    tokens: f64,
    at: Instant,
    speed: f64,
}

impl Rate {
    fn allow(&mut self) -> bool {
        let now = Instant::now();
        let dt = now.duration_since(self.at).as_secs_f64();
        self.at = now;
        self.tokens = (self.tokens + dt * RATE * self.speed).min(BURST * self.speed);
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            true
        } else {
            false
        }
    }
}

pub async fn serve(socket: WebSocket, shared: Arc<Shared>) {
    shared.stats.opened();
    let id = NEXT_ID.fetch_add(1, Ordering::Relaxed);
    let (mut sink, mut stream) = socket.split();
    // Room for the frames of the fastest team allowed, `behind` long; the
    // session drops a connection further behind than that at its own speed.
    let frames = session::frames_per_second(shared.config.max_speed) as f64;
    let outbox = (shared.config.behind.as_secs_f64() * frames).ceil() as usize + OUTBOX_SLACK;
    let (tx, mut rx) = mpsc::channel::<Message>(outbox);
    let (kick, mut kicked) = watch::channel(false);
    let mut writer_kicked = kicked.clone();
    let writer_shared = shared.clone();
    let writer = tokio::spawn(async move {
        loop {
            let m = tokio::select! {
                biased;
                Ok(()) = writer_kicked.changed() => {
                    let bye = Message::Close(Some(CloseFrame {
                        code: 4000,
                        reason: "too far behind; reconnect".into(),
                    }));
                    let _ = tokio::time::timeout(CLOSE_TIMEOUT, sink.send(bye)).await;
                    break;
                }
                m = rx.recv() => m,
            };
            let Some(m) = m else { break };
            if let Message::Text(t) = &m {
                writer_shared.stats.sent(t.len(), false);
            }
            let close = matches!(m, Message::Close(_));
            if sink.send(m).await.is_err() || close {
                break;
            }
        }
        let _ = tokio::time::timeout(CLOSE_TIMEOUT, sink.close()).await;
    });
    let conn = Conn {
        id,
        tx: tx.clone(),
        kick: Arc::new(kick),
    };
    let mut role = Role::Fresh;
    let mut rate = Rate {
        tokens: BURST,
        at: Instant::now(),
        speed: 1.0,
    };
    let mut refused = 0u32;
    let opened = Instant::now();
    loop {
        let next = match role {
            Role::Fresh => {
                let left = HELLO_TIMEOUT.saturating_sub(opened.elapsed());
                match tokio::time::timeout(left, stream.next()).await {
                    Ok(m) => m,
                    Err(_) => {
                        close(&tx, 1008, "no hello in time");
                        break;
                    }
                }
            }
            _ => tokio::select! {
                m = stream.next() => m,
                // The session closed this connection (too far behind).
                Ok(()) = kicked.changed() => break,
            },
        };
        let text = match next {
            Some(Ok(Message::Text(t))) => t,
            Some(Ok(Message::Binary(_))) => {
                refuse(&shared, &tx, ErrorCode::BadMessage, "text messages only");
                continue;
            }
            Some(Ok(Message::Ping(_) | Message::Pong(_))) => continue,
            Some(Ok(Message::Close(_))) | None | Some(Err(_)) => break,
        };
        if !rate.allow() {
            refused += 1;
            if refused == 1 {
                refuse(
                    &shared,
                    &tx,
                    ErrorCode::Flooding,
                    "too many messages; some were dropped",
                );
            }
            if refused >= MAX_REFUSED {
                close(&tx, 1008, "flooding");
                break;
            }
            continue;
        }
        let outcome = match &role {
            Role::Fresh => first_message(&shared, &conn, text.as_str()).await,
            Role::Player { handle } => player_message(&shared, &conn, handle, text.as_str()),
            Role::Spectator { .. } => Step::Refused(
                ErrorCode::BadMessage,
                "spectators are read-only".to_string(),
            ),
        };
        match outcome {
            Step::Ok => refused = 0,
            Step::Became(r, speed) => {
                refused = 0;
                role = r;
                rate.speed = f64::from(speed.max(1));
            }
            Step::Refused(code, message) => {
                refused += 1;
                refuse(&shared, &tx, code, &message);
                if refused >= MAX_REFUSED {
                    close(&tx, 1008, "too many bad messages");
                    break;
                }
            }
            Step::Close(code, message) => {
                refuse(&shared, &tx, code, &message);
                close(&tx, 1000, &message);
                break;
            }
            Step::Leave => break,
        }
    }
    match role {
        Role::Player { handle } => {
            let _ = handle.tx.send(Event::Gone { conn: id }).await;
        }
        Role::Spectator { handle } => {
            let _ = handle.tx.send(Event::Unwatch { conn: id }).await;
        }
        Role::Fresh => {}
    }
    drop(conn);
    drop(tx);
    let _ = writer.await;
    shared.stats.closed();
}

enum Step {
    Ok,
    /// The connection is now a participant or a spectator (of a team
    /// playing at this speed).
    Became(Role, u32),
    Refused(ErrorCode, String),
    /// Refuse and close.
    Close(ErrorCode, String),
    Leave,
}

fn refuse(shared: &Shared, tx: &mpsc::Sender<Message>, code: ErrorCode, message: &str) {
    shared.stats.refused();
    let msg = ServerMsg::Error {
        code,
        message: message.to_string(),
    };
    let _ = tx.try_send(Message::Text(msg.encode().into()));
}

fn close(tx: &mpsc::Sender<Message>, code: u16, reason: &str) {
    let _ = tx.try_send(Message::Close(Some(CloseFrame {
        code,
        reason: reason.chars().take(100).collect::<String>().into(),
    })));
}

fn refusal(e: &ProtocolError) -> Step {
    Step::Refused(e.code(), e.to_string())
}

async fn first_message(shared: &Arc<Shared>, conn: &Conn, text: &str) -> Step {
    if let Some(v) = peek_protocol(text)
        && v != PROTOCOL_VERSION
    {
        return Step::Close(
            ErrorCode::VersionMismatch,
            format!(
                "this page speaks protocol {v} and the server {PROTOCOL_VERSION}: reload the page"
            ),
        );
    }
    let msg = match ClientMsg::decode(text) {
        Ok(m) => m,
        Err(e) => return refusal(&e),
    };
    match msg {
        ClientMsg::Hello {
            team,
            role,
            name,
            resume,
            options,
            ..
        } => {
            let handle = match session_for(shared, &team, options.as_ref()) {
                Ok(h) => h,
                Err((code, message)) => return Step::Refused(code, message),
            };
            let (reply, answer) = oneshot::channel();
            let join = Event::Join {
                conn: conn.clone(),
                name,
                role,
                resume,
                reply,
            };
            if handle.tx.send(join).await.is_err() {
                return Step::Refused(ErrorCode::Ended, "this team's session is over".into());
            }
            match answer.await {
                Ok(Some(speed)) => Step::Became(Role::Player { handle }, speed),
                // The session sent the reason.
                Ok(None) | Err(_) => Step::Ok,
            }
        }
        ClientMsg::Watch { session, .. } => {
            let Some(handle) = shared.session(&session) else {
                return Step::Refused(
                    ErrorCode::UnknownSession,
                    format!("no live session has the id `{}`", clip(&session)),
                );
            };
            let watch = Event::Watch { conn: conn.clone() };
            if handle.tx.send(watch).await.is_err() {
                return Step::Refused(ErrorCode::UnknownSession, "the session is over".into());
            }
            Step::Became(Role::Spectator { handle }, 1)
        }
        ClientMsg::Ping { nonce, client_ms } => {
            let pong = ServerMsg::Pong {
                nonce,
                client_ms,
                tick: 0,
            };
            let _ = conn.tx.try_send(Message::Text(pong.encode().into()));
            Step::Ok
        }
        _ => Step::Refused(
            ErrorCode::NotJoined,
            "say hello first (join a team or watch a session)".into(),
        ),
    }
}

fn player_message(shared: &Shared, conn: &Conn, handle: &session::Handle, text: &str) -> Step {
    let msg = match ClientMsg::decode(text) {
        Ok(m) => m,
        Err(e) => return refusal(&e),
    };
    let leave = matches!(msg, ClientMsg::Leave);
    match msg {
        ClientMsg::Hello { .. } | ClientMsg::Watch { .. } => {
            return Step::Refused(
                ErrorCode::BadMessage,
                "this connection already holds a seat".into(),
            );
        }
        msg => {
            let ev = Event::Msg { conn: conn.id, msg };
            // A full inbox means the session is behind: drop, and say so.
            if handle.tx.try_send(ev).is_err() && !leave {
                shared.stats.refused();
                return Step::Refused(ErrorCode::Flooding, "the session is busy".into());
            }
        }
    }
    if leave { Step::Leave } else { Step::Ok }
}

/// At most 40 characters of untrusted text, for messages.
fn clip(s: &str) -> String {
    s.chars().take(40).collect()
}
