//! `skysvd view` under load and abuse, on loopback only and bounded in time: 1 000 idle
//! connections plus 200 parallel real requests (every real request answered, the server alive
//! afterwards), the Host check, HEAD's length, oversized heads.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use skysvd::atmosphere::AtmosphereConfig;
use skysvd::axes::TableAxes;
use skysvd::model::{FactorGroup, Precision, SkyModel, Transform};
use skysvd::sun::SunDisc;

/// A small valid model file (synthetic factors; the viewer's reader accepts it).
fn model_bytes() -> Vec<u8> {
    let a = TableAxes {
        altitude_count: 3,
        altitude_min_m: 0.0,
        altitude_max_m: 20000.0,
        sun_elevation_count: 4,
        sun_elevation_min_rad: (-12f64).to_radians(),
        sun_elevation_max_rad: 90f64.to_radians(),
        azimuth_count: 16,
        elevation_count: 16,
        bottom_radius_m: 6_360_000.0,
    };
    let (terms, rows, cols) = (4, a.rows(), a.directions() * 3);
    SkyModel {
        axes: a,
        top_radius_m: 6_420_000.0,
        precision: Precision::F32,
        transform: Transform::Gamma,
        atmosphere_name: "rayleigh".into(),
        atmosphere_hash: AtmosphereConfig::preset("rayleigh").unwrap().hash(),
        conditions: Default::default(),
        condition_grid: Default::default(),
        row_scale: vec![1.0; rows],
        groups: vec![FactorGroup::whole_map(
            &a,
            terms,
            (0..rows * terms)
                .map(|i| 1.0 / (1 + i % terms) as f32)
                .collect(),
            (0..terms * cols)
                .map(|i| 0.5 + 0.2 * (i as f32).sin())
                .collect(),
        )],
        column_scale: vec![1.0; cols],
        sun_transmittance: vec![0.5; rows * 3],
        toa_irradiance_rgb: [500.0, 480.0, 450.0],
        sun: SunDisc::default(),
        aerial: None,
        codec: Default::default(),
    }
    .to_bytes()
}

struct Server {
    child: Child,
    addr: String,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn start(model: &[u8], tag: &str) -> Server {
    let path =
        std::env::temp_dir().join(format!("skysvd-load-{tag}-{}.skysvd", std::process::id()));
    std::fs::write(&path, model).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_skysvd"))
        .args(["view", path.to_str().unwrap(), "--port", "0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let addr = line
        .trim()
        .strip_prefix("skysvd viewer: http://")
        .and_then(|u| u.strip_suffix('/'))
        .unwrap_or_else(|| panic!("unexpected first line {line:?}"))
        .to_string();
    Server { child, addr }
}

struct Reply {
    status: u16,
    content_length: Option<usize>,
    body: Vec<u8>,
}

fn request(addr: &str, raw: &[u8]) -> std::io::Result<Reply> {
    let mut s = TcpStream::connect(addr)?;
    s.set_read_timeout(Some(Duration::from_secs(20)))?;
    s.write_all(raw)?;
    let mut data = Vec::new();
    s.read_to_end(&mut data)?;
    let split = data
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .ok_or_else(|| std::io::Error::other(format!("no head in {} bytes", data.len())))?;
    let head = String::from_utf8_lossy(&data[..split]).to_string();
    let status = head
        .split(' ')
        .nth(1)
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| std::io::Error::other(head.clone()))?;
    let content_length = head
        .lines()
        .find_map(|l| {
            l.to_ascii_lowercase()
                .strip_prefix("content-length:")
                .map(|v| v.trim().to_string())
        })
        .and_then(|v| v.parse().ok());
    Ok(Reply {
        status,
        content_length,
        body: data[split + 4..].to_vec(),
    })
}

fn get(addr: &str, method: &str, path: &str, host: &str) -> std::io::Result<Reply> {
    request(
        addr,
        format!("{method} {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n").as_bytes(),
    )
}

/// Raises this process's soft descriptor limit toward `want` (the test holds 1 000+ sockets).
// rlim_t is u64 on Linux, not everywhere: the casts are for the other platforms.
#[allow(clippy::unnecessary_cast)]
fn raise_descriptor_limit(want: u64) -> u64 {
    #[cfg(unix)]
    unsafe {
        let mut l = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        if libc::getrlimit(libc::RLIMIT_NOFILE, &mut l) == 0 {
            let target = want.min(l.rlim_max as u64);
            if (l.rlim_cur as u64) < target {
                l.rlim_cur = target as libc::rlim_t;
                libc::setrlimit(libc::RLIMIT_NOFILE, &l);
            }
            libc::getrlimit(libc::RLIMIT_NOFILE, &mut l);
            return l.rlim_cur as u64;
        }
    }
    1024
}

#[test]
fn idle_connections_do_not_starve_real_requests() {
    let model = model_bytes();
    let server = start(&model, "load");
    let addr = server.addr.clone();
    let start_time = Instant::now();
    let limit = raise_descriptor_limit(4096);
    // 1 000 idle connections (fewer only where the hard descriptor limit forbids them).
    let idle_count = 1000.min(limit.saturating_sub(300) as usize);
    assert!(
        idle_count >= 500,
        "descriptor limit {limit} too low for the test"
    );
    let idle: Vec<TcpStream> = (0..idle_count)
        .map(|i| TcpStream::connect(&addr).unwrap_or_else(|e| panic!("idle connection {i}: {e}")))
        .collect();
    // 200 parallel real requests, each must be answered in full.
    let threads: Vec<_> = (0..200)
        .map(|i| {
            let addr = addr.clone();
            std::thread::spawn(move || {
                let path = if i % 2 == 0 { "/model.skysvd" } else { "/" };
                get(&addr, "GET", path, &addr).map(|r| (path, r))
            })
        })
        .collect();
    let mut answered = 0;
    for t in threads {
        let (path, r) = t.join().unwrap().expect("a real request was not answered");
        assert_eq!(r.status, 200, "{path}");
        assert_eq!(r.content_length, Some(r.body.len()), "{path}");
        if path == "/model.skysvd" {
            assert!(r.body == model, "model bytes differ");
        }
        answered += 1;
    }
    assert_eq!(answered, 200);
    drop(idle);
    // Alive afterwards.
    let r = get(&addr, "GET", "/model.skysvd", "localhost").unwrap();
    assert_eq!((r.status, r.body.len()), (200, model.len()));
    let mut server = server;
    assert!(
        server.child.try_wait().unwrap().is_none(),
        "the server exited"
    );
    assert!(
        start_time.elapsed() < Duration::from_secs(60),
        "{:?}",
        start_time.elapsed()
    );
}

#[test]
fn host_head_and_oversized_requests() {
    let model = model_bytes();
    let server = start(&model, "rules");
    let addr = server.addr.clone();
    // DNS rebinding: another site's name for this address is refused.
    let r = get(&addr, "GET", "/model.skysvd", "attacker.example").unwrap();
    assert_eq!(r.status, 403);
    assert!(r.body.len() < 200 && !r.body.starts_with(b"SKYSVDMD"));
    let port = addr.rsplit(':').next().unwrap();
    assert_eq!(
        get(&addr, "GET", "/", &format!("localhost:{port}"))
            .unwrap()
            .status,
        200
    );
    assert_eq!(get(&addr, "GET", "/", "localhost:1").unwrap().status, 403);
    // HEAD answers the real length, without the body.
    let r = get(&addr, "HEAD", "/model.skysvd", &addr).unwrap();
    assert_eq!(
        (r.status, r.content_length, r.body.len()),
        (200, Some(model.len()), 0)
    );
    // A 300 KB header line: 431, not a growing buffer.
    let huge = format!(
        "GET / HTTP/1.1\r\nHost: {addr}\r\nX-Big: {}\r\n\r\n",
        "a".repeat(300_000)
    );
    match request(&addr, huge.as_bytes()) {
        Ok(r) => assert_eq!(r.status, 431),
        // The server may close before reading everything we send (a reset is fine).
        Err(e) => assert!(
            matches!(
                e.kind(),
                std::io::ErrorKind::ConnectionReset | std::io::ErrorKind::BrokenPipe
            ),
            "{e}"
        ),
    }
    // Bodies and other methods.
    let r = request(
        &addr,
        format!("POST / HTTP/1.1\r\nHost: {addr}\r\nContent-Length: 3\r\n\r\nabc").as_bytes(),
    )
    .unwrap();
    assert_eq!(r.status, 413);
    let r = get(&addr, "DELETE", "/", &addr).unwrap();
    assert_eq!(r.status, 405);
    // Keep-alive: two requests on one connection.
    let mut s = TcpStream::connect(&addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    write!(s, "GET /model.skysvd HTTP/1.1\r\nHost: {addr}\r\n\r\nHEAD / HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n").unwrap();
    let mut all = Vec::new();
    s.read_to_end(&mut all).unwrap();
    let text = String::from_utf8_lossy(&all);
    assert_eq!(
        text.matches("HTTP/1.1 200 OK").count(),
        2,
        "{}",
        &text[..200.min(text.len())]
    );
    let mut server = server;
    assert!(server.child.try_wait().unwrap().is_none());
}

#[test]
fn a_non_loopback_bind_is_announced() {
    let path = std::env::temp_dir().join(format!("skysvd-load-any-{}.skysvd", std::process::id()));
    std::fs::write(&path, model_bytes()).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_skysvd"))
        .args([
            "view",
            path.to_str().unwrap(),
            "--port",
            "0",
            "--host",
            "0.0.0.0",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stderr.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let _ = child.kill();
    let _ = child.wait();
    assert!(
        line.starts_with("warning: listening on http://0.0.0.0:"),
        "{line}"
    );
    assert!(line.contains("every network interface"), "{line}");
}

/// Under a descriptor limit far below the idle connections (`ulimit -n 256`: room for ~96
/// connections), the server closes the longest-idle ones to make room: every real request is
/// still answered and the server lives on.
#[cfg(unix)]
#[test]
fn a_low_descriptor_limit_still_serves_everyone() {
    let model = model_bytes();
    let path = std::env::temp_dir().join(format!("skysvd-load-low-{}.skysvd", std::process::id()));
    std::fs::write(&path, &model).unwrap();
    let child = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -n 256 && exec '{}' view '{}' --port 0",
            env!("CARGO_BIN_EXE_skysvd"),
            path.display()
        ))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut server = Server {
        child,
        addr: String::new(),
    };
    let mut line = String::new();
    BufReader::new(server.child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    server.addr = line
        .trim()
        .trim_start_matches("skysvd viewer: http://")
        .trim_end_matches('/')
        .to_string();
    let addr = server.addr.clone();
    raise_descriptor_limit(4096);
    let idle: Vec<TcpStream> = (0..1000)
        .filter_map(|_| TcpStream::connect(&addr).ok())
        .collect();
    assert!(idle.len() >= 500);
    let threads: Vec<_> = (0..200)
        .map(|_| {
            let addr = addr.clone();
            std::thread::spawn(move || get(&addr, "GET", "/model.skysvd", "localhost"))
        })
        .collect();
    for t in threads {
        let r = t.join().unwrap().expect("a real request was not answered");
        assert_eq!((r.status, r.body.len()), (200, model.len()));
    }
    drop(idle);
    assert_eq!(get(&addr, "GET", "/", "localhost").unwrap().status, 200);
    assert!(
        server.child.try_wait().unwrap().is_none(),
        "the server exited"
    );
}
