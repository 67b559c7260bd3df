//! `skysvd view`: a tiny local HTTP server for the browser viewer.
//!
//! Serves the embedded web assets (compiled in with `include_str!`) and the model bytes at
//! `/model.skysvd`: the viewer's page (`web/`) and, under `/skysvd-web/src/`, the modules of
//! the skysvd-web package (`packages/skysvd-web/src/`) it imports. Everything is local: no
//! CDN, no bundler.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::sync::Arc;

use anyhow::Result;

/// One embedded asset: URL path (without the leading `/`), MIME type, contents.
struct Asset {
    path: &'static str,
    mime: &'static str,
    body: &'static str,
}

const ASSETS: &[Asset] = &[
    Asset {
        path: "index.html",
        mime: "text/html; charset=utf-8",
        body: include_str!("../web/index.html"),
    },
    Asset {
        path: "style.css",
        mime: "text/css; charset=utf-8",
        body: include_str!("../web/style.css"),
    },
    Asset {
        path: "main.js",
        mime: "text/javascript; charset=utf-8",
        body: include_str!("../web/main.js"),
    },
    Asset {
        path: "viewer.js",
        mime: "text/javascript; charset=utf-8",
        body: include_str!("../web/viewer.js"),
    },
    Asset {
        path: "viewer-shaders.generated.js",
        mime: "text/javascript; charset=utf-8",
        body: include_str!("../web/viewer-shaders.generated.js"),
    },
    Asset {
        path: "skysvd-web/src/index.js",
        mime: "text/javascript; charset=utf-8",
        body: include_str!("../../../packages/skysvd-web/src/index.js"),
    },
    Asset {
        path: "skysvd-web/src/model.js",
        mime: "text/javascript; charset=utf-8",
        body: include_str!("../../../packages/skysvd-web/src/model.js"),
    },
    Asset {
        path: "skysvd-web/src/axes.js",
        mime: "text/javascript; charset=utf-8",
        body: include_str!("../../../packages/skysvd-web/src/axes.js"),
    },
    Asset {
        path: "skysvd-web/src/display.js",
        mime: "text/javascript; charset=utf-8",
        body: include_str!("../../../packages/skysvd-web/src/display.js"),
    },
    Asset {
        path: "skysvd-web/src/lighting.js",
        mime: "text/javascript; charset=utf-8",
        body: include_str!("../../../packages/skysvd-web/src/lighting.js"),
    },
    Asset {
        path: "skysvd-web/src/renderer.js",
        mime: "text/javascript; charset=utf-8",
        body: include_str!("../../../packages/skysvd-web/src/renderer.js"),
    },
    Asset {
        path: "skysvd-web/src/shaders.generated.js",
        mime: "text/javascript; charset=utf-8",
        body: include_str!("../../../packages/skysvd-web/src/shaders.generated.js"),
    },
];

/// URL path of the model.
const MODEL_PATH: &str = "model.skysvd";

/// Response status, content type and body for a request path (query string already removed).
fn route(path: &str, model: &Arc<Vec<u8>>) -> (u16, &'static str, Body) {
    let p = path.trim_start_matches('/');
    let p = if p.is_empty() { "index.html" } else { p };
    if p == MODEL_PATH {
        return (
            200,
            "application/octet-stream",
            Body::Model(Arc::clone(model)),
        );
    }
    match ASSETS.iter().find(|a| a.path == p) {
        Some(a) => (200, a.mime, Body::Static(a.body.as_bytes())),
        None => (
            404,
            "text/plain; charset=utf-8",
            Body::Static(b"404 not found\n"),
        ),
    }
}

enum Body {
    Static(&'static [u8]),
    Model(Arc<Vec<u8>>),
}

impl Body {
    fn bytes(&self) -> &[u8] {
        match self {
            Body::Static(b) => b,
            Body::Model(m) => m.as_slice(),
        }
    }
}

impl AsRef<[u8]> for Body {
    fn as_ref(&self) -> &[u8] {
        self.bytes()
    }
}

/// Serve the viewer for `model_bytes` on `host:port` (port 0 = any free port) with the
/// hardened server of [`crate::http`] (Host check, connection and header limits, timeouts).
///
/// Calls `on_ready(url)` once listening (e.g. `http://127.0.0.1:PORT/`), then serves forever.
/// A bind address other than loopback is announced with a warning on stderr naming it.
pub fn serve(
    model_bytes: Vec<u8>,
    host: &str,
    port: u16,
    on_ready: impl FnOnce(&str),
) -> Result<()> {
    serve_with(
        model_bytes,
        host,
        port,
        crate::http::Limits::default(),
        on_ready,
    )
}

/// [`serve`] with explicit limits (tests shorten the timeouts).
pub fn serve_with(
    model_bytes: Vec<u8>,
    host: &str,
    port: u16,
    limits: crate::http::Limits,
    on_ready: impl FnOnce(&str),
) -> Result<()> {
    let model = Arc::new(model_bytes);
    crate::http::serve(
        host,
        port,
        limits,
        |addr| {
            if !addr.ip().is_loopback() {
                let scope = if addr.ip().is_unspecified() {
                    "every network interface"
                } else {
                    "a network interface"
                };
                eprintln!(
                    "warning: listening on http://{addr}/ ({scope}, not only this machine): anyone who can reach it can load the viewer and the model; pages of other sites are still refused (Host check). --host 127.0.0.1 keeps it local."
                );
            }
            on_ready(&url_for(addr))
        },
        move |path: &str| route(path, &model),
    )
}

/// Browser URL for a bound address (an unspecified bind address is shown as loopback).
fn url_for(addr: SocketAddr) -> String {
    let ip = match addr.ip() {
        IpAddr::V4(v4) if v4.is_unspecified() => IpAddr::V4(Ipv4Addr::LOCALHOST),
        IpAddr::V6(v6) if v6.is_unspecified() => IpAddr::V4(Ipv4Addr::LOCALHOST),
        ip => ip,
    };
    format!("http://{}/", SocketAddr::new(ip, addr.port()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{Read, Write};
    use std::net::TcpStream;
    use std::sync::mpsc;
    use std::time::Duration;

    fn start(model: Vec<u8>) -> String {
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            serve(model, "127.0.0.1", 0, move |url| {
                tx.send(url.to_string()).unwrap()
            })
            .unwrap();
        });
        rx.recv_timeout(Duration::from_secs(10))
            .expect("server did not become ready")
    }

    struct Reply {
        status: u16,
        headers: Vec<(String, String)>,
        body: Vec<u8>,
    }

    impl Reply {
        fn header(&self, name: &str) -> Option<&str> {
            self.headers
                .iter()
                .find(|(k, _)| k.eq_ignore_ascii_case(name))
                .map(|(_, v)| v.as_str())
        }
    }

    fn request(url: &str, method: &str, path: &str) -> Reply {
        let hostport = url.trim_start_matches("http://").trim_end_matches('/');
        let mut s = TcpStream::connect(hostport).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        write!(
            s,
            "{method} {path} HTTP/1.1\r\nHost: {hostport}\r\nConnection: close\r\n\r\n"
        )
        .unwrap();
        let mut raw = Vec::new();
        s.read_to_end(&mut raw).unwrap();
        let split = raw
            .windows(4)
            .position(|w| w == b"\r\n\r\n")
            .expect("no header terminator");
        let head = String::from_utf8(raw[..split].to_vec()).unwrap();
        let mut lines = head.split("\r\n");
        let status: u16 = lines
            .next()
            .unwrap()
            .split(' ')
            .nth(1)
            .unwrap()
            .parse()
            .unwrap();
        let headers = lines
            .filter_map(|l| l.split_once(':'))
            .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
            .collect();
        Reply {
            status,
            headers,
            body: raw[split + 4..].to_vec(),
        }
    }

    fn get(url: &str, path: &str) -> Reply {
        request(url, "GET", path)
    }

    #[test]
    fn serves_index_and_model() {
        let model: Vec<u8> = (0..=255u8).cycle().take(70_001).collect();
        let url = start(model.clone());
        assert!(url.starts_with("http://127.0.0.1:"), "{url}");
        assert!(url.ends_with('/'));

        let r = get(&url, "/");
        assert_eq!(r.status, 200);
        assert_eq!(r.header("Content-Type"), Some("text/html; charset=utf-8"));
        let html = String::from_utf8(r.body).unwrap();
        assert!(html.contains("<canvas id=\"view\""));
        assert!(html.contains("id=\"status\""));

        let r = get(&url, "/model.skysvd");
        assert_eq!(r.status, 200);
        assert_eq!(r.header("Content-Type"), Some("application/octet-stream"));
        assert_eq!(r.header("Content-Length"), Some("70001"));
        assert!(
            r.body == model,
            "model body differs ({} bytes received)",
            r.body.len()
        );

        let r = get(&url, "/model.skysvd?nocache=1");
        assert_eq!(r.status, 200);
        assert_eq!(r.body.len(), model.len());
    }

    #[test]
    fn serves_assets_with_types_and_404s() {
        let url = start(b"SKYSVDMD".to_vec());
        for (path, mime) in [
            ("/index.html", "text/html"),
            ("/main.js", "text/javascript"),
            ("/viewer.js", "text/javascript"),
            ("/skysvd-web/src/index.js", "text/javascript"),
            ("/skysvd-web/src/shaders.generated.js", "text/javascript"),
            ("/style.css", "text/css"),
        ] {
            let r = get(&url, path);
            assert_eq!(r.status, 200, "{path}");
            assert!(
                r.header("Content-Type").unwrap().starts_with(mime),
                "{path}"
            );
            assert!(!r.body.is_empty(), "{path}");
        }
        assert_eq!(get(&url, "/nope.js").status, 404);
        assert_eq!(get(&url, "/../Cargo.toml").status, 404);
        assert_eq!(request(&url, "POST", "/").status, 405);
        let head = request(&url, "HEAD", "/main.js");
        assert_eq!(head.status, 200);
        assert!(head.body.is_empty());
    }

    /// Every local file referenced by index.html or imported by a module is embedded.
    #[test]
    fn all_referenced_assets_are_embedded() {
        let embedded: Vec<&str> = ASSETS.iter().map(|a| a.path).collect();
        let mut refs = Vec::new();
        for a in ASSETS {
            for pat in ["src=\"", "href=\"", "from './", "import('./"] {
                for piece in a.body.split(pat).skip(1) {
                    let end = piece.find(['"', '\'']).unwrap_or(piece.len());
                    let r = piece[..end].trim_start_matches("./");
                    if r.is_empty() || r.starts_with("data:") || r.contains("://") {
                        continue;
                    }
                    // Relative to the referencing asset's directory.
                    let dir = a.path.rsplit_once('/').map_or("", |(d, _)| d);
                    let full = if dir.is_empty() {
                        r.to_string()
                    } else {
                        format!("{dir}/{r}")
                    };
                    refs.push((a.path, full));
                }
            }
        }
        assert!(refs.iter().any(|(_, r)| r == "main.js"));
        assert!(refs.iter().any(|(_, r)| r == "skysvd-web/src/index.js"));
        assert!(refs.iter().any(|(_, r)| r == "skysvd-web/src/model.js"));
        for (from, r) in refs {
            assert!(
                embedded.contains(&r.as_str()),
                "{from} references {r}, which is not embedded"
            );
        }
    }

    #[test]
    fn unspecified_bind_prints_loopback() {
        let addr: SocketAddr = "0.0.0.0:8080".parse().unwrap();
        assert_eq!(url_for(addr), "http://127.0.0.1:8080/");
        let addr: SocketAddr = "[::1]:9".parse().unwrap();
        assert_eq!(url_for(addr), "http://[::1]:9/");
    }
}
