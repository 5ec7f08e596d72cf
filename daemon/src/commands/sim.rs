//! `mrocs sim`: simulated drones for any AR.Drone client.

use crate::commands::say;
use std::net::Ipv4Addr;
use std::time::Duration;

use anyhow::{Context, bail};
use sim::dynamics::Body;
use sim::faults::Faults;
use sim::{SimConfig, Simulator};

use crate::cli::SimArgs;
use crate::commands::shutdown_signal;

/// Checks that `n` simulated drones from `first` all stay on loopback: the
/// simulator (and the demo that embeds it) must never use another address.
pub(crate) fn loopback_fleet(first: Ipv4Addr, n: usize) -> anyhow::Result<()> {
    if !first.is_loopback() {
        bail!("--addr {first}: the simulator only listens on loopback addresses (127.0.0.0/8)");
    }
    let last = u64::from(u32::from(first)) + n.saturating_sub(1) as u64;
    if last >> 24 != 127 {
        bail!("{n} drones from {first} run past the loopback range");
    }
    Ok(())
}

pub async fn run(args: SimArgs) -> anyhow::Result<()> {
    if args.drones == 0 {
        bail!("--drones must be at least 1");
    }
    loopback_fleet(args.addr, args.drones)?;
    let env = args.env;
    let mut config = SimConfig::fleet(args.drones, args.addr, env, args.seed);
    for &(index, body) in &args.poses {
        let drone = config.drones.get_mut(index).with_context(|| {
            format!("--pose {index}=...: there are only {} drones", args.drones)
        })?;
        drone.start = body;
    }
    config.truth_log = args.truth.clone();
    config.video = !args.no_video;
    config.telnet_port = args.telnet_port;
    config.weather = args.wind.weather();
    let faults = args.faults.clone();
    if let Some((index, _)) = faults.iter().find(|(i, _)| *i >= args.drones) {
        bail!("--fault {index}=...: there are only {} drones", args.drones);
    }
    let simulator = Simulator::start(config.clone()).await?;
    for (index, f) in faults {
        simulator.set_faults(index, f);
        say!("  {} has faults: {f:?}", config.drones[index].name);
    }
    let wind = if args.wind.wind > 0.0 {
        format!(
            ", wind {} m/s from {:.0}°",
            args.wind.wind, args.wind.wind_from
        )
    } else {
        String::new()
    };
    say!(
        "simulating {} AR.Drone 2.0 ({env:?}, seed {}{wind}):",
        args.drones,
        args.seed
    );
    for d in &config.drones {
        let [x, y, z] = d.start.position;
        say!(
            "  {:<9} {:<15} navdata udp/{} video tcp/{} at udp/{} control tcp/{} telnet tcp/{}  start ({x:.2}, {y:.2}, {z:.2}) m, yaw {:.0}°",
            d.name,
            d.addr.ip,
            d.addr.navdata,
            d.addr.video,
            d.addr.at,
            d.addr.control,
            config.telnet_port,
            d.start.yaw.to_degrees()
        );
    }
    if let Some(truth) = &args.truth {
        say!("ground truth: {}", truth.display());
    }
    match args.seconds {
        Some(s) => {
            say!("running for {s} s");
            tokio::select! {
                () = tokio::time::sleep(Duration::from_secs_f64(s.max(0.0))) => {}
                () = shutdown_signal() => {}
            }
        }
        None => {
            say!("running until interrupted (Ctrl-C)");
            shutdown_signal().await;
        }
    }
    drop(simulator);
    say!("stopped");
    Ok(())
}

/// `INDEX=x,y,z,yaw_degrees` (`--pose`).
pub(crate) fn parse_pose(text: &str) -> anyhow::Result<(usize, Body)> {
    let (index, rest) = text.split_once('=').context("expected INDEX=x,y,z,yaw")?;
    let index: usize = index.trim().parse().context("the index is not a number")?;
    let values: Vec<f64> = rest
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .context("x, y, z and yaw must be numbers")?;
    let [x, y, z, yaw] = values[..] else {
        bail!("expected four numbers, x,y,z,yaw");
    };
    if !values.iter().all(|v| v.is_finite() && v.abs() <= 1000.0) {
        bail!("x, y, z and yaw must be within 1000 (metres, degrees)");
    }
    if z < 0.0 {
        bail!("z is below the ground");
    }
    Ok((index, Body::at([x, y, z], yaw.to_radians())))
}

/// `INDEX=key:value,...` (see `--fault`).
pub(crate) fn parse_faults(text: &str) -> anyhow::Result<(usize, Faults)> {
    let (index, rest) = text
        .split_once('=')
        .context("expected INDEX=key:value,...")?;
    let index: usize = index.trim().parse().context("the index is not a number")?;
    let mut f = Faults::default();
    for item in rest.split(',').filter(|s| !s.trim().is_empty()) {
        let (key, value) = item
            .split_once(':')
            .with_context(|| format!("{item:?} is not key:value"))?;
        // Named in messages only once known (and trimmed): never raw input.
        let key = key.trim();
        let number = || {
            value
                .trim()
                .parse::<f64>()
                .with_context(|| format!("{key}: {value:?} is not a number"))
        };
        let probability = || {
            let p = number()?;
            if (0.0..=1.0).contains(&p) {
                Ok(p)
            } else {
                bail!("{key}: {p} is not a probability (0..1)")
            }
        };
        // Up to 10 s: anything longer is a cut link (and a duration from an
        // infinite or huge number would not exist).
        let delay = || {
            let ms = number()?;
            if (0.0..=10_000.0).contains(&ms) {
                Ok(std::time::Duration::from_secs_f64(ms / 1000.0))
            } else {
                bail!("{key}: {ms} ms is not a delay of 0 to 10000 ms")
            }
        };
        match key {
            "navdata-loss" => f.navdata.loss = probability()?,
            "navdata-dup" => f.navdata.duplicate = probability()?,
            "navdata-reorder" => f.navdata.reorder = probability()?,
            "navdata-delay-ms" => f.navdata.delay = delay()?,
            "at-loss" => f.at.loss = probability()?,
            "at-dup" => f.at.duplicate = probability()?,
            "at-reorder" => f.at.reorder = probability()?,
            "at-delay-ms" => f.at.delay = delay()?,
            "corrupt" => f.corrupt_checksum = probability()?,
            "video-stall" => {
                f.video_stall = value.trim().parse().context("video-stall: true or false")?
            }
            other => bail!("unknown fault {other:?}"),
        }
    }
    Ok((index, f))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fleet_stays_on_loopback() {
        assert!(loopback_fleet(Ipv4Addr::new(127, 0, 0, 2), 2).is_ok());
        assert!(loopback_fleet(Ipv4Addr::new(127, 255, 255, 254), 2).is_ok());
        let past = loopback_fleet(Ipv4Addr::new(127, 255, 255, 255), 2).unwrap_err();
        assert!(
            past.to_string().contains("past the loopback range"),
            "{past}"
        );
        let outside = loopback_fleet(Ipv4Addr::UNSPECIFIED, 1).unwrap_err();
        assert!(outside.to_string().contains("loopback"), "{outside}");
    }

    #[test]
    fn poses_parse_and_bad_ones_say_why() {
        let (i, body) = parse_pose("1=2,3.5,0,90").unwrap();
        assert_eq!(i, 1);
        assert_eq!(body.position, [2.0, 3.5, 0.0]);
        assert!((body.yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        for bad in ["1=2,3", "x=1,2,3,4", "1=a,b,c,d", "0=0,0,-1,0", "1,2,3,4"] {
            assert!(parse_pose(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn faults_parse_and_bad_ones_say_why() {
        let (i, f) =
            parse_faults("1=navdata-loss:0.2,at-delay-ms:30,corrupt:0.05,video-stall:true")
                .unwrap();
        assert_eq!(i, 1);
        assert_eq!(f.navdata.loss, 0.2);
        assert_eq!(f.at.delay, std::time::Duration::from_millis(30));
        assert_eq!(f.corrupt_checksum, 0.05);
        assert!(f.video_stall);
        for bad in [
            "1=navdata-loss:2",
            "1=bogus:1",
            "1=at-loss",
            "x=at-loss:0.1",
        ] {
            assert!(parse_faults(bad).is_err(), "{bad}");
        }
    }
}
