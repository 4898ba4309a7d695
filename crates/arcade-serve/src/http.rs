//! HTTP pieces shared by the servers (the review page; live collection uses
//! them too): binding with the loopback-only default, embedded assets, JSON
//! and error responses, and the checks every request goes through.
//!
//! The servers are small, local and synchronous, so they use `tiny_http` (a
//! well-kept HTTP/1.1 server without an async runtime) and handle requests
//! one at a time on the caller's thread. What this module adds is policy:
//!
//! - **Only the local user by default.** [`bind`] refuses a non-loopback
//!   address unless the caller passes `allow_remote` (a command-line flag), and
//!   then returns a warning to print.
//! - **No DNS rebinding, no cross-site writes.** On a loopback address a
//!   request's `Host` must name that address (`127.0.0.1:PORT`,
//!   `localhost:PORT` or `[::1]:PORT`), else 403; a request that changes
//!   state must carry `Content-Type: application/json` (which a cross-site
//!   form cannot send without the browser asking first) and, when it has an
//!   `Origin`, one that matches the `Host`.
//! - **Only embedded assets.** Files are looked up by exact path in a table
//!   of [`Asset`]s compiled into the binary; nothing is read from disk, so
//!   no path (`..`, `%2e%2e`, absolute) can reach a file.
//! - **Bounded bodies.** [`read_json_body`] reads at most a given number of
//!   bytes (413 beyond) and answers malformed JSON with 400.

use std::io::{Cursor, Read};
use std::net::{IpAddr, SocketAddr};

use serde_json::{Value, json};
use tiny_http::{Header, Request, Response, Server, StatusCode};

use crate::error::{Error, Result};

/// A file compiled into the binary, served at `path`.
#[derive(Clone, Copy, Debug)]
pub struct Asset {
    /// URL path, starting with `/`.
    pub path: &'static str,
    /// MIME type.
    pub content_type: &'static str,
    /// The bytes.
    pub body: &'static [u8],
}

/// The compact WebGL renderer shared by the pages (`assets/common/renderer.js`).
pub const RENDERER_JS: Asset = Asset {
    path: "/assets/common/renderer.js",
    content_type: "text/javascript; charset=utf-8",
    body: include_bytes!("../assets/common/renderer.js"),
};

/// The stylesheet shared by the pages (`assets/common/style.css`).
pub const STYLE_CSS: Asset = Asset {
    path: "/assets/common/style.css",
    content_type: "text/css; charset=utf-8",
    body: include_bytes!("../assets/common/style.css"),
};

/// A response with an in-memory body.
pub type HttpResponse = Response<Cursor<Vec<u8>>>;

/// A bound server and what requests to it must look like.
pub struct Listener {
    /// The server.
    pub server: Server,
    /// The address it listens on (the port filled in when 0 was asked for).
    pub addr: SocketAddr,
    /// `Host` values accepted (`None`: any, when remote access was allowed).
    pub allowed_hosts: Option<Vec<String>>,
    /// A warning to print (set when listening beyond the loopback interface).
    pub warning: Option<String>,
}

impl std::fmt::Debug for Listener {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Listener")
            .field("addr", &self.addr)
            .field("allowed_hosts", &self.allowed_hosts)
            .finish_non_exhaustive()
    }
}

impl Listener {
    /// The URL a browser on this machine opens.
    pub fn url(&self) -> String {
        let ip = match self.addr.ip() {
            ip if ip.is_unspecified() => IpAddr::from([127, 0, 0, 1]),
            ip => ip,
        };
        match ip {
            IpAddr::V6(v6) => format!("http://[{v6}]:{}/", self.addr.port()),
            IpAddr::V4(v4) => format!("http://{v4}:{}/", self.addr.port()),
        }
    }
}

/// Listens on `host:port` (port 0: one the system picks). A non-loopback
/// `host` is refused unless `allow_remote`, and then comes with a warning.
pub fn bind(host: IpAddr, port: u16, allow_remote: bool) -> Result<Listener> {
    let asked = SocketAddr::new(host, port);
    if !host.is_loopback() && !allow_remote {
        return Err(Error::Bind {
            addr: asked.to_string(),
            reason: "it is not a loopback address, so other machines could reach the server; \
                     pass --allow-remote to listen there anyway"
                .into(),
        });
    }
    let server = Server::http(asked).map_err(|e| Error::Bind {
        addr: asked.to_string(),
        reason: e.to_string(),
    })?;
    let addr = server.server_addr().to_ip().ok_or_else(|| Error::Bind {
        addr: asked.to_string(),
        reason: "the server has no IP address".into(),
    })?;
    let (allowed_hosts, warning) = if host.is_loopback() {
        let p = addr.port();
        (
            Some(vec![
                format!("127.0.0.1:{p}"),
                format!("localhost:{p}"),
                format!("[::1]:{p}"),
            ]),
            None,
        )
    } else {
        (
            None,
            Some(format!(
                "warning: listening on {addr}, beyond this machine: anyone who can reach it \
                 can see the data and make decisions (there is no authentication)"
            )),
        )
    };
    Ok(Listener {
        server,
        addr,
        allowed_hosts,
        warning,
    })
}

/// An HTTP error: status and one-line message (sent as `{"error": message}`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HttpError {
    /// Status code (4xx or 5xx).
    pub status: u16,
    /// What was wrong.
    pub message: String,
}

impl HttpError {
    /// An error with `status`.
    pub fn new(status: u16, message: impl Into<String>) -> Self {
        Self {
            status,
            message: message.into(),
        }
    }

    /// The response.
    pub fn response(&self) -> HttpResponse {
        json_response(self.status, &json!({ "error": self.message }))
    }
}

fn header(name: &str, value: &str) -> Option<Header> {
    Header::from_bytes(name.as_bytes(), value.as_bytes()).ok()
}

fn with_common_headers(r: HttpResponse, content_type: &str) -> HttpResponse {
    // Bodies are in memory: send a Content-Length, never chunks.
    let mut r = r.with_chunked_threshold(usize::MAX);
    for (k, v) in [
        ("Content-Type", content_type),
        ("Cache-Control", "no-store"),
        ("X-Content-Type-Options", "nosniff"),
        ("X-Frame-Options", "DENY"),
        ("Referrer-Policy", "no-referrer"),
        (
            "Content-Security-Policy",
            "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; \
             connect-src 'self'; frame-ancestors 'none'",
        ),
    ] {
        if let Some(h) = header(k, v) {
            r.add_header(h);
        }
    }
    r
}

/// A JSON response.
pub fn json_response(status: u16, value: &Value) -> HttpResponse {
    let body = serde_json::to_vec(value).unwrap_or_else(|_| b"{}".to_vec());
    with_common_headers(
        Response::from_data(body).with_status_code(StatusCode(status)),
        "application/json",
    )
}

/// The response serving `asset`.
pub fn asset_response(asset: &Asset) -> HttpResponse {
    with_common_headers(Response::from_data(asset.body.to_vec()), asset.content_type)
}

/// The asset of `assets` at `path` (exact match; no file system).
pub fn find_asset<'a>(assets: &'a [Asset], path: &str) -> Option<&'a Asset> {
    assets.iter().find(|a| a.path == path)
}

/// The path of a request URL, without query or fragment.
pub fn url_path(url: &str) -> &str {
    let end = url.find(['?', '#']).unwrap_or(url.len());
    &url[..end]
}

/// The value of request header `name` (case-insensitive).
pub fn request_header(req: &Request, name: &str) -> Option<String> {
    req.headers()
        .iter()
        .find(|h| h.field.as_str().as_str().eq_ignore_ascii_case(name))
        .map(|h| h.value.as_str().to_owned())
}

/// Whether a request may change state (anything but GET and HEAD).
pub fn is_write(req: &Request) -> bool {
    !matches!(
        req.method(),
        tiny_http::Method::Get | tiny_http::Method::Head
    )
}

/// The checks every request goes through (see the module docs): the
/// `Host` header against `allowed_hosts`, and for writes the `Origin`.
pub fn check_request(req: &Request, allowed_hosts: Option<&[String]>) -> Result<(), HttpError> {
    let Some(host) = request_header(req, "Host") else {
        return Err(HttpError::new(400, "the request has no Host header"));
    };
    if let Some(allowed) = allowed_hosts
        && !allowed.iter().any(|a| a.eq_ignore_ascii_case(&host))
    {
        return Err(HttpError::new(
            403,
            format!("Host '{host}' is not this server's address"),
        ));
    }
    if is_write(req)
        && let Some(origin) = request_header(req, "Origin")
        && !origin.eq_ignore_ascii_case(&format!("http://{host}"))
    {
        return Err(HttpError::new(
            403,
            format!("requests from '{origin}' are not accepted"),
        ));
    }
    Ok(())
}

/// Reads a JSON body of at most `limit` bytes; it must be sent as
/// `application/json`.
pub fn read_json_body(req: &mut Request, limit: usize) -> Result<Value, HttpError> {
    let content_type = request_header(req, "Content-Type").unwrap_or_default();
    let mime = content_type
        .split(';')
        .next()
        .unwrap_or_default()
        .trim()
        .to_ascii_lowercase();
    if mime != "application/json" {
        return Err(HttpError::new(
            415,
            format!("the body must be application/json, not '{content_type}'"),
        ));
    }
    if req.body_length().is_some_and(|n| n > limit) {
        return Err(HttpError::new(
            413,
            format!("the body is larger than {limit} bytes"),
        ));
    }
    let mut body = Vec::new();
    let limit_u64 = u64::try_from(limit).unwrap_or(u64::MAX);
    req.as_reader()
        .take(limit_u64.saturating_add(1))
        .read_to_end(&mut body)
        .map_err(|e| HttpError::new(400, format!("the body could not be read: {e}")))?;
    if body.len() > limit {
        return Err(HttpError::new(
            413,
            format!("the body is larger than {limit} bytes"),
        ));
    }
    serde_json::from_slice(&body).map_err(|e| HttpError::new(400, format!("malformed JSON: {e}")))
}

/// Sends `response`, logging (not failing on) a client that went away.
pub fn respond(req: Request, response: HttpResponse) {
    if let Err(e) = req.respond(response) {
        tracing::debug!("the client went away before the response was sent: {e}");
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn url_path_drops_query_and_fragment() {
        assert_eq!(url_path("/api/x?y=1"), "/api/x");
        assert_eq!(url_path("/a#b"), "/a");
        assert_eq!(url_path("/"), "/");
    }

    #[test]
    fn assets_are_found_by_exact_path_only() {
        let assets = [RENDERER_JS, STYLE_CSS];
        assert!(find_asset(&assets, "/assets/common/renderer.js").is_some());
        for p in [
            "/assets/common/../common/renderer.js",
            "/assets/common/%72enderer.js",
            "/assets/common/renderer.js/",
            "assets/common/renderer.js",
            "/ASSETS/common/renderer.js",
        ] {
            assert!(find_asset(&assets, p).is_none(), "{p}");
        }
    }

    #[test]
    fn remote_binding_needs_the_flag() {
        let e = bind(IpAddr::from([0, 0, 0, 0]), 0, false).unwrap_err();
        assert!(e.to_string().contains("--allow-remote"), "{e}");
        let l = bind(IpAddr::from([127, 0, 0, 1]), 0, false).unwrap();
        assert!(l.warning.is_none());
        assert!(l.url().starts_with("http://127.0.0.1:"));
        assert_ne!(l.addr.port(), 0);
    }
}
