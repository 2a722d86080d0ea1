//! The queue between `live_sink` and one consumer thread (standard output, a `.jsonl` file, a
//! WebSocket client, the audio writer).
//!
//! The node only ever takes the lock for a push, so a slow or stuck consumer never blocks it:
//! when the queue holds `capacity` droppable messages (poses, audio chunks), a push drops the
//! oldest of them and counts it. Control messages (skeleton, gestures, end) are never dropped
//! and do not count against the capacity; they are few, so the queue stays small. All messages
//! share one queue so a consumer sees them in the order the node sent them.

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex, MutexGuard, PoisonError};
use std::time::Duration;

use tungstenite::Utf8Bytes;

/// One message for a consumer. Text is reference-counted: one pose goes to every consumer
/// without a copy each.
#[derive(Debug, Clone)]
pub(crate) enum Msg {
    /// A pose: dropped (oldest first) when the consumer falls behind.
    Pose(Utf8Bytes),
    /// Skeleton, gesture, end: never dropped.
    Control(Utf8Bytes),
    /// Raw s16le samples for `audio_out`: dropped like poses.
    Audio(Vec<u8>),
}

impl Msg {
    fn droppable(&self) -> bool {
        matches!(self, Msg::Pose(_) | Msg::Audio(_))
    }
}

/// What [`Outbox::take`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Taken {
    /// Messages were moved into the batch (more may come).
    Some,
    /// Nothing came within the timeout.
    Idle,
    /// The node closed the queue; the batch holds the last messages, if any.
    Closed,
}

#[derive(Debug, Default)]
struct State {
    queue: VecDeque<Msg>,
    /// Droppable messages in `queue`.
    droppable: usize,
    dropped: u64,
    dropped_bytes: u64,
    /// The node sends nothing more.
    closed: bool,
    /// The consumer stopped (client gone, pipe closed): pushes are discarded.
    gone: bool,
}

#[derive(Debug)]
pub(crate) struct Outbox {
    state: Mutex<State>,
    ready: Condvar,
    capacity: usize,
}

impl Outbox {
    /// `capacity`: the most droppable messages queued (`usize::MAX`: never drop).
    pub(crate) fn new(capacity: usize) -> Outbox {
        Outbox { state: Mutex::new(State::default()), ready: Condvar::new(), capacity: capacity.max(1) }
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        // A consumer thread that panicked leaves consistent state (every update is one step).
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Queues `msg`, dropping the oldest droppable message if the queue is full. Never waits
    /// for the consumer.
    pub(crate) fn push(&self, msg: Msg) {
        let mut s = self.lock();
        if s.gone || s.closed {
            return;
        }
        if msg.droppable() {
            if s.droppable >= self.capacity {
                if let Some(i) = s.queue.iter().position(Msg::droppable) {
                    if let Some(old) = s.queue.remove(i) {
                        s.dropped += 1;
                        if let Msg::Audio(bytes) = &old {
                            s.dropped_bytes += bytes.len() as u64;
                        }
                        s.droppable -= 1;
                    }
                }
            }
            s.droppable += 1;
        }
        s.queue.push_back(msg);
        drop(s);
        self.ready.notify_one();
    }

    /// No more messages: the consumer drains what is queued and stops.
    pub(crate) fn close(&self) {
        self.lock().closed = true;
        self.ready.notify_all();
    }

    /// The consumer stopped: what is queued is discarded, later pushes too.
    pub(crate) fn set_gone(&self) {
        let mut s = self.lock();
        s.gone = true;
        s.queue.clear();
        s.droppable = 0;
    }

    /// Droppable messages dropped so far, and their bytes (for audio chunks).
    pub(crate) fn dropped(&self) -> (u64, u64) {
        let s = self.lock();
        (s.dropped, s.dropped_bytes)
    }

    /// Waits up to `timeout` for messages and moves every queued one into `batch` (the consumer
    /// writes a batch with one flush).
    pub(crate) fn take(&self, batch: &mut Vec<Msg>, timeout: Duration) -> Taken {
        let mut s = self.lock();
        if s.queue.is_empty() && !s.closed {
            s = self.ready.wait_timeout(s, timeout).unwrap_or_else(PoisonError::into_inner).0;
        }
        let had = !s.queue.is_empty();
        batch.extend(s.queue.drain(..));
        s.droppable = 0;
        match (s.closed, had) {
            (true, _) => Taken::Closed,
            (false, true) => Taken::Some,
            (false, false) => Taken::Idle,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn text(m: &Msg) -> &str {
        match m {
            Msg::Pose(t) | Msg::Control(t) => t.as_str(),
            Msg::Audio(_) => "audio",
        }
    }

    #[test]
    fn a_full_queue_drops_the_oldest_pose_and_keeps_every_control_message() {
        let o = Outbox::new(2);
        o.push(Msg::Control("skeleton".into()));
        for i in 0..5 {
            o.push(Msg::Pose(format!("p{i}").into()));
            if i == 2 {
                o.push(Msg::Control("g".into()));
            }
        }
        let mut batch = Vec::new();
        assert_eq!(o.take(&mut batch, Duration::ZERO), Taken::Some);
        let got: Vec<&str> = batch.iter().map(text).collect();
        assert_eq!(got, ["skeleton", "g", "p3", "p4"]);
        assert_eq!(o.dropped(), (3, 0));
        o.close();
        batch.clear();
        assert_eq!(o.take(&mut batch, Duration::from_secs(5)), Taken::Closed);
        assert!(batch.is_empty());
    }

    #[test]
    fn audio_drops_count_their_bytes() {
        let o = Outbox::new(1);
        o.push(Msg::Audio(vec![0; 8]));
        o.push(Msg::Audio(vec![0; 4]));
        assert_eq!(o.dropped(), (1, 8));
    }
}
