//! A small HTTP/1.1 server for `skysvd view` on std::net (docs/reliability.md): GET and HEAD of
//! static content, hardened for a local viewer that any web page in the same browser could try
//! to reach.
//!
//! - Host header: only `localhost` or the address the connection was made to (with the
//!   server's port, if one is given); anything else is 403, so a page of another site cannot
//!   read the model through DNS rebinding.
//! - Request heads: at most [`Limits::max_header_bytes`] (431 beyond), complete within
//!   [`Limits::header_timeout`] (408), no bodies (413), HTTP/1.0 or 1.1 only.
//! - Connections: at most [`Limits::max_connections`], one small-stack thread each; when full,
//!   the longest-idle connection (idle ≥ 250 ms) is closed to make room, else the new one waits
//!   up to 5 s for room and is then answered 503; an idle keep-alive connection closes
//!   after [`Limits::idle_timeout`]. Out of file descriptors, the server warns on stderr and
//!   keeps serving (idle connections are closed, accept retries).
//! - HEAD answers the real Content-Length without the body.

use std::collections::HashMap;
use std::io::{Read, Write};
use std::net::{IpAddr, Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};

/// The server's limits (defaults suit a local viewer).
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    pub max_header_bytes: usize,
    /// From a connection's first byte wait (or a request's) to its complete head.
    pub header_timeout: Duration,
    /// An open connection with no request in progress is closed after this.
    pub idle_timeout: Duration,
    pub write_timeout: Duration,
    pub max_connections: usize,
    pub max_requests_per_connection: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_header_bytes: 16 * 1024,
            header_timeout: Duration::from_secs(10),
            idle_timeout: Duration::from_secs(15),
            write_timeout: Duration::from_secs(60),
            max_connections: 2048,
            max_requests_per_connection: 1000,
        }
    }
}

/// A parsed request head.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Request {
    pub method: String,
    /// The target's path, query and fragment removed.
    pub path: String,
    pub version_minor: u8,
    pub host: Option<String>,
    /// The client asked to close (or speaks HTTP/1.0 without keep-alive).
    pub close: bool,
}

/// A refusal while reading or parsing a request: the status to answer, and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refusal {
    pub status: u16,
    pub why: &'static str,
}

fn refuse(status: u16, why: &'static str) -> Refusal {
    Refusal { status, why }
}

/// Parses a request head (the bytes before the blank line, without it).
pub fn parse_request(head: &[u8]) -> std::result::Result<Request, Refusal> {
    let text = std::str::from_utf8(head).map_err(|_| refuse(400, "the request is not UTF-8"))?;
    let mut lines = text.split("\r\n");
    let line = lines.next().unwrap_or("");
    let mut parts = line.split(' ');
    let (Some(method), Some(target), Some(version), None) =
        (parts.next(), parts.next(), parts.next(), parts.next())
    else {
        return Err(refuse(400, "malformed request line"));
    };
    if method.is_empty() || !method.bytes().all(|b| b.is_ascii_uppercase()) {
        return Err(refuse(400, "malformed method"));
    }
    let version_minor = match version {
        "HTTP/1.1" => 1,
        "HTTP/1.0" => 0,
        _ => return Err(refuse(505, "only HTTP/1.0 and HTTP/1.1 are served")),
    };
    if !target.starts_with('/') {
        return Err(refuse(400, "the target must be a path"));
    }
    let path = target.split(['?', '#']).next().unwrap_or("/").to_string();
    let (mut host, mut close, mut keep_alive) = (None, version_minor == 0, false);
    for line in lines {
        let Some((name, value)) = line.split_once(':') else {
            return Err(refuse(400, "malformed header line"));
        };
        if name.is_empty()
            || !name
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b"!#$%&'*+-.^_`|~".contains(&b))
        {
            return Err(refuse(400, "malformed header name"));
        }
        let value = value.trim_matches([' ', '\t']);
        match name.to_ascii_lowercase().as_str() {
            "host" if host.is_some() => return Err(refuse(400, "more than one Host header")),
            "host" => host = Some(value.to_string()),
            "connection" => {
                for token in value.split(',').map(|t| t.trim().to_ascii_lowercase()) {
                    close |= token == "close";
                    keep_alive |= token == "keep-alive";
                }
            }
            "content-length" if value != "0" => {
                return Err(refuse(413, "request bodies are not accepted"))
            }
            "transfer-encoding" => return Err(refuse(413, "request bodies are not accepted")),
            _ => {}
        }
    }
    if version_minor == 0 && keep_alive {
        close = false;
    }
    if version_minor == 1 && host.is_none() {
        return Err(refuse(400, "HTTP/1.1 needs a Host header"));
    }
    Ok(Request {
        method: method.to_string(),
        path,
        version_minor,
        host,
        close,
    })
}

/// Whether a Host header names this server: `localhost` or the IP literal of `local` (the
/// address the connection reached), with `local`'s port if a port is given.
pub fn host_allowed(host: &str, local: SocketAddr) -> bool {
    let (name, port) = if let Some(rest) = host.strip_prefix('[') {
        // [v6]:port or [v6]
        let Some((addr, after)) = rest.split_once(']') else {
            return false;
        };
        match after {
            "" => (addr, None),
            p => match p.strip_prefix(':') {
                Some(p) => (addr, Some(p)),
                None => return false,
            },
        }
    } else {
        match host.rsplit_once(':') {
            Some((n, p)) => (n, Some(p)),
            None => (host, None),
        }
    };
    if let Some(p) = port {
        if p.parse::<u16>().ok() != Some(local.port()) {
            return false;
        }
    }
    let name = name.trim_end_matches('.');
    if name.eq_ignore_ascii_case("localhost") {
        return true;
    }
    match name.parse::<IpAddr>() {
        Ok(ip) => ip == local.ip() || (ip.is_loopback() && local.ip().is_loopback()),
        Err(_) => false,
    }
}

/// What the handler answers for a path: status, MIME type, body.
pub type Answer<B> = (u16, &'static str, B);

/// The status line, headers and whether to send the body, for a request.
pub struct Reply<B> {
    pub status: u16,
    pub mime: &'static str,
    pub body: Option<B>,
    pub refused: Option<&'static [u8]>,
    pub allow: bool,
}

/// Answers one parsed request: Host check, methods, then the handler for GET and HEAD.
pub fn respond<B: AsRef<[u8]>>(
    request: &Request,
    local: SocketAddr,
    handler: &dyn Fn(&str) -> Answer<B>,
) -> Reply<B> {
    let text = "text/plain; charset=utf-8";
    let refused = |status, body: &'static [u8]| Reply {
        status,
        mime: text,
        body: None,
        refused: Some(body),
        allow: status == 405,
    };
    if let Some(host) = &request.host {
        if !host_allowed(host, local) {
            return refused(
                403,
                b"403 forbidden: the Host header does not name this server\n",
            );
        }
    }
    if request.method != "GET" && request.method != "HEAD" {
        return refused(405, b"405 method not allowed\n");
    }
    let (status, mime, body) = handler(&request.path);
    Reply {
        status,
        mime,
        body: Some(body),
        refused: None,
        allow: false,
    }
}

fn reason(status: u16) -> &'static str {
    match status {
        200 => "OK",
        400 => "Bad Request",
        403 => "Forbidden",
        404 => "Not Found",
        405 => "Method Not Allowed",
        408 => "Request Timeout",
        413 => "Content Too Large",
        431 => "Request Header Fields Too Large",
        503 => "Service Unavailable",
        505 => "HTTP Version Not Supported",
        _ => "Status",
    }
}

/// Writes a response; `head_only` omits the body but keeps its real Content-Length.
fn write_response(
    stream: &mut TcpStream,
    status: u16,
    mime: &str,
    body: &[u8],
    head_only: bool,
    close: bool,
    allow: bool,
) -> std::io::Result<()> {
    let mut head = format!(
        "HTTP/1.1 {status} {}\r\nContent-Type: {mime}\r\nContent-Length: {}\r\nCache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\nCross-Origin-Resource-Policy: same-origin\r\n",
        reason(status),
        body.len()
    );
    if allow {
        head.push_str("Allow: GET, HEAD\r\n");
    }
    if close {
        head.push_str("Connection: close\r\n");
    }
    head.push_str("\r\n");
    stream.write_all(head.as_bytes())?;
    if !head_only {
        stream.write_all(body)?;
    }
    stream.flush()
}

enum Head {
    /// A complete head (without its blank line).
    Complete(Vec<u8>),
    /// The peer closed (or went idle past the timeout) between requests.
    Closed,
    Refused(Refusal),
}

/// Reads one request head into `pending` (which keeps bytes after it for the next request).
fn read_head(
    stream: &mut TcpStream,
    pending: &mut Vec<u8>,
    limits: &Limits,
    first: bool,
    idle: &dyn Fn(bool),
) -> Head {
    // Waiting for a request's first byte is idling; from then on the head must complete in time.
    let mut deadline = if pending.is_empty() {
        idle(true);
        Instant::now()
            + if first {
                limits.header_timeout
            } else {
                limits.idle_timeout
            }
    } else {
        Instant::now() + limits.header_timeout
    };
    let mut chunk = [0u8; 4096];
    loop {
        if let Some(end) = pending.windows(4).position(|w| w == b"\r\n\r\n") {
            let head = pending[..end].to_vec();
            pending.drain(..end + 4);
            return Head::Complete(head);
        }
        if pending.len() > limits.max_header_bytes {
            return Head::Refused(refuse(431, "the request head is too large"));
        }
        let now = Instant::now();
        if now >= deadline {
            return if pending.is_empty() {
                Head::Closed
            } else {
                Head::Refused(refuse(408, "the request head took too long"))
            };
        }
        if stream.set_read_timeout(Some(deadline - now)).is_err() {
            return Head::Closed;
        }
        match stream.read(&mut chunk) {
            Ok(0) => return Head::Closed,
            Ok(n) => {
                if pending.is_empty() {
                    idle(false);
                    deadline = Instant::now() + limits.header_timeout;
                }
                pending.extend_from_slice(&chunk[..n]);
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(_) => return Head::Closed,
        }
    }
}

/// How long a connection must have idled before it may be closed to make room for another.
const MIN_IDLE: Duration = Duration::from_millis(250);

/// How long a new connection may wait for room (busy connections finishing, idle ones ageing
/// past [`MIN_IDLE`]) before it is answered 503.
const ROOM_WAIT: Duration = Duration::from_secs(5);

/// Open connections: a clone of each stream (to close it from outside) and since when it idles.
struct Registry {
    connections: Mutex<HashMap<u64, (TcpStream, Option<Instant>)>>,
    next: AtomicU64,
}

impl Registry {
    fn len(&self) -> usize {
        self.connections.lock().map(|c| c.len()).unwrap_or(0)
    }
    fn set_idle(&self, id: u64, idle: bool) {
        if let Ok(mut c) = self.connections.lock() {
            if let Some(entry) = c.get_mut(&id) {
                entry.1 = idle.then(Instant::now);
            }
        }
    }
    /// Closes the longest-idle connection among those idle for at least [`MIN_IDLE`]; false
    /// when none has. (A connection idles from its accept until its first request is read, so
    /// without the minimum a request just accepted could be closed before it is read.)
    fn evict_idlest(&self) -> bool {
        let Ok(mut c) = self.connections.lock() else {
            return false;
        };
        let oldest = c
            .iter()
            .filter_map(|(id, (_, since))| since.map(|s| (s, *id)))
            .filter(|(since, _)| since.elapsed() >= MIN_IDLE)
            .min();
        match oldest {
            Some((_, id)) => {
                if let Some((stream, _)) = c.remove(&id) {
                    let _ = stream.shutdown(Shutdown::Both);
                }
                true
            }
            None => false,
        }
    }
}

/// Serves connections on `host:port` forever, answering GET and HEAD through `handler`.
/// Calls `on_ready(bound address)` once listening.
pub fn serve<B, H>(
    host: &str,
    port: u16,
    limits: Limits,
    on_ready: impl FnOnce(SocketAddr),
    handler: H,
) -> Result<()>
where
    B: AsRef<[u8]> + 'static,
    H: Fn(&str) -> Answer<B> + Send + Sync + 'static,
{
    let listener = TcpListener::bind((host, port))
        .with_context(|| format!("cannot listen on {host}:{port}"))?;
    let local = listener.local_addr()?;
    let limits = Limits {
        max_connections: limits.max_connections.min(descriptor_budget()).max(1),
        ..limits
    };
    on_ready(local);
    let handler = Arc::new(handler);
    let registry = Arc::new(Registry {
        connections: Mutex::new(HashMap::new()),
        next: AtomicU64::new(0),
    });
    let mut last_warning: Option<Instant> = None;
    let mut warn = |message: String| {
        if last_warning.is_none_or(|t| t.elapsed() > Duration::from_secs(10)) {
            eprintln!("warning: {message}");
            last_warning = Some(Instant::now());
        }
    };
    loop {
        let (stream, _) = match listener.accept() {
            Ok(pair) => pair,
            Err(e) => {
                // EMFILE / ENFILE / ENOBUFS / ENOMEM: free what idles, wait, keep serving.
                if matches!(e.raw_os_error(), Some(23 | 24 | 105 | 12)) {
                    warn(format!(
                        "out of file descriptors or memory ({e}; {} connections open): closing idle connections and retrying",
                        registry.len()
                    ));
                    registry.evict_idlest();
                    std::thread::sleep(Duration::from_millis(20));
                } else if e.kind() != std::io::ErrorKind::Interrupted {
                    warn(format!("accept failed ({e}); still serving"));
                    std::thread::sleep(Duration::from_millis(5));
                }
                continue;
            }
        };
        // Full: wait for room (a connection that finishes, or one idle long enough to close);
        // the connections behind this one wait in the listen queue meanwhile.
        let waiting = Instant::now();
        while registry.len() >= limits.max_connections
            && !registry.evict_idlest()
            && waiting.elapsed() < ROOM_WAIT
        {
            std::thread::sleep(Duration::from_millis(2));
        }
        if registry.len() >= limits.max_connections {
            // Still full of busy connections: answer 503 rather than queue without end.
            let mut s = stream;
            let _ = s.set_write_timeout(Some(Duration::from_secs(1)));
            let _ = write_response(
                &mut s,
                503,
                "text/plain; charset=utf-8",
                b"503 too many connections\n",
                false,
                true,
                false,
            );
            continue;
        }
        let id = registry.next.fetch_add(1, Ordering::Relaxed);
        match stream.try_clone() {
            Ok(clone) => {
                if let Ok(mut c) = registry.connections.lock() {
                    c.insert(id, (clone, None));
                }
            }
            Err(e) => {
                warn(format!("cannot track a connection ({e}); refusing it"));
                continue;
            }
        }
        let (handler, registry_for_thread) = (Arc::clone(&handler), Arc::clone(&registry));
        let spawned = std::thread::Builder::new()
            .name("http".into())
            .stack_size(128 * 1024)
            .spawn(move || {
                connection(stream, local, &limits, &*handler, &|idle| {
                    registry_for_thread.set_idle(id, idle)
                });
                if let Ok(mut c) = registry_for_thread.connections.lock() {
                    c.remove(&id);
                }
            });
        if let Err(e) = spawned {
            warn(format!(
                "cannot start a connection thread ({e}); refusing it"
            ));
            if let Ok(mut c) = registry.connections.lock() {
                if let Some((s, _)) = c.remove(&id) {
                    let _ = s.shutdown(Shutdown::Both);
                }
            }
        }
    }
}

/// One connection: requests until the client closes, idles out, or errs.
fn connection<B: AsRef<[u8]>>(
    mut stream: TcpStream,
    local: SocketAddr,
    limits: &Limits,
    handler: &dyn Fn(&str) -> Answer<B>,
    idle: &dyn Fn(bool),
) {
    let _ = stream.set_nodelay(true);
    let _ = stream.set_write_timeout(Some(limits.write_timeout));
    let text = "text/plain; charset=utf-8";
    let mut pending = Vec::new();
    for n in 0..limits.max_requests_per_connection {
        let head = match read_head(&mut stream, &mut pending, limits, n == 0, idle) {
            Head::Complete(h) => h,
            Head::Closed => return,
            Head::Refused(r) => {
                let body = format!("{} {}\n", r.status, r.why);
                let _ = write_response(
                    &mut stream,
                    r.status,
                    text,
                    body.as_bytes(),
                    false,
                    true,
                    false,
                );
                return;
            }
        };
        let request = match parse_request(&head) {
            Ok(r) => r,
            Err(r) => {
                let body = format!("{} {}\n", r.status, r.why);
                let _ = write_response(
                    &mut stream,
                    r.status,
                    text,
                    body.as_bytes(),
                    false,
                    true,
                    false,
                );
                return;
            }
        };
        let last = request.close || n + 1 == limits.max_requests_per_connection;
        let reply = respond(&request, local, handler);
        let head_only = request.method == "HEAD";
        let result = match (&reply.body, reply.refused) {
            (Some(b), _) => write_response(
                &mut stream,
                reply.status,
                reply.mime,
                b.as_ref(),
                head_only,
                last,
                reply.allow,
            ),
            (None, Some(b)) => write_response(
                &mut stream,
                reply.status,
                reply.mime,
                b,
                head_only,
                last,
                reply.allow,
            ),
            (None, None) => return,
        };
        if result.is_err() || last {
            return;
        }
    }
}

/// Connections the process's descriptor limit leaves room for (two per connection: the stream
/// and its registry clone), after raising the soft limit to the hard one.
fn descriptor_budget() -> usize {
    #[cfg(unix)]
    {
        // SAFETY: getrlimit/setrlimit on a local struct.
        unsafe {
            let mut l = libc::rlimit {
                rlim_cur: 0,
                rlim_max: 0,
            };
            if libc::getrlimit(libc::RLIMIT_NOFILE, &mut l) == 0 {
                if l.rlim_cur < l.rlim_max {
                    let raised = libc::rlimit {
                        rlim_cur: l.rlim_max.min(1 << 20),
                        rlim_max: l.rlim_max,
                    };
                    if libc::setrlimit(libc::RLIMIT_NOFILE, &raised) == 0 {
                        l.rlim_cur = raised.rlim_cur;
                    }
                }
                return ((l.rlim_cur as usize).saturating_sub(64) / 2).max(16);
            }
        }
    }
    usize::MAX
}

#[cfg(test)]
mod tests {
    use super::*;

    fn local() -> SocketAddr {
        "127.0.0.1:8123".parse().unwrap()
    }

    #[test]
    fn requests_parse_strictly() {
        let r = parse_request(b"GET /model.skysvd?x=1 HTTP/1.1\r\nHost: localhost:8123").unwrap();
        assert_eq!(r.path, "/model.skysvd");
        assert!(!r.close);
        let r = parse_request(b"HEAD / HTTP/1.0").unwrap();
        assert!(r.close && r.host.is_none());
        for (bad, status) in [
            (&b"GET / HTTP/1.1"[..], 400),
            (b"GET / HTTP/2.0\r\nHost: x", 505),
            (b"GET http://evil/ HTTP/1.1\r\nHost: x", 400),
            (b"GET / HTTP/1.1\r\nHost: a\r\nHost: b", 400),
            (b"POST / HTTP/1.1\r\nHost: a\r\nContent-Length: 5", 413),
            (b"GET / HTTP/1.1\r\nHost: a\r\n folded", 400),
            (b"GET  / HTTP/1.1\r\nHost: a", 400),
            (b"\xff\xfe", 400),
        ] {
            assert_eq!(parse_request(bad).unwrap_err().status, status, "{bad:?}");
        }
    }

    #[test]
    fn hosts_are_checked_against_the_connection() {
        let l = local();
        for ok in [
            "localhost",
            "LOCALHOST:8123",
            "127.0.0.1",
            "127.0.0.1:8123",
            "[::1]:8123",
            "localhost.",
        ] {
            assert!(host_allowed(ok, l), "{ok}");
        }
        for bad in [
            "evil.example",
            "evil.example:8123",
            "localhost:80",
            "127.0.0.1:1",
            "10.0.0.1",
            "[::1",
            "",
            "localhost.evil.example",
        ] {
            assert!(!host_allowed(bad, l), "{bad}");
        }
        let lan: SocketAddr = "192.168.1.5:80".parse().unwrap();
        assert!(host_allowed("192.168.1.5", lan));
        assert!(!host_allowed("127.0.0.1", lan));
    }

    #[test]
    fn responses_refuse_other_hosts_and_methods() {
        let handler = |p: &str| -> Answer<Vec<u8>> { (200, "text/plain", p.as_bytes().to_vec()) };
        let req = |m: &str, host: &str| Request {
            method: m.into(),
            path: "/x".into(),
            version_minor: 1,
            host: Some(host.into()),
            close: false,
        };
        assert_eq!(
            respond(&req("GET", "evil.example"), local(), &handler).status,
            403
        );
        assert_eq!(
            respond(&req("DELETE", "localhost"), local(), &handler).status,
            405
        );
        let ok = respond(&req("HEAD", "localhost"), local(), &handler);
        assert_eq!((ok.status, ok.body.unwrap()), (200, b"/x".to_vec()));
    }

    #[test]
    fn slow_and_idle_clients_time_out() {
        let limits = Limits {
            header_timeout: Duration::from_millis(300),
            idle_timeout: Duration::from_millis(300),
            ..Limits::default()
        };
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            serve(
                "127.0.0.1",
                0,
                limits,
                |a| tx.send(a).unwrap(),
                |_: &str| (200, "text/plain", b"ok".to_vec()),
            )
            .unwrap();
        });
        let addr = rx.recv_timeout(Duration::from_secs(10)).unwrap();
        let read_all = |s: &mut TcpStream| {
            s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
            let mut v = Vec::new();
            let _ = s.read_to_end(&mut v);
            String::from_utf8_lossy(&v).to_string()
        };
        // Slow loris: half a head, then nothing: 408 and closed.
        let t = Instant::now();
        let mut s = TcpStream::connect(addr).unwrap();
        s.write_all(b"GET / HTTP/1.1\r\nHost: localhost\r\n")
            .unwrap();
        let reply = read_all(&mut s);
        assert!(reply.starts_with("HTTP/1.1 408"), "{reply}");
        assert!(t.elapsed() < Duration::from_secs(3), "{:?}", t.elapsed());
        // Idle after a request: closed without a reply.
        let mut s = TcpStream::connect(addr).unwrap();
        s.write_all(b"GET / HTTP/1.1\r\nHost: localhost\r\n\r\n")
            .unwrap();
        let reply = read_all(&mut s);
        assert!(
            reply.starts_with("HTTP/1.1 200") && reply.ends_with("ok"),
            "{reply}"
        );
        // Connected, never a byte: closed silently.
        let mut s = TcpStream::connect(addr).unwrap();
        assert_eq!(read_all(&mut s), "");
    }
}
