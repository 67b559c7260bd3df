//! `skysvd view`: a tiny local HTTP server for the browser viewer.
//!
//! Serves the embedded web assets (compiled in with `include_str!`) and the model bytes at
//! `/model.skysvd`: the viewer's page (`web/`) and, under `/skysvd-web/src/`, the modules of
//! the skysvd-web package (`packages/skysvd-web/src/`) it imports; the three.js example
//! (`examples/three/`) at `/three/`, with three.js's own modules under `/vendor/three/` read at
//! run time from the checkout's `node_modules/three` (`npm ci`). Everything is local: no CDN,
//! no bundler.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::{Path, PathBuf};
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
        path: "skysvd-web/src/aerial.js",
        mime: "text/javascript; charset=utf-8",
        body: include_str!("../../../packages/skysvd-web/src/aerial.js"),
    },
    Asset {
        path: "skysvd-web/src/inflate.js",
        mime: "text/javascript; charset=utf-8",
        body: include_str!("../../../packages/skysvd-web/src/inflate.js"),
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
    Asset {
        path: "skysvd-web/src/conditions.js",
        mime: "text/javascript; charset=utf-8",
        body: include_str!("../../../packages/skysvd-web/src/conditions.js"),
    },
    Asset {
        path: "skysvd-web/src/transform.js",
        mime: "text/javascript; charset=utf-8",
        body: include_str!("../../../packages/skysvd-web/src/transform.js"),
    },
    Asset {
        path: "skysvd-web/src/three.js",
        mime: "text/javascript; charset=utf-8",
        body: include_str!("../../../packages/skysvd-web/src/three.js"),
    },
    // The three.js example (examples/three/), at /three/; three.js itself is read from disk
    // (`vendor_three`).
    Asset {
        path: "three/index.html",
        mime: "text/html; charset=utf-8",
        body: include_str!("../../../examples/three/index.html"),
    },
    Asset {
        path: "three/main.js",
        mime: "text/javascript; charset=utf-8",
        body: include_str!("../../../examples/three/main.js"),
    },
];

/// URL path of the model.
const MODEL_PATH: &str = "model.skysvd";

/// Response status, content type and body for a request path (query string already removed).
fn route(path: &str, model: &Arc<Vec<u8>>) -> (u16, &'static str, Body) {
    let p = path.trim_start_matches('/');
    let p = match p {
        "" => "index.html",
        "three" | "three/" => "three/index.html",
        p => p,
    };
    if let Some(rest) = p.strip_prefix(VENDOR_THREE) {
        return vendor_three(three_root().as_deref(), rest);
    }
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

/// URL prefix of three.js's files (the npm package `three`, read from disk: embedding them
/// would make `cargo build` depend on `npm ci`).
const VENDOR_THREE: &str = "vendor/three/";

/// `node_modules/three` of the current directory, else of the nearest directory above this
/// executable that has one (target/release/skysvd in a checkout: the checkout's).
fn three_root() -> Option<PathBuf> {
    let mut bases: Vec<PathBuf> = std::env::current_dir().into_iter().collect();
    if let Ok(exe) = std::env::current_exe() {
        bases.extend(exe.ancestors().skip(1).map(Path::to_path_buf));
    }
    bases
        .into_iter()
        .map(|b| b.join("node_modules/three"))
        .find(|d| {
            std::fs::read_to_string(d.join("package.json"))
                .is_ok_and(|p| p.contains("\"name\": \"three\""))
        })
}

/// A `.js` file of three.js under `root` for the URL path `rest` (after /vendor/three/).
/// Only plain names ([A-Za-z0-9._-], not starting with '.') separated by '/' are accepted, and
/// the resolved file must lie inside the root (no traversal, no symlink out of it).
fn vendor_three(root: Option<&Path>, rest: &str) -> (u16, &'static str, Body) {
    const TEXT: &str = "text/plain; charset=utf-8";
    let Some(root) = root else {
        return (
            404,
            TEXT,
            Body::Static(
                b"404: three.js is not installed. skysvd view serves /vendor/three/ from \
node_modules/three in the current directory or in the skysvd checkout holding this \
executable: run `npm ci` there.\n",
            ),
        );
    };
    let plain = |s: &str| {
        !s.is_empty()
            && !s.starts_with('.')
            && s.bytes()
                .all(|b| b.is_ascii_alphanumeric() || b"._-".contains(&b))
    };
    let not_found = (404, TEXT, Body::Static(&b"404 not found\n"[..]));
    if !rest.ends_with(".js") || !rest.split('/').all(plain) {
        return not_found;
    }
    let (Ok(root), Ok(file)) = (root.canonicalize(), root.join(rest).canonicalize()) else {
        return not_found;
    };
    if !file.starts_with(&root) || !file.is_file() {
        return not_found;
    }
    match std::fs::read(&file) {
        Ok(bytes) => (200, "text/javascript; charset=utf-8", Body::Owned(bytes)),
        Err(_) => not_found,
    }
}

enum Body {
    Static(&'static [u8]),
    Model(Arc<Vec<u8>>),
    Owned(Vec<u8>),
}

impl Body {
    fn bytes(&self) -> &[u8] {
        match self {
            Body::Static(b) => b,
            Body::Model(m) => m.as_slice(),
            Body::Owned(b) => b,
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
                    // Relative to the referencing asset's directory; absolute from the root
                    // (a directory means its index.html).
                    let dir = a.path.rsplit_once('/').map_or("", |(d, _)| d);
                    let full = if let Some(abs) = r.strip_prefix('/') {
                        match abs.strip_suffix('/') {
                            Some(d) => format!("{d}/index.html"),
                            None => abs.to_string(),
                        }
                    } else if dir.is_empty() {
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
    fn serves_the_three_example_and_its_modules() {
        let url = start(b"SKYSVDMD".to_vec());
        for path in ["/three/", "/three", "/three/index.html"] {
            let r = get(&url, path);
            assert_eq!(r.status, 200, "{path}");
            assert!(String::from_utf8(r.body).unwrap().contains("importmap"));
        }
        assert_eq!(get(&url, "/three/main.js").status, 200);
        assert_eq!(get(&url, "/skysvd-web/src/three.js").status, 200);
    }

    #[test]
    fn vendor_three_serves_files_inside_its_root_only() {
        let dir = std::env::temp_dir().join(format!("skysvd-vendor-{}", std::process::id()));
        let root = dir.join("node_modules/three");
        std::fs::create_dir_all(root.join("build")).unwrap();
        std::fs::write(root.join("build/three.module.js"), "export const A = 1;\n").unwrap();
        std::fs::write(root.join("package.json"), "{}").unwrap();
        std::fs::write(dir.join("secret.js"), "no").unwrap();
        let (status, mime, body) = vendor_three(Some(&root), "build/three.module.js");
        assert_eq!((status, mime), (200, "text/javascript; charset=utf-8"));
        assert_eq!(body.bytes(), b"export const A = 1;\n");
        for bad in [
            "../../secret.js",
            "build/../../../secret.js",
            "build/./three.module.js",
            "/etc/passwd.js",
            "build//three.module.js",
            "package.json",
            "build/%2e%2e/x.js",
            "build\\three.module.js",
            "build/missing.js",
            "build",
            "",
        ] {
            assert_eq!(vendor_three(Some(&root), bad).0, 404, "{bad}");
        }
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(dir.join("secret.js"), root.join("build/out.js")).unwrap();
            assert_eq!(
                vendor_three(Some(&root), "build/out.js").0,
                404,
                "symlink out"
            );
        }
        let (status, _, body) = vendor_three(None, "build/three.module.js");
        assert_eq!(status, 404);
        assert!(String::from_utf8_lossy(body.bytes()).contains("npm ci"));
        std::fs::remove_dir_all(&dir).unwrap();
        // Through the server: traversal in the URL is refused whatever is installed.
        let url = start(b"SKYSVDMD".to_vec());
        assert_eq!(get(&url, "/vendor/three/../../Cargo.toml").status, 404);
        assert_eq!(get(&url, "/vendor/three/../package.json").status, 404);
    }

    #[test]
    fn unspecified_bind_prints_loopback() {
        let addr: SocketAddr = "0.0.0.0:8080".parse().unwrap();
        assert_eq!(url_for(addr), "http://127.0.0.1:8080/");
        let addr: SocketAddr = "[::1]:9".parse().unwrap();
        assert_eq!(url_for(addr), "http://[::1]:9/");
    }
}
