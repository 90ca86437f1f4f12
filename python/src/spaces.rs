//! What the policy chooses (the action spaces) and what it sees (the observation features), with their units and
//! bounds.

use hevsim_control::QConfig;

use crate::limits::Limits;

/// The action space of an environment.
#[derive(Clone, Debug, PartialEq)]
pub enum ActionSpace {
    /// An index into a list of EM torques \[N.m\]: the paper's 20 (`QConfig::paper`) or the `learning`
    /// configuration's 36.
    Discrete {
        name: &'static str,
        torques: Vec<f64>,
    },
    /// The EM torque command itself \[N.m\], within `[low, high]`.
    Continuous { low: f64, high: f64 },
}

/// Names accepted by [`ActionSpace::named`].
pub const ACTION_SPACES: &[&str] = &["paper", "learning", "continuous"];

impl ActionSpace {
    /// `paper`, `learning` or `continuous` (over the paper's span, -100..250 N.m, unless `range` is given).
    pub fn named(name: &str, range: Option<(f64, f64)>) -> Result<ActionSpace, String> {
        let discrete = |name: &'static str, config: QConfig| ActionSpace::Discrete {
            name,
            torques: config.actions_nm,
        };
        let space = match name {
            "paper" => discrete("paper", QConfig::paper()),
            "learning" => discrete("learning", QConfig::learning()),
            "continuous" => {
                let paper = QConfig::paper().actions_nm;
                let (low, high) = range.unwrap_or((paper[0], paper[paper.len() - 1]));
                if !(low.is_finite() && high.is_finite() && low < high) {
                    return Err(format!(
                        "torque_range: ({low}, {high}) must be two finite torques, low < high"
                    ));
                }
                return Ok(ActionSpace::Continuous { low, high });
            }
            _ => {
                return Err(format!(
                    "action_space {name:?}: not one of {}",
                    ACTION_SPACES.join(", ")
                ))
            }
        };
        if range.is_some() {
            return Err(format!(
                "torque_range: only for action_space \"continuous\", not {name:?}"
            ));
        }
        Ok(space)
    }

    /// The EM torque command \[N.m\] of action `a` (an index for the discrete spaces). Errors name the action.
    #[inline]
    pub fn torque(&self, a: f64) -> Result<f64, String> {
        match self {
            ActionSpace::Discrete { torques, .. } => {
                if a.fract() == 0.0 && a >= 0.0 && (a as usize) < torques.len() {
                    Ok(torques[a as usize])
                } else {
                    Err(format!(
                        "action {a} is not an action index 0..{}",
                        torques.len() - 1
                    ))
                }
            }
            &ActionSpace::Continuous { low, high } => {
                if a.is_finite() && a >= low && a <= high {
                    Ok(a)
                } else {
                    Err(format!(
                        "action {a} N.m is outside the torque range [{low}, {high}]"
                    ))
                }
            }
        }
    }
}

/// One entry of the observation vector.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Feature {
    /// Vehicle speed at the communication point \[m/s\], in [0, top speed].
    VehicleSpeed,
    /// The driver's torque demand the coming step starts with \[N.m\] at the transmission input (0 while braking),
    /// in [0, torque_ref].
    TorqueDemand,
    /// Battery state of charge, in [soc_min, soc_max].
    Soc,
    /// Mean acceleration over the last step, `(v(t) - v(t - 1 s)) / 1 s` \[m/s2\] (0 at reset): what a causal
    /// controller knows of where the car is going (the predictive ECMS's predictor uses it).
    Acceleration,
    /// 1 if the engine burnt fuel during the last step, else 0 (0 at reset).
    EngineOn,
    /// The gear the coming step starts in, 1..4.
    Gear,
}

/// The default observation: the paper controller's inputs.
pub const DEFAULT_FEATURES: &[Feature] =
    &[Feature::VehicleSpeed, Feature::TorqueDemand, Feature::Soc];

impl Feature {
    pub const ALL: [Feature; 6] = [
        Feature::VehicleSpeed,
        Feature::TorqueDemand,
        Feature::Soc,
        Feature::Acceleration,
        Feature::EngineOn,
        Feature::Gear,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Feature::VehicleSpeed => "vehicle_speed",
            Feature::TorqueDemand => "torque_demand",
            Feature::Soc => "soc",
            Feature::Acceleration => "acceleration",
            Feature::EngineOn => "engine_on",
            Feature::Gear => "gear",
        }
    }

    pub fn unit(self) -> &'static str {
        match self {
            Feature::VehicleSpeed => "m/s",
            Feature::TorqueDemand => "N.m",
            Feature::Soc | Feature::EngineOn | Feature::Gear => "1",
            Feature::Acceleration => "m/s2",
        }
    }

    pub fn named(name: &str) -> Result<Feature, String> {
        Feature::ALL
            .into_iter()
            .find(|f| f.name() == name)
            .ok_or_else(|| {
                format!(
                    "observation feature {name:?}: not one of {}",
                    Feature::ALL.map(Feature::name).join(", ")
                )
            })
    }

    /// Lower and upper bound for the vehicle with `limits` (all finite; see [`Limits`] for where each comes from).
    pub fn bounds(self, limits: &Limits) -> (f64, f64) {
        match self {
            Feature::VehicleSpeed => (0.0, limits.top_speed),
            Feature::TorqueDemand => (0.0, limits.torque_ref),
            Feature::Soc => (limits.soc_min, limits.soc_max),
            Feature::EngineOn => (0.0, 1.0),
            Feature::Acceleration => (limits.min_acceleration, limits.max_acceleration),
            Feature::Gear => (1.0, limits.gears),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn action_spaces() {
        let paper = ActionSpace::named("paper", None).unwrap();
        assert_eq!(paper.torque(0.0), Ok(-100.0));
        assert_eq!(paper.torque(19.0), Ok(250.0));
        assert_eq!(
            paper.torque(20.0).unwrap_err(),
            "action 20 is not an action index 0..19"
        );
        assert!(paper.torque(f64::NAN).unwrap_err().contains("NaN"));
        assert!(paper.torque(1.5).is_err() && paper.torque(-1.0).is_err());
        let learning = ActionSpace::named("learning", None).unwrap();
        assert_eq!(learning.torque(10.0), Ok(0.0));
        let c = ActionSpace::named("continuous", None).unwrap();
        assert_eq!(
            c,
            ActionSpace::Continuous {
                low: -100.0,
                high: 250.0
            }
        );
        assert_eq!(c.torque(12.5), Ok(12.5));
        assert!(c.torque(251.0).unwrap_err().contains("251"));
        assert!(c.torque(f64::INFINITY).is_err());
        assert!(ActionSpace::named("continuous", Some((5.0, 5.0))).is_err());
        assert!(ActionSpace::named("paper", Some((0.0, 5.0))).is_err());
        assert!(ActionSpace::named("box", None)
            .unwrap_err()
            .contains("\"box\""));
    }

    #[test]
    fn features_by_name() {
        for f in Feature::ALL {
            assert_eq!(Feature::named(f.name()), Ok(f));
        }
        assert!(Feature::named("rpm").unwrap_err().contains("\"rpm\""));
    }
}
