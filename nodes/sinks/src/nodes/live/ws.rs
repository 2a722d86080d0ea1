//! The WebSocket server of `live_sink`: an accept thread on 127.0.0.1 and one writer thread per
//! client (tungstenite's blocking API), each fed by its own [`Outbox`].
//!
//! A client that connects late gets the skeleton first, then the messages from then on. Each
//! client's kernel send buffer is kept small: otherwise the kernel would queue megabytes for a
//! client that stopped reading, and it would get seconds-old poses when it resumes; with a small
//! buffer the outbox decides, dropping old poses and keeping the gestures.

use std::io::ErrorKind;
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tungstenite::{Message, Utf8Bytes};

use super::outbox::{Msg, Outbox, Taken};

/// How often the accept thread looks for a stop (the listener does not block).
const ACCEPT_POLL: Duration = Duration::from_millis(20);
/// A client has this long to complete the WebSocket handshake.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(5);
/// A writer with nothing to send wakes this often to read what its client sent (pings, close).
const IDLE_WAKE: Duration = Duration::from_millis(100);
/// Reads between writes take only what has arrived.
const READ_POLL: Duration = Duration::from_millis(1);
/// After the end message, how long to wait for the client's close reply.
const CLOSE_WAIT: Duration = Duration::from_millis(500);
/// Kernel send buffer per client (Linux doubles it): a few frames of a large skeleton.
const SEND_BUFFER: usize = 16 * 1024;

struct Client {
    name: String,
    outbox: Arc<Outbox>,
    /// A second handle on the socket, to shut it down when the writer is stuck in a write.
    socket: Option<TcpStream>,
    thread: Option<JoinHandle<()>>,
}

#[derive(Default)]
struct HubState {
    skeleton: Option<Utf8Bytes>,
    clients: Vec<Client>,
    /// Clients that left: name and poses dropped, for the report at exit.
    departed: Vec<(String, u64)>,
    closed: bool,
}

struct Hub {
    state: Mutex<HubState>,
    capacity: usize,
}

impl Hub {
    fn lock(&self) -> MutexGuard<'_, HubState> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// Clients' drop counts at the end of a run.
pub(crate) struct WsReport {
    pub(crate) clients: Vec<(String, u64)>,
}

pub(crate) struct WsServer {
    hub: Arc<Hub>,
    stop: Arc<AtomicBool>,
    accept: Option<JoinHandle<()>>,
}

impl WsServer {
    /// Listens on `listener` (bound by the caller, so that a port in use fails at build).
    pub(crate) fn start(listener: TcpListener, capacity: usize) -> std::io::Result<WsServer> {
        // Non-blocking: the accept thread polls so that it can stop without a wake-up connection.
        listener.set_nonblocking(true)?;
        let hub = Arc::new(Hub { state: Mutex::new(HubState::default()), capacity });
        let stop = Arc::new(AtomicBool::new(false));
        let accept = {
            let hub = Arc::clone(&hub);
            let stop = Arc::clone(&stop);
            std::thread::Builder::new()
                .name("live_sink:ws-accept".into())
                .spawn(move || accept_loop(&listener, &hub, &stop))?
        };
        Ok(WsServer { hub, stop, accept: Some(accept) })
    }

    /// The skeleton message: sent now to every client, and first to every later one.
    pub(crate) fn set_skeleton(&self, text: Utf8Bytes) {
        let mut s = self.hub.lock();
        for c in &s.clients {
            c.outbox.push(Msg::Control(text.clone()));
        }
        s.skeleton = Some(text);
    }

    pub(crate) fn broadcast(&self, msg: &Msg) {
        let s = self.hub.lock();
        for c in &s.clients {
            c.outbox.push(msg.clone());
        }
    }

    /// Poses dropped so far over all clients, present and gone.
    pub(crate) fn dropped(&self) -> u64 {
        let s = self.hub.lock();
        s.clients.iter().map(|c| c.outbox.dropped().0).sum::<u64>() + s.departed.iter().map(|d| d.1).sum::<u64>()
    }

    /// Sends each client its end message (made from its own drop count), closes their queues
    /// and stops accepting. [`WsServer::wait`] then lets them drain.
    pub(crate) fn end(&mut self, end: impl Fn(u64) -> String) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(accept) = self.accept.take() {
            let _ = accept.join();
        }
        let mut s = self.hub.lock();
        s.closed = true;
        for c in &s.clients {
            c.outbox.push(Msg::Control(end(c.outbox.dropped().0).into()));
            c.outbox.close();
        }
    }

    /// Waits until `deadline` for the clients to take their last messages; a client still
    /// being written to then (it stopped reading) has its socket shut down.
    pub(crate) fn wait(&mut self, deadline: Instant) -> WsReport {
        let mut clients = std::mem::take(&mut self.hub.lock().clients);
        wait_until(&clients, deadline);
        for c in &clients {
            if c.thread.as_ref().is_some_and(|t| !t.is_finished()) {
                if let Some(socket) = &c.socket {
                    let _ = socket.shutdown(Shutdown::Both);
                }
            }
        }
        wait_until(&clients, Instant::now() + Duration::from_millis(500));
        let mut report: Vec<(String, u64)> = std::mem::take(&mut self.hub.lock().departed);
        for c in &mut clients {
            // Joining a finished thread returns at once; one still stuck is left behind
            // (detached) rather than hanging the exit.
            if let Some(t) = c.thread.take().filter(|t| t.is_finished()) {
                let _ = t.join();
            }
            report.push((c.name.clone(), c.outbox.dropped().0));
        }
        WsReport { clients: report }
    }
}

impl Drop for WsServer {
    /// Without [`WsServer::finish`] (the run failed): stop everything, send nothing more.
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        let mut s = self.hub.lock();
        s.closed = true;
        for c in &s.clients {
            c.outbox.set_gone();
            c.outbox.close();
            if let Some(socket) = &c.socket {
                let _ = socket.shutdown(Shutdown::Both);
            }
        }
        s.clients.clear();
    }
}

fn wait_until(clients: &[Client], deadline: Instant) {
    while clients.iter().any(|c| c.thread.as_ref().is_some_and(|t| !t.is_finished())) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn accept_loop(listener: &TcpListener, hub: &Arc<Hub>, stop: &AtomicBool) {
    while !stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((stream, addr)) => admit(hub, stream, addr),
            Err(e) if e.kind() == ErrorKind::WouldBlock => {
                prune(hub);
                std::thread::sleep(ACCEPT_POLL);
            }
            // A connection reset before it was accepted, or out of file descriptors: the
            // server goes on.
            Err(_) => std::thread::sleep(ACCEPT_POLL),
        }
    }
}

/// Moves clients whose writer ended into `departed`.
fn prune(hub: &Hub) {
    let mut s = hub.lock();
    if !s.clients.iter().any(|c| c.thread.as_ref().is_some_and(JoinHandle::is_finished)) {
        return;
    }
    let (gone, live): (Vec<Client>, Vec<Client>) = std::mem::take(&mut s.clients)
        .into_iter()
        .partition(|c| c.thread.as_ref().is_some_and(JoinHandle::is_finished));
    s.clients = live;
    for mut c in gone {
        if let Some(t) = c.thread.take() {
            let _ = t.join();
        }
        s.departed.push((c.name.clone(), c.outbox.dropped().0));
    }
}

fn admit(hub: &Arc<Hub>, stream: TcpStream, addr: SocketAddr) {
    let name = format!("ws client {addr}");
    // Accepted sockets may inherit the listener's non-blocking mode on some platforms.
    if stream.set_nonblocking(false).is_err() {
        return;
    }
    let _ = stream.set_nodelay(true);
    let _ = socket2::SockRef::from(&stream).set_send_buffer_size(SEND_BUFFER);
    let socket = stream.try_clone().ok();
    let outbox = Arc::new(Outbox::new(hub.capacity));
    // Under the hub's lock: the skeleton goes first, and no broadcast falls between it and the
    // client's registration.
    let mut s = hub.lock();
    if s.closed {
        return;
    }
    if let Some(skeleton) = &s.skeleton {
        outbox.push(Msg::Control(skeleton.clone()));
    }
    let thread = {
        let outbox = Arc::clone(&outbox);
        let name = name.clone();
        std::thread::Builder::new().name("live_sink:ws-client".into()).spawn(move || session(stream, &outbox, &name))
    };
    match thread {
        Ok(thread) => s.clients.push(Client { name, outbox, socket, thread: Some(thread) }),
        Err(e) => eprintln!("live_sink: {name}: cannot start its writer thread: {e}"),
    }
}

fn is_timeout(e: &tungstenite::Error) -> bool {
    matches!(e, tungstenite::Error::Io(io) if matches!(io.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut))
}

/// One client: handshake, then write what its outbox holds until the node closes it.
fn session(stream: TcpStream, outbox: &Outbox, name: &str) {
    let _ = stream.set_read_timeout(Some(HANDSHAKE_TIMEOUT));
    let mut ws = match tungstenite::accept(stream) {
        Ok(ws) => ws,
        Err(e) => {
            eprintln!("live_sink: {name}: WebSocket handshake failed: {e}");
            outbox.set_gone();
            return;
        }
    };
    eprintln!("live_sink: {name} connected");
    let _ = ws.get_ref().set_read_timeout(Some(READ_POLL));
    let mut batch = Vec::new();
    loop {
        let taken = outbox.take(&mut batch, IDLE_WAKE);
        let mut result = Ok(());
        for m in batch.drain(..) {
            if let (Msg::Pose(text) | Msg::Control(text), Ok(())) = (m, &result) {
                result = ws.write(Message::Text(text));
            }
        }
        if let Err(e) = result.and_then(|_| ws.flush()) {
            eprintln!("live_sink: {name} disconnected: {e}");
            outbox.set_gone();
            return;
        }
        // What the client sent: tungstenite answers pings itself; a close ends the session.
        match ws.read() {
            Ok(Message::Close(_)) => {
                let _ = ws.flush();
                eprintln!("live_sink: {name} closed the connection");
                outbox.set_gone();
                return;
            }
            Ok(_) => {}
            Err(e) if is_timeout(&e) => {}
            Err(e) => {
                eprintln!("live_sink: {name} disconnected: {e}");
                outbox.set_gone();
                return;
            }
        }
        if taken == Taken::Closed {
            break;
        }
    }
    // The end message is out. Closing the socket with the client's data unread could reset the
    // connection before the client read ours: close the WebSocket and wait for its reply.
    let _ = ws.close(None);
    let _ = ws.get_ref().set_read_timeout(Some(Duration::from_millis(20)));
    let deadline = Instant::now() + CLOSE_WAIT;
    while Instant::now() < deadline {
        match ws.read() {
            Ok(_) => {}
            Err(e) if is_timeout(&e) => {}
            Err(_) => break,
        }
    }
    outbox.set_gone();
}
