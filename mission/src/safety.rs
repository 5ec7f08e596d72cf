//! The safety policy every mission runs under: battery thresholds, link loss, a
//! geofence box and an altitude ceiling. Sans-IO: it judges a snapshot and says
//! what must happen; the mission state machines obey.

use serde::{Deserialize, Serialize};

/// A box in the mission frame, metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeoBox {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl GeoBox {
    pub fn contains(&self, p: [f64; 3]) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }
}

/// Every field has a default, so a config names only what it changes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyPolicy {
    /// Battery percent below which the current round is finished, then the drone lands.
    pub battery_finish: u32,
    /// Below this, the drone flies back to its start and lands.
    pub battery_return: u32,
    /// Below this, it lands where it is.
    pub battery_land: u32,
    /// Navdata silence after which the drone is told to hover, seconds.
    pub link_hover_after: f64,
    /// Silence after which it is told to land (the firmware itself lands after its
    /// own com-lost hover), seconds.
    pub link_land_after: f64,
    pub geofence: Option<GeoBox>,
    /// Metres above the take-off point.
    pub ceiling: f64,
}

impl Default for SafetyPolicy {
    fn default() -> Self {
        Self {
            battery_finish: 30,
            battery_return: 20,
            battery_land: 12,
            link_hover_after: 0.3,
            link_land_after: 2.0,
            geofence: None,
            ceiling: 3.0,
        }
    }
}

/// What the policy demands, most urgent first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Verdict {
    /// Land now: battery critical, link long gone, out of the fence or too high.
    LandNow(Reason),
    /// The link is quiet: hold position until it comes back.
    Hover(Reason),
    /// Go back to the start, then land.
    ReturnAndLand(Reason),
    /// Finish the round, then land.
    FinishThenLand(Reason),
    Fine,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Reason {
    Battery,
    LinkLost,
    Geofence,
    Ceiling,
}

impl SafetyPolicy {
    /// Checks the thresholds make sense together; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if !(self.battery_land <= self.battery_return && self.battery_return <= self.battery_finish)
        {
            return Err((
                "battery_land",
                format!(
                    "battery thresholds must rise land <= return <= finish (got {} / {} / {})",
                    self.battery_land, self.battery_return, self.battery_finish
                ),
            ));
        }
        if self.battery_finish > 100 {
            return Err(("battery_finish", "a battery percent is at most 100".into()));
        }
        if !(self.link_hover_after > 0.0
            && self.link_hover_after < self.link_land_after
            && self.link_land_after.is_finite())
        {
            return Err((
                "link_hover_after",
                "must be positive and shorter than link_land_after".into(),
            ));
        }
        // The firmware's own `altitude_max` tops out at 100 m.
        if !(self.ceiling > 0.0 && self.ceiling <= 100.0) {
            return Err(("ceiling", "must be more than 0 and at most 100 m".into()));
        }
        // A link silent for a minute is no link to hover on.
        if self.link_land_after > 60.0 {
            return Err(("link_land_after", "must be at most 60 s".into()));
        }
        if let Some(g) = self.geofence {
            // Written so that NaN fails too.
            if (0..3)
                .any(|i| !(g.min[i] < g.max[i] && g.min[i].is_finite() && g.max[i].is_finite()))
            {
                return Err(("geofence", "min must be below max on every axis".into()));
            }
        }
        Ok(())
    }

    /// Judges one moment: the estimated position, the battery, the navdata silence.
    pub fn assess(&self, position: [f64; 3], battery: u32, silence: f64) -> Verdict {
        if silence >= self.link_land_after {
            return Verdict::LandNow(Reason::LinkLost);
        }
        if self.geofence.is_some_and(|g| !g.contains(position)) {
            return Verdict::LandNow(Reason::Geofence);
        }
        if position[2] > self.ceiling {
            return Verdict::LandNow(Reason::Ceiling);
        }
        if battery < self.battery_land {
            return Verdict::LandNow(Reason::Battery);
        }
        if silence >= self.link_hover_after {
            return Verdict::Hover(Reason::LinkLost);
        }
        if battery < self.battery_return {
            return Verdict::ReturnAndLand(Reason::Battery);
        }
        if battery < self.battery_finish {
            return Verdict::FinishThenLand(Reason::Battery);
        }
        Verdict::Fine
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validation_names_the_bad_field() {
        assert_eq!(SafetyPolicy::default().validate(), Ok(()));
        let upside_down = SafetyPolicy {
            battery_land: 40,
            ..SafetyPolicy::default()
        };
        assert_eq!(upside_down.validate().unwrap_err().0, "battery_land");
        let no_ceiling = SafetyPolicy {
            ceiling: 0.0,
            ..SafetyPolicy::default()
        };
        assert_eq!(no_ceiling.validate().unwrap_err().0, "ceiling");
        let flat = SafetyPolicy {
            geofence: Some(GeoBox {
                min: [0.0; 3],
                max: [1.0, 1.0, 0.0],
            }),
            ..SafetyPolicy::default()
        };
        assert_eq!(flat.validate().unwrap_err().0, "geofence");
    }

    #[test]
    fn the_most_urgent_verdict_wins() {
        let p = SafetyPolicy {
            geofence: Some(GeoBox {
                min: [-5.0, -5.0, 0.0],
                max: [5.0, 5.0, 4.0],
            }),
            ..SafetyPolicy::default()
        };
        let here = [0.0, 0.0, 1.0];
        assert_eq!(p.assess(here, 80, 0.0), Verdict::Fine);
        assert_eq!(
            p.assess(here, 25, 0.0),
            Verdict::FinishThenLand(Reason::Battery)
        );
        assert_eq!(
            p.assess(here, 15, 0.0),
            Verdict::ReturnAndLand(Reason::Battery)
        );
        assert_eq!(p.assess(here, 10, 0.0), Verdict::LandNow(Reason::Battery));
        assert_eq!(p.assess(here, 80, 0.5), Verdict::Hover(Reason::LinkLost));
        assert_eq!(
            p.assess(here, 15, 0.5),
            Verdict::Hover(Reason::LinkLost),
            "no return flight blind"
        );
        assert_eq!(p.assess(here, 80, 2.5), Verdict::LandNow(Reason::LinkLost));
        assert_eq!(
            p.assess([6.0, 0.0, 1.0], 80, 0.0),
            Verdict::LandNow(Reason::Geofence)
        );
        assert_eq!(
            p.assess([0.0, 0.0, 3.5], 80, 0.0),
            Verdict::LandNow(Reason::Ceiling)
        );
    }
}
