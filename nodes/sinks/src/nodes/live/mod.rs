//! The machinery behind `live_sink`: message formatting, the per-consumer queues, and the
//! consumer threads (JSON lines, audio, WebSocket clients).

pub(crate) mod messages;
pub(crate) mod outbox;
pub(crate) mod writer;
pub(crate) mod ws;
