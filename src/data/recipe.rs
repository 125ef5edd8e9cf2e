//! Recipes: what a network learns from a log (its input features, its target channel and
//! which samples count), independent of what the network is for.

use crate::data::features::Feature;
use serde::{Deserialize, Serialize};

/// What a network is trained on: the input features computed from a log, the target channel
/// and the sample filter. [`crate::estimators::spec::EstimatorSpec::recipe`] gives an
/// estimator's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recipe<'a> {
    /// The name used in messages (the estimator's).
    pub name: &'a str,
    /// Input features, in network input order.
    pub inputs: &'a [Feature],
    /// The target channel.
    pub target: &'a str,
    /// Which samples of a log are used.
    pub filter: SampleFilter,
}

/// Which samples of a log an estimator is trained and judged on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SampleFilter {
    /// Every sample.
    All,
    /// Only while the car is turning: `abs(delta_sw) >= min_abs_rad` (the paper's §2.2: "limited
    /// to the cases when the vehicle is actually making a turn, represented by a steering
    /// angle larger than a given minimum").
    Turning {
        /// Smallest steering-wheel angle magnitude kept \[rad\].
        min_abs_rad: f64,
    },
    /// Only while `abs(vx) >= min_speed`: slip (eq. 3 divides by `v`) and `beta = atan2(vy, vx)`
    /// are not defined at standstill.
    Moving {
        /// Smallest longitudinal speed magnitude kept [m/s].
        min_speed: f64,
    },
}

impl SampleFilter {
    /// The channel the filter reads, if any.
    pub fn channel(&self) -> Option<&'static str> {
        match self {
            SampleFilter::All => None,
            SampleFilter::Turning { .. } => Some("delta_sw"),
            SampleFilter::Moving { .. } => Some("vx"),
        }
    }

    /// Whether a sample whose filter channel has value `v` is kept (always for [`All`]).
    ///
    /// [`All`]: SampleFilter::All
    pub fn keeps(&self, v: f64) -> bool {
        match *self {
            SampleFilter::All => true,
            SampleFilter::Turning { min_abs_rad } => v.abs() >= min_abs_rad,
            SampleFilter::Moving { min_speed } => v.abs() >= min_speed,
        }
    }

    /// A sentence for reports: "abs(delta_sw) >= 0.0175 rad".
    pub fn describe(&self) -> String {
        match *self {
            SampleFilter::All => "all samples".into(),
            SampleFilter::Turning { min_abs_rad } => {
                format!("abs(delta_sw) >= {min_abs_rad} rad (turning)")
            }
            SampleFilter::Moving { min_speed } => format!("abs(vx) >= {min_speed} m/s (moving)"),
        }
    }
}
