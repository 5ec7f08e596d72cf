//! `mrocs navdata decode FILE [--json]`.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, bail};
use ardrone::proto::navdata::{Checksum, Navdata};
use serde_json::{Value, json};

pub fn decode(file: &Path, as_json: bool) -> anyhow::Result<()> {
    // One datagram: at most what UDP carries.
    let bytes = crate::input::read_bytes(file, 65_535)?;
    let (nav, checksum) = Navdata::decode_unverified(&bytes)
        .with_context(|| format!("{} is not a navdata datagram", file.display()))?;
    let checksum_value = match checksum {
        Checksum::Valid(value) => value,
        Checksum::Mismatch { computed, received } => bail!(
            "{}: checksum mismatch: computed {computed}, packet says {received}",
            file.display()
        ),
        Checksum::Missing => bail!("{}: truncated navdata: no checksum option", file.display()),
    };
    let out = if as_json {
        to_json(&nav, checksum_value).to_string()
    } else {
        summary(&nav, checksum_value, bytes.len())
    };
    super::print_line(&out)
}

/// The `--json` object: the packet as serde writes it, plus the derived names.
pub(super) fn to_json(nav: &Navdata, checksum: u32) -> Value {
    let mut value = serde_json::to_value(nav).unwrap_or(Value::Null);
    if let Value::Object(map) = &mut value {
        map.insert("state_bits".into(), json!(nav.state.names()));
        map.insert("checksum".into(), json!(checksum));
        map.insert("checksum_ok".into(), json!(true));
        map.insert(
            "control_state".into(),
            nav.control_state()
                .map_or(Value::Null, |c| json!(c.to_string())),
        );
        let extended: Vec<_> = nav
            .options
            .extended_tags()
            .map(|(tag, extra)| json!({"tag": tag, "extra_bytes": extra}))
            .collect();
        if !extended.is_empty() {
            map.insert("extended_options".into(), json!(extended));
        }
    }
    value
}

fn summary(nav: &Navdata, checksum: u32, len: usize) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "navdata: {len} bytes, sequence {}, checksum {checksum} (valid)",
        nav.sequence
    );
    let _ = writeln!(
        s,
        "state:   0x{:08x} {}",
        nav.state.bits(),
        nav.state.names().join(" ")
    );
    let _ = writeln!(
        s,
        "vision:  {}",
        if nav.vision_defined != 0 {
            "defined"
        } else {
            "not defined"
        }
    );
    let o = &nav.options;
    if let Some(d) = &o.demo {
        let _ = writeln!(
            s,
            "control: {}\nbattery: {} %\nattitude: pitch {:.3}° roll {:.3}° yaw {:.3}°\naltitude: {:.3} m\nvelocity: vx {:.3} vy {:.3} vz {:.3} mm/s",
            nav.control_state()
                .map(|c| c.to_string())
                .unwrap_or_default(),
            d.vbat_flying_percentage,
            d.theta / 1000.0,
            d.phi / 1000.0,
            d.psi / 1000.0,
            d.altitude as f64 / 1000.0,
            d.vx,
            d.vy,
            d.vz,
        );
    }
    if let Some(t) = &o.time {
        let _ = writeln!(s, "uptime:  {:.6} s", t.seconds());
    }
    if let Some(r) = &o.raw_measures {
        let _ = writeln!(s, "vbat:    {} mV", r.vbat_raw);
    }
    if let Some(g) = &o.gps {
        let _ = writeln!(
            s,
            "gps:     {:.6}, {:.6} ({} satellites)",
            g.latitude, g.longitude, g.nb_satellites
        );
    }
    let names = o.names();
    let _ = write!(s, "options: {} ({})", names.len(), names.join(" "));
    for u in &o.unknown {
        let _ = write!(s, "\n         unknown tag {} ({} bytes)", u.tag, u.size());
    }
    s
}
