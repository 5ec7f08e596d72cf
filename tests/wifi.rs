//! `mrocs drone wifi join|forget` end to end: the real binary against the
//! simulator's telnet shell, which moves the simulated drone to its new
//! loopback address when it joins a network the ground station is on.

#![allow(clippy::unwrap_used)]

mod common;

use std::net::{IpAddr, Ipv4Addr};

use common::mrocs_blocking as mrocs;
use common::{one_line_error, stdout};
use sim::render::Environment;
use sim::{SimConfig, Simulator};

/// One simulated drone without video on this test's own addresses.
async fn drone(lane: u8) -> (Simulator, Ipv4Addr) {
    let first = common::fleet_base(lane);
    let mut config = SimConfig::fleet(1, first, Environment::Indoor, 3);
    config.video = false;
    (Simulator::start(config).await.unwrap(), first)
}

/// `mrocs drone --addr AT --telnet-port 2323 wifi REST...`
fn wifi(at: Ipv4Addr, rest: &[&str]) -> Vec<String> {
    let mut args: Vec<String> = [
        "drone",
        "--addr",
        &at.to_string(),
        "--telnet-port",
        "2323",
        "wifi",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    args.extend(rest.iter().map(|s| s.to_string()));
    args
}

fn next(ip: Ipv4Addr, by: u32) -> Ipv4Addr {
    Ipv4Addr::from(u32::from(ip) + by)
}

#[tokio::test(flavor = "multi_thread")]
async fn a_drone_joins_an_open_network_answers_there_and_forgets_it() {
    let (sim, first) = drone(70).await;
    let moved = next(first, 1);
    let args = [
        "join",
        "--ssid",
        "mrocs-field",
        "--address",
        &moved.to_string(),
    ];
    let out = mrocs(wifi(
        first,
        &[
            &args[..],
            &["--netmask", "255.0.0.0", "--persist", "--wait", "20"],
        ]
        .concat(),
    ))
    .await;
    let said = stdout(&out);
    assert!(
        out.status.success(),
        "{said}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(said.contains(&format!("{moved} answers")), "{said}");
    assert_eq!(sim.addrs()[0].ip, IpAddr::V4(moved));
    let script = sim
        .with_world(|w| {
            w.drones[0]
                .shell
                .file("/data/mrocs-wifi.sh")
                .map(str::to_owned)
        })
        .unwrap();
    assert!(
        script.contains(&format!("ifconfig ath0 {moved} netmask 255.0.0.0 up")),
        "{script}"
    );
    // The drone flies on its new address.
    let status = mrocs(vec![
        "drone".into(),
        "--addr".into(),
        moved.to_string(),
        "status".into(),
    ])
    .await;
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    // Nothing answers where it was.
    let gone = mrocs(vec![
        "drone".into(),
        "--addr".into(),
        first.to_string(),
        "--timeout".into(),
        "1".into(),
        "status".into(),
    ])
    .await;
    assert!(!gone.status.success());

    let out = mrocs(wifi(moved, &["forget"])).await;
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let hooked = sim.with_world(|w| {
        (
            w.drones[0].shell.file("/data/mrocs-wifi.sh").is_some(),
            w.drones[0]
                .shell
                .file("/bin/wifi_setup.sh")
                .unwrap()
                .contains("mrocs-wifi"),
        )
    });
    assert_eq!(hooked, (false, false));
}

#[tokio::test(flavor = "multi_thread")]
async fn an_encrypted_or_absent_network_is_refused_and_the_drone_stays() {
    let (sim, first) = drone(74).await;
    let elsewhere = next(first, 1).to_string();
    for (ssid, says) in [
        ("home", "encrypted (WPA2)"),
        ("nowhere", "no network named \"nowhere\""),
        ("$(reboot)", "printable characters"),
    ] {
        let out = mrocs(wifi(
            first,
            &["join", "--ssid", ssid, "--address", &elsewhere],
        ))
        .await;
        let err = one_line_error(&out);
        assert!(err.contains(says), "{ssid}: {err}");
    }
    assert_eq!(sim.addrs()[0].ip, IpAddr::V4(first));
}

#[tokio::test(flavor = "multi_thread")]
async fn a_join_that_leaves_the_ground_station_behind_is_reported_failed() {
    // An open network this machine is not on: the drone goes, and never answers.
    let (_sim, first) = drone(78).await;
    let elsewhere = next(first, 1).to_string();
    let out = mrocs(wifi(
        first,
        &[
            "join",
            "--ssid",
            "elsewhere",
            "--address",
            &elsewhere,
            "--wait",
            "3",
        ],
    ))
    .await;
    let err = one_line_error(&out);
    assert!(
        err.contains(&format!("did not answer on {elsewhere}")),
        "{err}"
    );
}
