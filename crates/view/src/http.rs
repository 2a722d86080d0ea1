//! Just enough HTTP/1.1 for one local page: GET and HEAD, answered from memory, one thread per
//! connection, `Connection: close`. Anything else gets 405; a request head over 16 KiB, 431.

use std::io::{self, BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

const MAX_HEAD: u64 = 16 * 1024;

/// The answer to a GET of a path: content type and body, or `None` for 404.
pub type Answer = Option<(&'static str, Vec<u8>)>;

/// Answers connections on `listener` with `answer(path)` until `stop` is set.
pub fn serve<F>(listener: &TcpListener, stop: &AtomicBool, answer: F) -> io::Result<()>
where
    F: Fn(&str) -> Answer + Send + Sync + 'static,
{
    let answer = Arc::new(answer);
    listener.set_nonblocking(true)?;
    while !stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((stream, _)) => {
                let answer = Arc::clone(&answer);
                std::thread::spawn(move || {
                    // A client that goes away mid-answer is its own business.
                    let _ = handle(stream, &*answer);
                });
            }
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => std::thread::sleep(Duration::from_millis(50)),
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

fn handle(stream: TcpStream, answer: &dyn Fn(&str) -> Answer) -> io::Result<()> {
    stream.set_nonblocking(false)?;
    stream.set_read_timeout(Some(Duration::from_secs(10)))?;
    let mut reader = BufReader::new((&stream).take(MAX_HEAD));
    let mut request = String::new();
    reader.read_line(&mut request)?;
    // The rest of the head: headers are not needed, but must be read before answering.
    let mut complete = false;
    let mut line = String::new();
    loop {
        line.clear();
        if reader.read_line(&mut line)? == 0 {
            break;
        }
        if line == "\r\n" || line == "\n" {
            complete = true;
            break;
        }
    }
    let mut out = &stream;
    if !complete {
        respond(&mut out, "431 Request Header Fields Too Large", "text/plain", b"request head too large\n", true)?;
        // Read what the client still sends (up to 1 MiB), so that closing does not reset the
        // connection before it has read the answer.
        stream.shutdown(std::net::Shutdown::Write)?;
        let _ = io::copy(&mut (&stream).take(1 << 20), &mut io::sink());
        return Ok(());
    }
    let mut parts = request.split_whitespace();
    let (method, path) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""));
    if method != "GET" && method != "HEAD" {
        return respond(&mut out, "405 Method Not Allowed", "text/plain", b"only GET\n", true);
    }
    let body_too = method == "GET";
    match answer(path) {
        Some((kind, body)) => respond(&mut out, "200 OK", kind, &body, body_too),
        None => respond(&mut out, "404 Not Found", "text/plain", b"not found\n", body_too),
    }
}

fn respond(out: &mut impl Write, status: &str, kind: &str, body: &[u8], with_body: bool) -> io::Result<()> {
    write!(
        out,
        "HTTP/1.1 {status}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n",
        body.len()
    )?;
    if with_body {
        out.write_all(body)?;
    }
    out.flush()
}
