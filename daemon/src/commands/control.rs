//! `mrocs status | mission start NAME | land | emergency`: a client of a running
//! daemon's control API.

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

    fn call(&self, method: &str, path: &str) -> anyhow::Result<Value> {
        let url = format!("{}{path}", self.base);
        let auth = self.token.as_ref().map(|t| format!("Bearer {t}"));
        let response = match method {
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
        if !status.is_success() {
            let why = body["error"].as_str().unwrap_or("no reason given");
            bail!("the daemon refused ({}): {why}", status.as_u16());
        }
        Ok(body)
    }
}

pub fn status(api: &ApiArgs, json: bool) -> anyhow::Result<()> {
    let status = Client::new(api)?.call("GET", "/v1/status")?;
    if json {
        println!("{status}");
        return Ok(());
    }
    println!(
        "mrocs {}, up {:.0} s: {}",
        status["version"].as_str().unwrap_or("?"),
        status["uptime_s"].as_f64().unwrap_or(0.0),
        status["summary"].as_str().unwrap_or("")
    );
    println!(
        "{:<12} {:<9} {:<15} {:<11} {:<20} {:>7} {:>9}",
        "DRONE", "ROLE", "ADDRESS", "LINK", "STATE", "BATTERY", "ALTITUDE"
    );
    for d in status["drones"].as_array().into_iter().flatten() {
        let text = |k: &str| d[k].as_str().unwrap_or("-").to_owned();
        println!(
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
        println!(
            "mission {} ({}), round {}/{}; report in {}",
            m["mission"].as_str().unwrap_or("?"),
            m["state"].as_str().unwrap_or("?"),
            m["round"],
            m["rounds_planned"],
            m["dir"].as_str().unwrap_or("?")
        );
        let live = m["current"].as_object().map(|_| &m["current"]);
        for r in m["rounds"].as_array().into_iter().flatten().chain(live) {
            println!("  {}", round_line(r));
        }
    } else {
        println!(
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
    format!(
        "round {}: {} ({:?}) -> {recognized}",
        r["round"],
        r["sent"].as_str().unwrap_or("?"),
        r["message_sent"].as_str().unwrap_or("")
    )
}

pub fn start(name: &str, api: &ApiArgs, json: bool) -> anyhow::Result<()> {
    let path = format!("/v1/missions/{}/start", encode_segment(name));
    let started = Client::new(api)?.call("POST", &path)?;
    if json {
        println!("{started}");
    } else {
        println!(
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
    action(api, "/v1/emergency", "motors cut on", json)
}

fn action(api: &ApiArgs, path: &str, what: &str, json: bool) -> anyhow::Result<()> {
    let done = Client::new(api)?.call("POST", path)?;
    if json {
        println!("{done}");
    } else {
        let drones = strings(&done["drones"]);
        println!(
            "{what}: {}",
            if drones.is_empty() {
                "no drone".to_owned()
            } else {
                drones.join(", ")
            }
        );
        if let Some(m) = done["mission_stopped"].as_str() {
            println!("mission {m} stopped");
        }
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
