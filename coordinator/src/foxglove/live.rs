//! The live side: a Foxglove WebSocket server (the `foxglove` crate's, subprotocol
//! `foxglove.sdk.v1`) on a context of its own, and one raw channel per topic, advertised when
//! the server starts so a client sees the whole fleet at once.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::Arc;

use ::foxglove::{
    Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle,
};

use crate::record::EncodedSchema;

/// Why the server did not start.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The address is not `HOST:PORT`.
    #[error("--foxglove {0}: not HOST:PORT")]
    Addr(String),
    /// The server failed (the port is taken, …).
    #[error("foxglove server on {addr}: {message}")]
    Server {
        /// The address asked for.
        addr: String,
        /// Why.
        message: String,
    },
}

/// The running server and its channels.
pub struct Live {
    ctx: Arc<Context>,
    server: Option<WebSocketServerHandle>,
    channels: HashMap<String, Arc<RawChannel>>,
    /// Where it listens.
    pub addr: SocketAddr,
}

/// `HOST:PORT` split (the host may be a name).
pub fn split_addr(addr: &str) -> Result<(String, u16), LiveError> {
    let (host, port) = addr
        .rsplit_once(':')
        .ok_or_else(|| LiveError::Addr(addr.to_string()))?;
    let port = port
        .parse()
        .map_err(|_| LiveError::Addr(addr.to_string()))?;
    Ok((host.trim_matches(['[', ']']).to_string(), port))
}

impl Live {
    /// Starts a server on `addr` (in the current tokio runtime) named after `fleet`.
    pub async fn start(addr: &str, fleet: &str) -> Result<Live, LiveError> {
        let (host, port) = split_addr(addr)?;
        let ctx = Context::new();
        let server = WebSocketServer::new()
            .name(format!("ppc fleet {fleet}"))
            .bind(host.clone(), port)
            .context(&ctx)
            .start()
            .await
            .map_err(|e| LiveError::Server {
                addr: addr.to_string(),
                message: e.to_string(),
            })?;
        let ip = host.parse().unwrap_or(std::net::Ipv4Addr::LOCALHOST.into());
        Ok(Live {
            ctx,
            addr: SocketAddr::new(ip, server.port()),
            server: Some(server),
            channels: HashMap::new(),
        })
    }

    /// Advertises `topic` with `schema` (once; later calls are no-ops).
    pub fn advertise(&mut self, topic: &str, schema: &EncodedSchema) {
        if self.channels.contains_key(topic) {
            return;
        }
        let built = self
            .ctx
            .channel_builder(topic)
            .message_encoding(schema.message_encoding.clone())
            .schema(Schema::new(
                schema.name.clone(),
                schema.encoding.clone(),
                schema.data.clone(),
            ))
            .build_raw();
        match built {
            Ok(ch) => {
                self.channels.insert(topic.to_string(), ch);
            }
            Err(e) => tracing::warn!(%topic, "foxglove channel: {e}"),
        }
    }

    /// Sends `bytes` on `topic` (advertised before) at log time `log_ns`, to the clients
    /// subscribed; the server queues per client and drops the oldest when one falls behind.
    pub fn send(&self, topic: &str, bytes: &[u8], log_ns: u64) {
        if let Some(ch) = self.channels.get(topic) {
            ch.log_with_meta(
                bytes,
                PartialMetadata {
                    log_time: Some(log_ns),
                },
            );
        }
    }

    /// How many clients are connected.
    pub fn clients(&self) -> usize {
        self.server.as_ref().map_or(0, |s| s.client_count())
    }

    /// Stops the server, letting the clients' queues drain.
    pub async fn stop(mut self) {
        if let Some(s) = self.server.take() {
            s.stop().wait().await;
        }
    }
}
