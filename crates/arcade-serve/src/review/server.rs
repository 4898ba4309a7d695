//! The review page's web server: routes, one request at a time on the
//! caller's thread (see [`crate::http`] for the checks every request passes).

use std::net::IpAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use tiny_http::{Method, Request};

use super::{FinishReport, Review};
use crate::error::Result;
use crate::http::{
    self, Asset, HttpError, HttpResponse, Listener, RENDERER_JS, STYLE_CSS, asset_response,
    json_response,
};

const INDEX_HTML: Asset = Asset {
    path: "/",
    content_type: "text/html; charset=utf-8",
    body: include_bytes!("../../assets/review/index.html"),
};

const APP_JS: Asset = Asset {
    path: "/assets/review/app.js",
    content_type: "text/javascript; charset=utf-8",
    body: include_bytes!("../../assets/review/app.js"),
};

const ASSETS: [Asset; 4] = [
    INDEX_HTML,
    Asset {
        path: "/index.html",
        ..INDEX_HTML
    },
    APP_JS,
    RENDERER_JS,
];

/// The largest request body accepted (a decision is a few dozen bytes).
const BODY_LIMIT: usize = 4096;

/// Why [`ReviewServer::serve`] returned.
#[derive(Clone, Debug)]
pub enum ServeOutcome {
    /// The page finished the review: the output is written.
    Finished(FinishReport),
    /// The stop flag was set (e.g. Ctrl-C).
    Stopped,
    /// The time given ran out (serve again to go on).
    TimedOut,
}

/// The review page's server.
#[derive(Debug)]
pub struct ReviewServer {
    listener: Listener,
}

impl ReviewServer {
    /// Listens on `host:port` (see [`http::bind`]: loopback only unless
    /// `allow_remote`).
    pub fn bind(host: IpAddr, port: u16, allow_remote: bool) -> Result<Self> {
        Ok(Self {
            listener: http::bind(host, port, allow_remote)?,
        })
    }

    /// The URL to open.
    pub fn url(&self) -> String {
        self.listener.url()
    }

    /// The port listened on.
    pub fn port(&self) -> u16 {
        self.listener.addr.port()
    }

    /// A warning to print (listening beyond this machine).
    pub fn warning(&self) -> Option<&str> {
        self.listener.warning.as_deref()
    }

    /// Serves `review` until the page finishes it, `stop` is set, or
    /// `budget` (when given) has passed.
    pub fn serve(
        &self,
        review: &mut Review,
        stop: &AtomicBool,
        budget: Option<Duration>,
    ) -> Result<ServeOutcome> {
        let start = Instant::now();
        loop {
            if stop.load(Ordering::SeqCst) {
                return Ok(ServeOutcome::Stopped);
            }
            let mut wait = Duration::from_millis(100);
            if let Some(b) = budget {
                let left = b.saturating_sub(start.elapsed());
                if left.is_zero() {
                    return Ok(ServeOutcome::TimedOut);
                }
                wait = wait.min(left);
            }
            let req = match self.listener.server.recv_timeout(wait) {
                Ok(Some(r)) => r,
                Ok(None) => continue,
                Err(e) => {
                    tracing::debug!("accepting a request failed: {e}");
                    continue;
                }
            };
            if let Some(report) = self.handle(review, req) {
                return Ok(ServeOutcome::Finished(report));
            }
        }
    }

    fn handle(&self, review: &mut Review, mut req: Request) -> Option<FinishReport> {
        if let Err(e) = http::check_request(&req, self.listener.allowed_hosts.as_deref()) {
            tracing::debug!(
                url = req.url(),
                status = e.status,
                "request refused: {}",
                e.message
            );
            http::respond(req, e.response());
            return None;
        }
        let path = http::url_path(req.url()).to_owned();
        let method = req.method().clone();
        let (response, finished) = match route(review, &method, &path, &mut req) {
            Ok((r, f)) => (r, f),
            Err(e) => (e.response(), None),
        };
        http::respond(req, response);
        finished
    }
}

type Routed = std::result::Result<(HttpResponse, Option<FinishReport>), HttpError>;

fn only(method: &Method, allowed: Method) -> std::result::Result<(), HttpError> {
    if *method == allowed {
        Ok(())
    } else {
        Err(HttpError::new(
            405,
            format!("{method} is not allowed here (use {allowed})"),
        ))
    }
}

fn route(review: &mut Review, method: &Method, path: &str, req: &mut Request) -> Routed {
    if let Some(asset) = http::find_asset(&ASSETS, path) {
        only(method, Method::Get)?;
        return Ok((asset_response(asset), None));
    }
    if path == STYLE_CSS.path {
        only(method, Method::Get)?;
        return Ok((asset_response(&STYLE_CSS), None));
    }
    match path {
        "/api/session" => {
            only(method, Method::Get)?;
            Ok((json_response(200, &review.session_json()), None))
        }
        "/api/decision" => {
            only(method, Method::Post)?;
            let body = http::read_json_body(req, BODY_LIMIT)?;
            let (index, decision) = parse_decision(&body)?;
            if index >= review.decisions().len() {
                return Err(HttpError::new(
                    404,
                    format!(
                        "there is no candidate {index} ({} candidates)",
                        review.decisions().len()
                    ),
                ));
            }
            if review.finished().is_some() {
                return Err(HttpError::new(409, "the review is finished"));
            }
            review
                .decide(index, decision)
                .map_err(|e| HttpError::new(500, e.to_string()))?;
            let (total, decided, accepted) = review.counts();
            Ok((
                json_response(
                    200,
                    &json!({
                        "index": index,
                        "decision": super::decision_str(decision),
                        "counts": {"total": total, "decided": decided, "accepted": accepted},
                    }),
                ),
                None,
            ))
        }
        "/api/finish" => {
            only(method, Method::Post)?;
            let body = http::read_json_body(req, BODY_LIMIT)?;
            if !body.is_object() {
                return Err(HttpError::new(400, "the body must be a JSON object"));
            }
            if !review.all_decided() {
                let (total, decided, _) = review.counts();
                return Err(HttpError::new(
                    409,
                    format!("{} of {total} candidates are undecided", total - decided),
                ));
            }
            let report = review
                .finish()
                .map_err(|e| HttpError::new(500, e.to_string()))?;
            Ok((json_response(200, &json!(report)), Some(report)))
        }
        p if p.starts_with("/api/candidates/") => {
            only(method, Method::Get)?;
            let tail = &p["/api/candidates/".len()..];
            let index: usize = tail
                .parse()
                .map_err(|_| HttpError::new(400, format!("'{tail}' is not a candidate number")))?;
            let n = review.decisions().len();
            if index >= n {
                return Err(HttpError::new(
                    404,
                    format!("there is no candidate {index} ({n} candidates)"),
                ));
            }
            let v = review
                .candidate_json(index)
                .map_err(|e| HttpError::new(500, e.to_string()))?;
            Ok((json_response(200, &v), None))
        }
        _ => Err(HttpError::new(404, format!("nothing at '{path}'"))),
    }
}

fn parse_decision(body: &Value) -> std::result::Result<(usize, super::Decision), HttpError> {
    let Some(obj) = body.as_object() else {
        return Err(HttpError::new(400, "the body must be a JSON object"));
    };
    if let Some(k) = obj.keys().find(|k| *k != "index" && *k != "decision") {
        return Err(HttpError::new(400, format!("unknown field '{k}'")));
    }
    let index = obj
        .get("index")
        .and_then(Value::as_u64)
        .and_then(|i| usize::try_from(i).ok())
        .ok_or_else(|| HttpError::new(400, "\"index\" must be a candidate number"))?;
    let decision = match obj.get("decision") {
        Some(Value::String(s)) if s == "accepted" => Some(true),
        Some(Value::String(s)) if s == "rejected" => Some(false),
        Some(Value::Null) => None,
        Some(other) => {
            return Err(HttpError::new(
                400,
                format!("\"decision\" must be \"accepted\", \"rejected\" or null, not {other}"),
            ));
        }
        None => return Err(HttpError::new(400, "\"decision\" is missing")),
    };
    Ok((index, decision))
}
