//! `mrocs status | mission start NAME | land | emergency`: a client of a running
//! daemon's control API.

use crate::commands::say;
use std::time::Duration;

use anyhow::{Context, bail};
use serde_json::Value;

use crate::cli::ApiArgs;
use crate::config::Config;

/// The daemon answers within this, or is considered gone.
const TIMEOUT: Duration = Duration::from_secs(10);

struct Client {
    base: String,
    token: Option<String>,
    agent: ureq::Agent,
}

impl Client {
    fn new(api: &ApiArgs) -> anyhow::Result<Self> {
        let (addr, token) = match &api.config {
            Some(file) => {
                let config = Config::load(file)?;
                (config.control.bind.to_string(), config.token()?)
            }
            None => (api.api.clone(), api.token.clone()),
        };
        let agent = ureq::Agent::config_builder()
            .timeout_global(Some(TIMEOUT))
            .http_status_as_error(false)
            .build()
            .into();
        Ok(Self {
            base: format!("http://{addr}"),
            token,
            agent,
        })
    }

    /// The answer, if it is a success.
    fn call(&self, method: &str, path: &str) -> anyhow::Result<Value> {
        let (status, body) = self.send(method, path)?;
        if !(200..300).contains(&status) {
            let why = body["error"].as_str().unwrap_or("no reason given");
            bail!("the daemon refused ({status}): {why}");
        }
        Ok(body)
    }

    /// The answer's status code and JSON body, whatever the status.
    fn send(&self, method: &str, path: &str) -> anyhow::Result<(u16, Value)> {
        let url = format!("{}{path}", self.base);
        let auth = self.token.as_ref().map(|t| format!("Bearer {t}"));
        let attempt = || match method {
            "GET" => {
                let mut r = self.agent.get(&url);
                if let Some(a) = &auth {
                    r = r.header("Authorization", a);
                }
                r.call()
            }
            _ => {
                // JSON, as the API requires of every POST (see
                // `service::api::browser_refusal`).
                let mut r = self.agent.post(&url).content_type("application/json");
                if let Some(a) = &auth {
                    r = r.header("Authorization", a);
                }
                r.send("{}")
            }
        };
        // A daemon shedding a flood of connections may close ours before it
        // read the request: status, land and emergency are safe to ask again
        // (starting a mission is not).
        let idempotent = method == "GET" || path == "/v1/land" || path == "/v1/emergency";
        let mut response = attempt();
        for _ in 0..3 {
            match &response {
                Err(ureq::Error::Io(e)) if idempotent && shed(e) => {
                    std::thread::sleep(Duration::from_millis(50));
                    response = attempt();
                }
                _ => break,
            }
        }
        let response = response.map_err(|e| {
            anyhow::anyhow!(
                "no daemon answers at {}: {e} (is `mrocs daemon` running?)",
                self.base
            )
        })?;
        let status = response.status();
        let body: Value = response
            .into_body()
            .read_json()
            .with_context(|| format!("{url}: the answer is not JSON"))?;
        Ok((status.as_u16(), body))
    }
}

/// How a connection the daemon closed before answering shows.
fn shed(e: &std::io::Error) -> bool {
    use std::io::ErrorKind::{BrokenPipe, ConnectionAborted, ConnectionReset, UnexpectedEof};
    matches!(
        e.kind(),
        ConnectionReset | ConnectionAborted | BrokenPipe | UnexpectedEof
    )
}

pub fn status(api: &ApiArgs, json: bool) -> anyhow::Result<()> {
    let status = Client::new(api)?.call("GET", "/v1/status")?;
    if json {
        say!("{status}");
        return Ok(());
    }
    say!(
        "mrocs {}, up {:.0} s: {}",
        status["version"].as_str().unwrap_or("?"),
        status["uptime_s"].as_f64().unwrap_or(0.0),
        status["summary"].as_str().unwrap_or("")
    );
    say!(
        "{:<12} {:<9} {:<15} {:<11} {:<20} {:>7} {:>9}",
        "DRONE",
        "ROLE",
        "ADDRESS",
        "LINK",
        "STATE",
        "BATTERY",
        "ALTITUDE"
    );
    for d in status["drones"].as_array().into_iter().flatten() {
        let text = |k: &str| d[k].as_str().unwrap_or("-").to_owned();
        say!(
            "{:<12} {:<9} {:<15} {:<11} {:<20} {:>7} {:>9}",
            text("name"),
            text("role"),
            text("address"),
            text("link"),
            if d["emergency"] == true {
                "EMERGENCY".to_owned()
            } else {
                text("flight_state")
            },
            d["battery_percent"]
                .as_u64()
                .map_or("-".into(), |b| format!("{b}%")),
            d["altitude_m"]
                .as_f64()
                .map_or("-".into(), |a| format!("{a:.2} m")),
        );
    }
    let m = &status["mission"];
    if m.is_object() {
        say!(
            "mission {} ({}), round {}/{}; report in {}",
            m["mission"].as_str().unwrap_or("?"),
            m["state"].as_str().unwrap_or("?"),
            m["round"],
            m["rounds_planned"],
            m["dir"].as_str().unwrap_or("?")
        );
        let live = m["current"].as_object().map(|_| &m["current"]);
        for r in m["rounds"].as_array().into_iter().flatten().chain(live) {
            say!("  {}", round_line(r));
        }
    } else {
        say!(
            "no mission has run; configured: {}",
            strings(&status["missions"]).join(", ")
        );
    }
    Ok(())
}

/// `round 1: triangle ("victim found") -> triangle 0.93 "victim found" ok`
pub fn round_line(r: &Value) -> String {
    let recognized = match r["recognized"].as_str() {
        Some(p) => format!(
            "{p} {:.2} {}{}",
            r["confidence"].as_f64().unwrap_or(0.0),
            r["message"]
                .as_str()
                .map_or("(no message)".to_owned(), |m| format!("{m:?}")),
            if r["correct"] == true {
                " ok"
            } else {
                " WRONG"
            }
        ),
        None => format!(
            "... (forager {}, follower {})",
            r["forager_phase"].as_str().unwrap_or("?"),
            r["follower_phase"].as_str().unwrap_or("?")
        ),
    };
    let w = &r["waggle"];
    let place = match (
        w["decoded_bearing_deg"].as_f64(),
        w["decoded_distance_m"].as_f64(),
    ) {
        (Some(b), Some(d)) => format!(
            "; read {b:.1}° {d:.1} m from {} runs{}",
            w["runs_seen"],
            w["arrival_error_m"]
                .as_f64()
                .map_or(String::new(), |e| format!(
                    ", landed {e:.2} m from the place"
                ))
        ),
        _ => String::new(),
    };
    format!(
        "round {}: {} ({:?}) -> {recognized}{place}",
        r["round"],
        r["sent"].as_str().unwrap_or("?"),
        r["message_sent"].as_str().unwrap_or("")
    )
}

pub fn start(name: &str, api: &ApiArgs, json: bool) -> anyhow::Result<()> {
    let path = format!("/v1/missions/{}/start", encode_segment(name));
    let started = Client::new(api)?.call("POST", &path)?;
    if json {
        say!("{started}");
    } else {
        say!(
            "mission {name} started: {} rounds, {} dances, {} watches (follow it with `mrocs status`)",
            started["rounds"],
            started["forager"].as_str().unwrap_or("?"),
            started["follower"].as_str().unwrap_or("?")
        );
    }
    Ok(())
}

pub fn land(api: &ApiArgs, json: bool) -> anyhow::Result<()> {
    action(api, "/v1/land", "landing", json)
}

pub fn emergency(api: &ApiArgs, json: bool) -> anyhow::Result<()> {
    action(api, "/v1/emergency", "motors cut", json)
}

/// Land or emergency: one line per drone, and a failure unless navdata
/// confirmed the command on every one (the daemon answers 502 then).
fn action(api: &ApiArgs, path: &str, what: &str, json: bool) -> anyhow::Result<()> {
    let (status, done) = Client::new(api)?.send("POST", path)?;
    if status != 200 && status != 502 {
        let why = done["error"].as_str().unwrap_or("no reason given");
        bail!("the daemon refused ({status}): {why}");
    }
    let drones = done["drones"].as_array().cloned().unwrap_or_default();
    if json {
        say!("{done}");
    } else {
        if drones.is_empty() {
            say!("{what}: no drone is configured");
        }
        for d in &drones {
            let name = d["drone"].as_str().unwrap_or("?");
            match d["why"].as_str() {
                None => say!("{what}: {name} (confirmed by its navdata)"),
                Some(why) => say!("{what}: {name} NOT CONFIRMED: {why}"),
            }
        }
        if let Some(m) = done["mission_stopped"].as_str() {
            say!("mission {m} stopped");
        }
    }
    let unconfirmed: Vec<&str> = drones
        .iter()
        .filter(|d| d["confirmed"] != true)
        .filter_map(|d| d["drone"].as_str())
        .collect();
    if status == 502 || !unconfirmed.is_empty() {
        bail!(
            "not confirmed on {}: check them with `mrocs status`",
            unconfirmed.join(", ")
        );
    }
    Ok(())
}

/// The strings of a JSON array (none if it is not one).
fn strings(array: &Value) -> Vec<&str> {
    array
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(Value::as_str)
        .collect()
}

/// Percent-encodes a mission name for the URL path.
fn encode_segment(s: &str) -> String {
    s.bytes()
        .map(|b| match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'~' => {
                (b as char).to_string()
            }
            _ => format!("%{b:02X}"),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mission_names_are_encoded() {
        assert_eq!(encode_segment("survey-1"), "survey-1");
        assert_eq!(encode_segment("a b/c"), "a%20b%2Fc");
    }
}
