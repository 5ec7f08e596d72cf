//! The dashboard in a real headless Chromium, against `mrocs daemon` flying the
//! simulator: the page loads without a console error, starts the mission with
//! its own button, shows telemetry that changes and the follower's eye moving,
//! shows the verdict when the round decides, its Land all button lands both
//! drones, and the finished run's figures and recording show in the page.
//! Screenshots are kept in the test's scratch folder.

#![allow(clippy::unwrap_used)]

#[path = "common/browser.rs"]
mod browser;
mod common;

use std::time::Duration;

use browser::Browser;
use common::daemon::{Setup, ready_daemon};
use common::scratch;
use sim::firmware::Phase;

/// A drone's field as the page shows it.
fn field(drone: &str, key: &str) -> String {
    format!(
        "const d = document.querySelector('.drone[data-name=\"{drone}\"] dd[data-key=\"{key}\"]');"
    )
}

/// The eye canvas, summarised: its brightness's mean and spread, and a
/// fingerprint that changes when the picture does.
const EYE_SIGNATURE: &str = r#"
    const c = document.getElementById('eye');
    const px = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let sum = 0, squares = 0, print = 0, n = 0;
    for (let i = 0; i < px.length; i += 4 * 97) {
        const v = (px[i] + px[i + 1] + px[i + 2]) / 3;
        sum += v; squares += v * v; n += 1;
        print = (print * 31 + px[i] + 7 * px[i + 1] + 13 * px[i + 2]) % 1000000007;
    }
    const mean = sum / n;
    return { mean, spread: Math.sqrt(Math.max(0, squares / n - mean * mean)), print,
             frames: window.mrocs.eye.frames };
"#;

#[tokio::test(flavor = "multi_thread")]
async fn the_dashboard_shows_the_flight_live_and_lands_both_drones() {
    let (Setup { first, sim, .. }, daemon) = ready_daemon("dashboard", 250).await;
    let shots = scratch("dashboard", "screenshots");
    std::fs::create_dir_all(&shots).unwrap();
    let url = format!("http://{first}:7411/#token=s3cret");

    let browser = tokio::task::block_in_place(|| {
        let browser = Browser::start();
        browser.open(&url);
        browser.wait_for(
            "the live status",
            Duration::from_secs(20),
            "return window.mrocs.statuses >= 3",
        );
        assert_eq!(
            browser.run("return document.getElementById('link').textContent"),
            "live"
        );
        browser.wait_for(
            "the configured missions",
            Duration::from_secs(5),
            "return document.getElementById('missions').value",
        );
        browser.screenshot(&shots.join("1-idle.png"));
        browser.click("#start");
        browser.wait_for(
            "the start's answer",
            Duration::from_secs(10),
            "return document.getElementById('answer').textContent.includes('started paper')",
        );

        // Telemetry that changes: the forager's altitude as it climbs.
        let climbing = format!(
            "{} return d && parseFloat(d.textContent) > 0.3 && d.textContent",
            field("alpha", "altitude")
        );
        let before = browser.wait_for("the forager airborne", Duration::from_secs(60), &climbing);
        let changed = format!(
            "{} return d && d.textContent !== {before} && d.textContent",
            field("alpha", "altitude")
        );
        browser.wait_for("the altitude changing", Duration::from_secs(20), &changed);
        let rate = format!(
            "{} return d && d.textContent.includes('Hz') && d.textContent",
            field("bravo", "navdata")
        );
        browser.wait_for("the navdata rate", Duration::from_secs(10), &rate);

        // The follower's eye: pictures that are not blank, and that move.
        let first_look = browser.wait_for(
            "the follower's eye",
            Duration::from_secs(60),
            &format!("const s = (() => {{ {EYE_SIGNATURE} }})(); return s.frames >= 10 && s.spread > 8 && s"),
        );
        let print = first_look["print"].clone();
        browser.wait_for(
            "the eye's picture changing",
            Duration::from_secs(20),
            &format!(
                "const s = (() => {{ {EYE_SIGNATURE} }})(); return s.print !== {print} && s.spread > 8 && s"
            ),
        );
        browser.wait_for(
            "the recogniser's picture",
            Duration::from_secs(60),
            "return window.mrocs.eye.recogniser > 0",
        );
        browser.screenshot(&shots.join("2-watching.png"));

        // The verdict, once the round decides.
        let verdict = browser.wait_for(
            "the round's verdict",
            Duration::from_secs(180),
            "return document.getElementById('eye-verdict').dataset.verdict",
        );
        assert!(
            ["triangle", "circle", "rectangle", "none"].contains(&verdict.as_str().unwrap()),
            "{verdict}"
        );
        browser.screenshot(&shots.join("3-verdict.png"));
        assert_eq!(browser.console_errors(), Vec::<String>::new());

        // Emergency asks first; cancelled, it cuts nothing.
        browser.click("#emergency");
        assert_eq!(
            browser.run("return document.getElementById('confirm-emergency').hidden"),
            false
        );
        browser.click("#emergency-no");
        assert_eq!(
            browser.run("return document.getElementById('confirm-emergency').hidden"),
            true
        );
        browser.click("#land");
        browser
    });
    assert_ne!(
        sim.phase(0),
        Phase::Emergency,
        "a cancelled emergency cut nothing"
    );

    common::until_shown(
        Duration::from_secs(60),
        || sim.phase(0) == Phase::Landed && sim.phase(1) == Phase::Landed,
        || format!("not landed: {:?} {:?}", sim.phase(0), sim.phase(1)),
    )
    .await;

    tokio::task::block_in_place(|| {
        let answer = browser.wait_for(
            "land all's answer",
            Duration::from_secs(20),
            "const a = document.getElementById('answer').textContent; return a.startsWith('land all: ') && a",
        );
        assert!(
            answer.as_str().unwrap().contains("alpha confirmed")
                && answer.as_str().unwrap().contains("bravo confirmed"),
            "{answer}"
        );
        browser.wait_for(
            "the mission's end in the page",
            Duration::from_secs(60),
            "return document.getElementById('mission-line').textContent.includes('landed')",
        );
        // The run is listed among the past ones, with its figures.
        browser.wait_for(
            "the past run",
            Duration::from_secs(20),
            "return document.querySelectorAll('#runs tbody tr').length",
        );
        browser.click("#runs tbody tr");
        browser.wait_for(
            "the run's figures",
            Duration::from_secs(20),
            "return document.querySelectorAll('#run img').length >= 3",
        );
        // Its recording plays in the page.
        browser.click("#run button");
        let width = browser.wait_for(
            "the recording playing",
            Duration::from_secs(30),
            "const v = document.querySelector('#run video'); \
             return v && !v.error && v.readyState >= 2 && v.videoWidth",
        );
        assert_eq!(width, 640);
        browser.screenshot(&shots.join("4-landed.png"));
        assert_eq!(browser.console_errors(), Vec::<String>::new());
        let latencies = browser.run(
            "const l = window.mrocs.eye.latencies.slice().sort((a, b) => a - b); \
             return [l.length, l[Math.floor(l.length / 2)], l[Math.floor(l.length * 0.99)]]",
        );
        eprintln!(
            "dashboard: {latencies} (pictures, p50 and p99 decoded-to-shown ms); screenshots in {}",
            shots.display()
        );
    });
    for shot in [
        "1-idle.png",
        "2-watching.png",
        "3-verdict.png",
        "4-landed.png",
    ] {
        let image = image::open(shots.join(shot)).unwrap();
        assert!(image.width() > 1000, "{shot}");
    }
    drop(browser);
    daemon.signal("TERM");
    let (code, err) = tokio::task::block_in_place(|| daemon.wait(Duration::from_secs(60)));
    assert_eq!(code, Some(0), "{err}");
}
