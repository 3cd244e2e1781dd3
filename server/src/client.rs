//! A participant's side of the protocol, natively: what the tests and
//! `usar bench serve` connect with. The browser has its own (web-sys)
//! socket, but both decode with `usar_core::protocol` and rebuild frames
//! with [`FrameDelta::apply`].

use anyhow::{Context, Result, anyhow, bail};
use futures_util::{SinkExt, StreamExt};
use std::net::SocketAddr;
use std::time::Duration;
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::protocol::WebSocketConfig;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};
use usar_core::protocol::{ClientMsg, PROTOCOL_VERSION, ServerMsg, TeamOptions};
use usar_core::role::Role;
use usar_core::trial::PlayerFrame;

/// One WebSocket connection to a server.
#[derive(Debug)]
pub struct Client {
    ws: WebSocketStream<MaybeTlsStream<TcpStream>>,
    /// Text bytes received so far.
    pub bytes_in: u64,
}

impl Client {
    pub async fn connect(addr: SocketAddr) -> Result<Client> {
        let config = WebSocketConfig::default().read_buffer_size(crate::READ_BUFFER);
        let url = format!("ws://{addr}/ws");
        let (ws, _) = tokio_tungstenite::connect_async_with_config(url, Some(config), false)
            .await
            .with_context(|| format!("connecting to ws://{addr}/ws"))?;
        Ok(Client { ws, bytes_in: 0 })
    }

    pub async fn send(&mut self, m: &ClientMsg) -> Result<()> {
        self.send_text(&m.encode()).await
    }

    /// Sends any text, valid or not.
    pub async fn send_text(&mut self, t: &str) -> Result<()> {
        self.ws
            .send(Message::Text(t.into()))
            .await
            .context("sending")
    }

    pub async fn send_binary(&mut self, b: Vec<u8>) -> Result<()> {
        self.ws
            .send(Message::Binary(b.into()))
            .await
            .context("sending")
    }

    /// The next text message (`None`: the server closed the connection).
    pub async fn recv_text(&mut self) -> Result<Option<String>> {
        loop {
            match self.ws.next().await {
                None | Some(Ok(Message::Close(_))) => return Ok(None),
                Some(Err(e)) => return Err(anyhow!("receiving: {e}")),
                Some(Ok(Message::Text(t))) => {
                    self.bytes_in += t.len() as u64;
                    return Ok(Some(t.to_string()));
                }
                Some(Ok(_)) => {}
            }
        }
    }

    /// The next message (`None`: closed).
    pub async fn recv(&mut self) -> Result<Option<ServerMsg>> {
        match self.recv_text().await? {
            None => Ok(None),
            Some(t) => Ok(Some(
                ServerMsg::decode(&t).map_err(|e| anyhow!("server sent {e}: {t}"))?,
            )),
        }
    }

    /// The next message within `d`.
    pub async fn recv_within(&mut self, d: Duration) -> Result<Option<ServerMsg>> {
        tokio::time::timeout(d, self.recv())
            .await
            .map_err(|_| anyhow!("no message within {d:?}"))?
    }

    /// Receives until `f` picks a message (closing, or 10 s of silence, is
    /// an error).
    pub async fn until<T>(&mut self, mut f: impl FnMut(&ServerMsg) -> Option<T>) -> Result<T> {
        loop {
            match self.recv_within(Duration::from_secs(10)).await? {
                None => bail!("the server closed the connection"),
                Some(m) => {
                    if let Some(t) = f(&m) {
                        return Ok(t);
                    }
                }
            }
        }
    }

    /// Says hello to `team`.
    pub async fn hello(
        &mut self,
        team: &str,
        role: Option<Role>,
        name: &str,
        resume: Option<String>,
        options: Option<TeamOptions>,
    ) -> Result<()> {
        self.send(&ClientMsg::Hello {
            protocol: PROTOCOL_VERSION,
            team: team.to_string(),
            role,
            name: name.to_string(),
            resume,
            options,
        })
        .await
    }

    pub async fn close(mut self) {
        let _ = self.ws.close(None).await;
    }
}

/// The frame a participant holds, kept up to date from `Frame` and `Delta`.
#[derive(Debug, Default)]
pub struct Follower {
    pub frame: Option<PlayerFrame>,
}

impl Follower {
    /// Takes in `m`; true when it was a frame (whole or delta).
    pub fn take(&mut self, m: &ServerMsg) -> Result<bool> {
        match m {
            ServerMsg::Frame { frame } => {
                self.frame = Some((**frame).clone());
                Ok(true)
            }
            ServerMsg::Delta { delta } => {
                let f = self
                    .frame
                    .as_mut()
                    .ok_or_else(|| anyhow!("a delta before any frame"))?;
                delta.apply(f).map_err(|e| anyhow!("{e}"))?;
                Ok(true)
            }
            _ => Ok(false),
        }
    }
}
