//! The estimator catalogue: which networks vestim trains, what each reads, what it estimates,
//! how big it is and which samples it is trained and judged on.
//!
//! Inputs and hidden sizes follow Khaled et al., "Vehicle Variable Estimation in Diagnostic
//! Context" (§4):
//!
//! | estimator | inputs | hidden | samples |
//! |---|---|---|---|
//! | `fz_w` (one per wheel) | `ax`, `ay` | 19 (§4.1) | all |
//! | `fy_w` (one per wheel) | `ay`, `delta_sw` | 40 (§4.2) | only while `abs(delta_sw)` exceeds a minimum |
//! | `slip_w` (one per wheel) | `vx`, `omega_w`, `fz_w` | 53 (§4.3) | only above a minimum speed |
//! | `yaw_rate` | `omega_fl-omega_fr`, `omega_fl-omega_rl`, `ay` | 37 (§4.4) | all |
//! | `beta` | `ay`, `yaw_rate/vx`, `delta_sw` | chosen by a scan | only above a minimum speed |
//!
//! The slip networks' `fz_w` input is [`Feature::Estimated`]: the simulated force when they are
//! trained, the `fz_w` network's output when the integrated estimator runs (the paper's Fig. 8).
//!
//! # Why these inputs for the body sideslip angle
//!
//! The paper promises `beta` in its abstract but never reports it. Its inputs here are signals
//! an ESP-equipped car measures: the lateral accelerometer `ay`, the yaw-rate gyro `yaw_rate`
//! divided by the longitudinal speed `vx` (from the wheel speeds, as the slip networks already
//! assume), and the steering-wheel angle `delta_sw`. The physics says why these:
//! - the linear single-track model in steady state gives
//!   `beta = l_R yaw_rate / vx - m l_F ay / (l c_R)` (Mitschke and Wallentowitz, "Dynamik der
//!   Kraftfahrzeuge", 2004; Rajamani, "Vehicle Dynamics and Control", 2012, §3.3): a geometric
//!   part in the body's turning curvature `yaw_rate / vx` and a tire part in `ay`. With these
//!   two as inputs the steady-state map is the same at every speed, so a network trained on a
//!   slalom at one speed still applies at another; fed `yaw_rate` and `vx` separately it has to
//!   learn the division from a training set whose turns are all at one speed, and it does not
//!   (on the double lane change its total error was 2 to 4 times larger, see the report);
//! - the kinematic relation `d(beta)/dt = ay / vx - yaw_rate` (small `beta`) says `beta` builds
//!   up where curvature and lateral acceleration disagree, which is the transient between a
//!   steering input and the body's response; `delta_sw` carries that command (it leads `ay` and
//!   `yaw_rate`), so a static map can tell a turn-in from a steady turn of the same `ay`.
//!
//! `vx` itself is left out (the training turns are all at one speed, so its effect cannot be
//! learnt), and so are the wheel speeds (their left-right difference is another yaw-rate
//! measurement). The curvature's denominator is floored at the catalogue's minimum speed. The
//! hidden size is not the paper's (it has none); [`CatalogueConfig::beta_hidden`] has a default
//! chosen by the validation error of a small scan that a full hidden-size scan
//! (`vestim scan`) may replace.

use crate::data::features::Feature;
use crate::data::recipe::Recipe;
pub use crate::data::recipe::SampleFilter;
use crate::metrics::Tolerance;
use crate::nn::Arch;
use serde::{Deserialize, Serialize};

/// The wheels in the order used everywhere in the catalogue (FL, FR, RL, RR), as the suffixes
/// of their channel names (`fz_fl`, ...); the order of [`crate::log::channels::Wheel::ALL`],
/// which the baselines use too.
pub const WHEELS: [&str; 4] = ["fl", "fr", "rl", "rr"];

/// What an estimator estimates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Variable {
    /// Vertical tire force of one wheel \[N\].
    Fz,
    /// Lateral tire force of one wheel, wheel frame \[N\].
    Fy,
    /// Longitudinal wheel slip of one wheel, paper eq. 3 [-].
    Slip,
    /// Yaw rate [rad/s].
    YawRate,
    /// Body sideslip angle \[rad\].
    Beta,
}

impl Variable {
    /// All variables, in catalogue order.
    pub const ALL: [Variable; 5] = [
        Variable::Fz,
        Variable::Fy,
        Variable::Slip,
        Variable::YawRate,
        Variable::Beta,
    ];

    /// Short name as used in estimator names and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Variable::Fz => "fz",
            Variable::Fy => "fy",
            Variable::Slip => "slip",
            Variable::YawRate => "yaw_rate",
            Variable::Beta => "beta",
        }
    }

    /// Whether there is one estimator per wheel.
    pub fn per_wheel(self) -> bool {
        matches!(self, Variable::Fz | Variable::Fy | Variable::Slip)
    }

    /// The hidden size the paper chose (§4), `None` for `beta` (not reported).
    pub fn paper_hidden(self) -> Option<usize> {
        match self {
            Variable::Fz => Some(19),
            Variable::Fy => Some(40),
            Variable::Slip => Some(53),
            Variable::YawRate => Some(37),
            Variable::Beta => None,
        }
    }
}

/// One estimator: a network's inputs, target, size and sample filter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimatorSpec {
    /// Unique name, e.g. `fz_rl`, `yaw_rate`.
    pub name: String,
    /// What it estimates.
    pub variable: Variable,
    /// The wheel, for per-wheel estimators ("fl", "fr", "rl", "rr").
    pub wheel: Option<String>,
    /// Its inputs, in order.
    pub inputs: Vec<Feature>,
    /// The logged channel it estimates.
    pub target: String,
    /// Hidden units.
    pub hidden: usize,
    /// Which samples it is trained and judged on.
    pub filter: SampleFilter,
    /// The band for "share of samples within tolerance".
    pub tolerance: Tolerance,
    /// The networks' architecture: the paper's plain MLP unless training chose otherwise
    /// ([`ArchPlan`]); absent in files written before cascades existed (plain).
    #[serde(default, skip_serializing_if = "Arch::is_mlp")]
    pub arch: Arch,
}

/// Which architecture an estimator is trained with, or that training picks it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ArchChoice {
    /// The paper's plain MLP.
    Mlp,
    /// A cascade network (direct input-to-output weights beside the hidden layer).
    Cascade,
    /// A grey-box estimator: the estimator's physical structure, linear in its parameters,
    /// fitted by least squares on the training samples, plus a plain network on the residual
    /// ([`crate::estimators::greybox`]); a plain network where vestim has no structure (slip).
    #[serde(rename = "greybox")]
    GreyBox,
    /// The physical structure alone, fitted by least squares on the training samples, with no
    /// network ([`crate::estimators::greybox`]); a plain network where vestim has no structure
    /// (slip).
    Physics,
    /// [`ArchChoice::GreyBox`] on the structure with the speed input
    /// ([`EstimatorSpec::with_speed`]: the yaw rate's loaded rolling radius); the grey-box
    /// without it where an estimator has none.
    #[serde(rename = "greybox+vx")]
    GreyBoxSpeed,
    /// [`ArchChoice::Physics`] on the structure with the speed input; the structure without
    /// it where an estimator has none.
    #[serde(rename = "physics+vx")]
    PhysicsSpeed,
    /// [`ArchChoice::GreyBox`] on the structure with the body's dynamics
    /// ([`EstimatorSpec::with_dynamics`]: Fz's accelerations through the sprung body's
    /// low-pass); the grey-box without it where an estimator has none.
    #[serde(rename = "greybox+lp")]
    GreyBoxDynamic,
    /// [`ArchChoice::Physics`] on the structure with the body's dynamics; the structure
    /// without it where an estimator has none.
    #[serde(rename = "physics+lp")]
    PhysicsDynamic,
    /// [`ArchChoice::GreyBox`] on the structure with the wheel loads
    /// ([`EstimatorSpec::with_loads`]: the yaw rate's rolling radii at the front Fz estimates);
    /// the grey-box without it where an estimator has none.
    #[serde(rename = "greybox+fz")]
    GreyBoxLoads,
    /// [`ArchChoice::Physics`] on the structure with the wheel loads; the structure without
    /// it where an estimator has none.
    #[serde(rename = "physics+fz")]
    PhysicsLoads,
    /// Every candidate (plain, cascade and, where there is a structure, grey-box and physics,
    /// with and without the speed input)
    /// trained from the same starts; the one that validates best is kept, on the validation
    /// blocks of the training manoeuvres and, where given, on held-in runs (never on a test;
    /// see [`crate::estimators::train`]).
    Auto,
}

/// One way to build an estimator: its network's architecture, whether a least-squares
/// physical structure carries the estimate (with the network on its residual), and whether
/// there is a network at all.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Candidate {
    /// The network's architecture (unused without a network).
    pub arch: Arch,
    /// Whether the physical structure carries the estimate.
    pub greybox: bool,
    /// Whether networks are trained (on the target, or on the structure's residual); `false`
    /// only with `greybox`: the structure alone.
    pub network: bool,
    /// Which inputs beyond the paper's the estimator reads, if any: the speed
    /// ([`EstimatorSpec::with_speed`]), the low-passed accelerations
    /// ([`EstimatorSpec::with_dynamics`]) or the front loads ([`EstimatorSpec::with_loads`]);
    /// only with `greybox`.
    pub extension: Option<Extension>,
}

/// Which inputs beyond the paper's an estimator reads (at most one kind per estimator spec).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Extension {
    /// The speed `vx` ([`EstimatorSpec::with_speed`]).
    Speed,
    /// The low-passed accelerations ([`EstimatorSpec::with_dynamics`]).
    Dynamics,
    /// The speed and the front wheels' Fz estimates ([`EstimatorSpec::with_loads`]).
    Loads,
}

impl Candidate {
    /// The plain MLP (the paper's).
    pub const MLP: Self = Self {
        arch: Arch::Mlp,
        greybox: false,
        network: true,
        extension: None,
    };
    /// A cascade network.
    pub const CASCADE: Self = Self {
        arch: Arch::Cascade,
        greybox: false,
        network: true,
        extension: None,
    };
    /// A physical structure with a plain network on the residual.
    pub const GREYBOX: Self = Self {
        arch: Arch::Mlp,
        greybox: true,
        network: true,
        extension: None,
    };
    /// The physical structure alone.
    pub const PHYSICS: Self = Self {
        arch: Arch::Mlp,
        greybox: true,
        network: false,
        extension: None,
    };
    /// The grey-box candidate on the structure with the speed input
    /// ([`EstimatorSpec::with_speed`]).
    pub const GREYBOX_SPEED: Self = Self {
        extension: Some(Extension::Speed),
        ..Self::GREYBOX
    };
    /// The structure with the speed input alone.
    pub const PHYSICS_SPEED: Self = Self {
        extension: Some(Extension::Speed),
        ..Self::PHYSICS
    };
    /// The grey-box candidate on the structure with the body's dynamics
    /// ([`EstimatorSpec::with_dynamics`]).
    pub const GREYBOX_DYNAMIC: Self = Self {
        extension: Some(Extension::Dynamics),
        ..Self::GREYBOX
    };
    /// The structure with the body's dynamics alone.
    pub const PHYSICS_DYNAMIC: Self = Self {
        extension: Some(Extension::Dynamics),
        ..Self::PHYSICS
    };
    /// The grey-box candidate on the structure with the wheel loads
    /// ([`EstimatorSpec::with_loads`]).
    pub const GREYBOX_LOADS: Self = Self {
        extension: Some(Extension::Loads),
        ..Self::GREYBOX
    };
    /// The structure with the wheel loads alone.
    pub const PHYSICS_LOADS: Self = Self {
        extension: Some(Extension::Loads),
        ..Self::PHYSICS
    };

    /// "mlp", "cascade", "greybox", "physics", "greybox+vx", "physics+vx", "greybox+lp",
    /// "physics+lp", "greybox+fz" or "physics+fz".
    pub fn name(self) -> &'static str {
        match (self.greybox, self.network, self.extension, self.arch) {
            (true, false, Some(Extension::Speed), _) => "physics+vx",
            (true, true, Some(Extension::Speed), _) => "greybox+vx",
            (true, false, Some(Extension::Dynamics), _) => "physics+lp",
            (true, true, Some(Extension::Dynamics), _) => "greybox+lp",
            (true, false, Some(Extension::Loads), _) => "physics+fz",
            (true, true, Some(Extension::Loads), _) => "greybox+fz",
            (true, false, None, _) => "physics",
            (true, true, None, _) => "greybox",
            (false, _, _, Arch::Mlp) => "mlp",
            (false, _, _, Arch::Cascade) => "cascade",
        }
    }
}

impl ArchChoice {
    /// The candidates trained for this choice.
    pub fn candidates(self) -> &'static [Candidate] {
        match self {
            ArchChoice::Mlp => &[Candidate::MLP],
            ArchChoice::Cascade => &[Candidate::CASCADE],
            ArchChoice::GreyBox => &[Candidate::GREYBOX],
            ArchChoice::Physics => &[Candidate::PHYSICS],
            ArchChoice::GreyBoxSpeed => &[Candidate::GREYBOX_SPEED],
            ArchChoice::PhysicsSpeed => &[Candidate::PHYSICS_SPEED],
            ArchChoice::GreyBoxDynamic => &[Candidate::GREYBOX_DYNAMIC],
            ArchChoice::PhysicsDynamic => &[Candidate::PHYSICS_DYNAMIC],
            ArchChoice::GreyBoxLoads => &[Candidate::GREYBOX_LOADS],
            ArchChoice::PhysicsLoads => &[Candidate::PHYSICS_LOADS],
            ArchChoice::Auto => &[
                Candidate::MLP,
                Candidate::CASCADE,
                Candidate::GREYBOX,
                Candidate::PHYSICS,
                Candidate::GREYBOX_SPEED,
                Candidate::PHYSICS_SPEED,
                Candidate::GREYBOX_DYNAMIC,
                Candidate::PHYSICS_DYNAMIC,
                Candidate::GREYBOX_LOADS,
                Candidate::PHYSICS_LOADS,
            ],
        }
    }

    /// The candidates trained for this choice on `spec`: [`Self::candidates`], with the
    /// grey-box and the physics candidate replaced by the plain network where `spec` has no
    /// physical structure
    /// ([`crate::estimators::greybox::LinearPhysics::structure`]: slip), the speed candidates
    /// replaced by the same without the speed where it has no speed input to add
    /// ([`EstimatorSpec::with_speed`]), the dynamic ones by the same without the dynamics
    /// where it has none ([`EstimatorSpec::with_dynamics`]), and repeats dropped. `spec` may
    /// be the paper's or an extended one: both have the same candidates.
    pub fn candidates_for(self, spec: &EstimatorSpec) -> Vec<Candidate> {
        let base = spec.without_extension();
        let spec = &base;
        let structured = crate::estimators::greybox::LinearPhysics::structure(spec).is_some();
        let mut out: Vec<Candidate> = Vec::new();
        for &c in self.candidates() {
            let c = Candidate {
                extension: c.extension.filter(|&k| spec.takes(k)),
                ..c
            };
            let c = if c.greybox && !structured {
                Candidate::MLP
            } else {
                c
            };
            if !out.contains(&c) {
                out.push(c);
            }
        }
        out
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            ArchChoice::Mlp => "mlp",
            ArchChoice::Cascade => "cascade",
            ArchChoice::GreyBox => "greybox",
            ArchChoice::Physics => "physics",
            ArchChoice::GreyBoxSpeed => "greybox+vx",
            ArchChoice::PhysicsSpeed => "physics+vx",
            ArchChoice::GreyBoxDynamic => "greybox+lp",
            ArchChoice::PhysicsDynamic => "physics+lp",
            ArchChoice::GreyBoxLoads => "greybox+fz",
            ArchChoice::PhysicsLoads => "physics+fz",
            ArchChoice::Auto => "auto",
        }
    }

    fn parse(s: &str) -> Option<Self> {
        [
            ArchChoice::Mlp,
            ArchChoice::Cascade,
            ArchChoice::GreyBox,
            ArchChoice::Physics,
            ArchChoice::GreyBoxSpeed,
            ArchChoice::PhysicsSpeed,
            ArchChoice::GreyBoxDynamic,
            ArchChoice::PhysicsDynamic,
            ArchChoice::GreyBoxLoads,
            ArchChoice::PhysicsLoads,
            ArchChoice::Auto,
        ]
        .into_iter()
        .find(|c| c.name() == s)
    }
}

/// The architecture of every estimator: a default and per-estimator exceptions, written
/// `mlp`, `auto` or `mlp,fz=cascade,yaw_rate=auto` (an exception names an estimator, e.g.
/// `fz_rl`, or a family, `fz`, `fy`, `slip`; the most specific one applies).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ArchPlan {
    /// For estimators without an exception.
    pub default: ArchChoice,
    /// `(estimator or family, choice)`, in the order given.
    #[serde(default)]
    pub exceptions: Vec<(String, ArchChoice)>,
}

impl Default for ArchPlan {
    /// The paper's configuration: every estimator a plain MLP.
    fn default() -> Self {
        Self::all(ArchChoice::Mlp)
    }
}

impl ArchPlan {
    /// The same choice for every estimator.
    pub fn all(choice: ArchChoice) -> Self {
        Self {
            default: choice,
            exceptions: Vec::new(),
        }
    }

    /// Parses `mlp`, `cascade`, `greybox`, `physics`, `greybox+vx`, `physics+vx`,
    /// `greybox+lp`, `physics+lp`, `greybox+fz`, `physics+fz`, `auto` or a
    /// comma-separated list of those and `NAME=CHOICE`
    /// (at most one bare choice: the default, `mlp` when none is given); `names` are the
    /// estimator and family names an exception may use.
    pub fn parse(s: &str, names: &[String]) -> Result<Self, String> {
        let choices = "mlp, cascade, greybox, physics, greybox+vx, physics+vx, greybox+lp, \
                       physics+lp, greybox+fz, physics+fz or auto";
        let mut plan = Self::default();
        let mut bare = false;
        for part in s.split(',').map(str::trim) {
            match part.split_once('=') {
                None => {
                    if bare {
                        return Err(format!(
                            "`{s}` gives two defaults; give one bare choice ({choices}) and \
                             exceptions as NAME=CHOICE"
                        ));
                    }
                    plan.default = ArchChoice::parse(part).ok_or_else(|| {
                        format!("`{part}` is not an architecture; choose {choices}")
                    })?;
                    bare = true;
                }
                Some((name, choice)) => {
                    let (name, choice) = (name.trim(), choice.trim());
                    if !names.iter().any(|n| n == name) {
                        return Err(format!(
                            "`{name}` in `{part}` is not an estimator or family; use one of: {}",
                            names.join(", ")
                        ));
                    }
                    let c = ArchChoice::parse(choice).ok_or_else(|| {
                        format!("`{choice}` in `{part}` is not an architecture; choose {choices}")
                    })?;
                    if plan.exceptions.iter().any(|(n, _)| n == name) {
                        return Err(format!("`{name}` is given twice in `{s}`"));
                    }
                    plan.exceptions.push((name.to_string(), c));
                }
            }
        }
        Ok(plan)
    }

    /// Whether `spec` is left more than one candidate to choose between.
    pub fn leaves_choice(&self, spec: &EstimatorSpec) -> bool {
        self.choice(spec).candidates_for(spec).len() > 1
    }

    /// The choice for `spec`: its own exception, else its family's, else the default.
    pub fn choice(&self, spec: &EstimatorSpec) -> ArchChoice {
        let find = |n: &str| {
            self.exceptions
                .iter()
                .find(|(e, _)| e == n)
                .map(|(_, c)| *c)
        };
        find(&spec.name)
            .or_else(|| find(spec.variable.name()))
            .unwrap_or(self.default)
    }

    /// As written on the command line.
    pub fn describe(&self) -> String {
        let mut out = vec![self.default.name().to_string()];
        out.extend(
            self.exceptions
                .iter()
                .map(|(n, c)| format!("{n}={}", c.name())),
        );
        out.join(",")
    }
}

/// The channel [`EstimatorSpec::with_speed`] adds.
const SPEED_INPUT: &str = "vx";

impl EstimatorSpec {
    /// The estimator with the further input its physical structure needs beyond the paper's
    /// inputs, `None` where there is none (every estimator but the yaw rate) or it is already
    /// there. The yaw rate from the front wheel speeds is `psi' = (r_fr omega_fr - r_fl omega_fl)
    /// / (b cos delta)`, and each effective rolling radius shrinks with its wheel's load: `r_w =
    /// r_0 - Fz_w / c_z`. The lateral load transfer `Fz_fr - Fz_fl` is proportional to `ay`, so
    /// the left-right difference of `r_w omega_w` is `r_0 (omega_fr - omega_fl)` plus a term in
    /// `ay` times the wheels' mean speed: the relative correction grows with `vx^2` in a steady
    /// turn, and the paper's inputs (two wheel-speed differences and `ay`) cannot tell one
    /// speed from another. With `vx` (from the wheel speeds, as the slip networks read it) the
    /// structure has the term `ay vx` (see [`crate::estimators::greybox`]).
    pub fn with_speed(&self) -> Option<EstimatorSpec> {
        if self.variable != Variable::YawRate || self.has_speed() {
            return None;
        }
        let mut s = self.clone();
        s.inputs.push(Feature::channel(SPEED_INPUT));
        Some(s)
    }

    /// Whether this is an estimator with the speed input of [`Self::with_speed`].
    pub fn has_speed(&self) -> bool {
        self.variable == Variable::YawRate
            && self.inputs.len() == 4
            && self.inputs.last() == Some(&Feature::channel(SPEED_INPUT))
    }

    /// Whether the estimator has the extended form `k`: [`Self::with_speed`],
    /// [`Self::with_dynamics`] ([`Self::takes_dynamics`]) or [`Self::with_loads`].
    pub fn takes(&self, k: Extension) -> bool {
        match k {
            Extension::Speed => self.with_speed().is_some(),
            Extension::Dynamics => self.takes_dynamics(),
            Extension::Loads => self.with_loads().is_some(),
        }
    }

    /// Whether the estimator has a dynamic form ([`Self::with_dynamics`]): a vertical force
    /// from `ax` and `ay`.
    pub fn takes_dynamics(&self) -> bool {
        self.variable == Variable::Fz
            && self.inputs == [Feature::channel("ax"), Feature::channel("ay")]
    }

    /// The vertical-force estimator with its accelerations' low-passed copies as two more
    /// inputs (`ax` through `(wn, zeta) = ax_filter`, `ay` through `ay_filter`), `None` where
    /// it has no dynamic form ([`Self::takes_dynamics`]). A wheel's load follows the
    /// accelerations along two paths (Milliken and Milliken, "Race Car Vehicle Dynamics",
    /// 1995, §18.4): at once through the roll and pitch centres and the unsprung masses, and
    /// through the springs as the sprung body rolls and pitches, a second-order lag of the
    /// acceleration. A static map of `(ax, ay)` has the sum of the two at rest, and misses the
    /// second in every transient (gear shifts, the pitch as the car brakes to a stop, the
    /// slalom's roll); the structure of [`crate::estimators::greybox`] then holds both.
    pub fn with_dynamics(&self, ax_filter: (f64, f64), ay_filter: (f64, f64)) -> Option<Self> {
        if !self.takes_dynamics() {
            return None;
        }
        let mut s = self.clone();
        s.inputs
            .push(Feature::low_pass("ax", ax_filter.0, ax_filter.1));
        s.inputs
            .push(Feature::low_pass("ay", ay_filter.0, ay_filter.1));
        Some(s)
    }

    /// Whether this is an estimator with the low-passed inputs of [`Self::with_dynamics`].
    pub fn has_dynamics(&self) -> bool {
        self.variable == Variable::Fz
            && self.inputs.len() == 4
            && self.inputs[..2] == [Feature::channel("ax"), Feature::channel("ay")]
            && self.inputs[2..].iter().all(Feature::is_dynamic)
    }

    /// The yaw-rate estimator with the speed and the front wheels' vertical forces as three
    /// more inputs (`vx`, then `fz_fl` and `fz_fr` from their estimators at run time,
    /// [`Feature::Estimated`]), `None` for every other estimator or where they are there. The
    /// rolling radius of each front wheel shrinks with its load, so the wheel-speed yaw rate
    /// is `r_0 (omega_fr - omega_fl) / b` plus terms in `vx Fz_fl` and `vx Fz_fr`
    /// ([`Self::with_speed`] has them through `ay`, which leads the load transfer by the body's
    /// roll; the Fz estimators with the body's dynamics follow the load itself). In training
    /// the loads are the Fz structures' estimates on the training logs
    /// ([`crate::estimators::train`]), so that the fit and the choice see what the estimator
    /// reads at run time.
    pub fn with_loads(&self) -> Option<EstimatorSpec> {
        let base = [
            Feature::difference("omega_fl", "omega_fr"),
            Feature::difference("omega_fl", "omega_rl"),
            Feature::channel("ay"),
        ];
        if self.variable != Variable::YawRate || self.inputs != base {
            return None;
        }
        let mut s = self.clone();
        s.inputs.push(Feature::channel(SPEED_INPUT));
        s.inputs.push(Feature::estimated("fz_fl", "fz_fl"));
        s.inputs.push(Feature::estimated("fz_fr", "fz_fr"));
        Some(s)
    }

    /// Whether this is an estimator with the inputs of [`Self::with_loads`].
    pub fn has_loads(&self) -> bool {
        self.variable == Variable::YawRate
            && self.inputs.len() == 6
            && self.inputs[3] == Feature::channel(SPEED_INPUT)
            && self.inputs[4] == Feature::estimated("fz_fl", "fz_fl")
            && self.inputs[5] == Feature::estimated("fz_fr", "fz_fr")
    }

    /// Which inputs beyond the paper's the estimator reads ([`Self::with_speed`],
    /// [`Self::with_dynamics`], [`Self::with_loads`]).
    pub fn extension(&self) -> Option<Extension> {
        if self.has_speed() {
            Some(Extension::Speed)
        } else if self.has_dynamics() {
            Some(Extension::Dynamics)
        } else if self.has_loads() {
            Some(Extension::Loads)
        } else {
            None
        }
    }

    /// Whether the estimator reads inputs beyond the paper's.
    pub fn is_extended(&self) -> bool {
        self.extension().is_some()
    }

    /// The estimator without the inputs of [`Self::with_speed`], [`Self::with_dynamics`] or
    /// [`Self::with_loads`] (itself where it has none).
    pub fn without_extension(&self) -> EstimatorSpec {
        let mut s = self.clone();
        match s.extension() {
            Some(Extension::Speed) => {
                s.inputs.pop();
            }
            Some(Extension::Dynamics) => s.inputs.truncate(2),
            Some(Extension::Loads) => s.inputs.truncate(3),
            None => {}
        }
        s
    }

    /// What the estimator learns from a log: its name, inputs, target and sample filter.
    pub fn recipe(&self) -> Recipe<'_> {
        Recipe {
            name: &self.name,
            inputs: &self.inputs,
            target: &self.target,
            filter: self.filter,
        }
    }

    /// Index of the wheel in [`WHEELS`], for per-wheel estimators.
    pub fn wheel_index(&self) -> Option<usize> {
        let w = self.wheel.as_deref()?;
        WHEELS.iter().position(|s| *s == w)
    }

    /// Every log channel the estimator reads to train (inputs, target, filter), without
    /// repeats.
    pub fn channels(&self) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        let mut add = |c: &str| {
            if !out.iter().any(|o| o == c) {
                out.push(c.to_string());
            }
        };
        for f in &self.inputs {
            for c in f.channels() {
                add(c);
            }
        }
        add(&self.target);
        if let Some(c) = self.filter.channel() {
            add(c);
        }
        out
    }
}

/// The knobs of the catalogue that the paper leaves open.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CatalogueConfig {
    /// Smallest steering-wheel angle at which the lateral-force networks are trained and judged
    /// \[rad\]. The paper states "a given minimum" without a value.
    pub fy_min_steering: f64,
    /// Smallest speed at which slip and sideslip are trained and judged [m/s].
    pub min_speed: f64,
    /// Hidden units of the sideslip network.
    pub beta_hidden: usize,
}

impl CatalogueConfig {
    /// 2 degrees at the steering wheel: well above the straight-ahead corrections of a driver
    /// (and, at a steering ratio near 16, about 0.13 degrees at the road wheels, where the
    /// toe-in's remnant force of the paper's §2.2 still dominates the tire force).
    pub const DEFAULT_FY_MIN_STEERING: f64 = 2.0 * std::f64::consts::PI / 180.0;
    /// 2 m/s (7.2 km/h), below which ABS-style slip control also ignores slip.
    pub const DEFAULT_MIN_SPEED: f64 = 2.0;
    /// Default sideslip hidden size, from the scan
    /// `vestim --backend cpu scan --estimator beta --hidden 1..60 --restarts 5 --epochs 1000`
    /// (seed 1) by its rule, the smallest size whose median validation RMSE is within 5 % of
    /// the best median: H = 8 (0.23 mrad). The validation error falls steeply up to H = 3 and is
    /// flat, within the spread of the restarts (0.2-0.7 mrad), from there to 60.
    pub const DEFAULT_BETA_HIDDEN: usize = 8;
}

impl Default for CatalogueConfig {
    fn default() -> Self {
        CatalogueConfig {
            fy_min_steering: Self::DEFAULT_FY_MIN_STEERING,
            min_speed: Self::DEFAULT_MIN_SPEED,
            beta_hidden: Self::DEFAULT_BETA_HIDDEN,
        }
    }
}

/// The tolerance band of each variable: the paper's where it gives one (slip +-6 %, yaw rate
/// +-5 %), +-10 % otherwise (the paper's Fz maximum error), as a share of the target's peak
/// magnitude over the manoeuvre (`floor_fraction = 1` in [`Tolerance::Relative`]): a full-scale
/// band, which is how a tolerance is read off the paper's figures, and the same normalisation
/// as the maximum error (`max|e - y| / max|y|`), so "100 % within +-6 %" means "maximum error
/// at most 6 %". A band relative to each sample's own value would be undefined where slip,
/// yaw rate, Fy and sideslip cross zero.
pub fn tolerance_of(variable: Variable) -> Tolerance {
    let fraction = match variable {
        Variable::Slip => 0.06,
        Variable::YawRate => 0.05,
        Variable::Fz | Variable::Fy | Variable::Beta => 0.10,
    };
    Tolerance::Relative {
        fraction,
        floor_fraction: 1.0,
    }
}

/// The full catalogue: 4 Fz, 4 Fy, 4 slip, yaw rate, sideslip (14 networks), in that order.
pub fn catalogue(cfg: &CatalogueConfig) -> Vec<EstimatorSpec> {
    let mut out = Vec::with_capacity(14);
    for variable in [Variable::Fz, Variable::Fy, Variable::Slip] {
        for w in WHEELS {
            out.push(wheel_spec(variable, w, cfg));
        }
    }
    out.push(EstimatorSpec {
        name: "yaw_rate".into(),
        variable: Variable::YawRate,
        wheel: None,
        inputs: vec![
            Feature::difference("omega_fl", "omega_fr"),
            Feature::difference("omega_fl", "omega_rl"),
            Feature::channel("ay"),
        ],
        target: "yaw_rate".into(),
        hidden: 37,
        filter: SampleFilter::All,
        tolerance: tolerance_of(Variable::YawRate),
        arch: Arch::Mlp,
    });
    out.push(EstimatorSpec {
        name: "beta".into(),
        variable: Variable::Beta,
        wheel: None,
        inputs: vec![
            Feature::channel("ay"),
            Feature::ratio("yaw_rate", "vx", cfg.min_speed),
            Feature::channel("delta_sw"),
        ],
        target: "beta".into(),
        hidden: cfg.beta_hidden,
        filter: SampleFilter::Moving {
            min_speed: cfg.min_speed,
        },
        tolerance: tolerance_of(Variable::Beta),
        arch: Arch::Mlp,
    });
    out
}

fn wheel_spec(variable: Variable, w: &str, cfg: &CatalogueConfig) -> EstimatorSpec {
    let name = format!("{}_{w}", variable.name());
    let (inputs, filter) = match variable {
        Variable::Fz => (
            vec![Feature::channel("ax"), Feature::channel("ay")],
            SampleFilter::All,
        ),
        Variable::Fy => (
            vec![Feature::channel("ay"), Feature::channel("delta_sw")],
            SampleFilter::Turning {
                min_abs_rad: cfg.fy_min_steering,
            },
        ),
        _ => (
            vec![
                Feature::channel("vx"),
                Feature::channel(&format!("omega_{w}")),
                Feature::estimated(&format!("fz_{w}"), &format!("fz_{w}")),
            ],
            SampleFilter::Moving {
                min_speed: cfg.min_speed,
            },
        ),
    };
    EstimatorSpec {
        target: name.clone(),
        name,
        variable,
        wheel: Some(w.into()),
        inputs,
        hidden: variable.paper_hidden().unwrap_or(cfg.beta_hidden),
        filter,
        tolerance: tolerance_of(variable),
        arch: Arch::Mlp,
    }
}

/// The estimator named `name` in `specs`.
pub fn find<'a>(specs: &'a [EstimatorSpec], name: &str) -> Option<&'a EstimatorSpec> {
    specs.iter().find(|s| s.name == name)
}

impl<'a> From<&'a EstimatorSpec> for Recipe<'a> {
    fn from(spec: &'a EstimatorSpec) -> Self {
        spec.recipe()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_vertical_forces_get_the_low_passed_inputs() {
        let specs = catalogue(&CatalogueConfig::default());
        let fz = find(&specs, "fz_rl").unwrap();
        let dynamic = fz.with_dynamics((12.0, 0.3), (15.0, 0.2)).unwrap();
        assert!(dynamic.has_dynamics() && dynamic.is_extended() && !fz.has_dynamics());
        assert_eq!(dynamic.inputs[2], Feature::low_pass("ax", 12.0, 0.3));
        assert_eq!(dynamic.inputs[3], Feature::low_pass("ay", 15.0, 0.2));
        assert_eq!(dynamic.without_extension(), *fz);
        // Once is enough, and no other estimator has it.
        assert!(dynamic.with_dynamics((12.0, 0.3), (15.0, 0.2)).is_none());
        for s in specs.iter().filter(|s| !s.name.starts_with("fz_")) {
            assert!(!s.takes_dynamics() && s.with_dynamics((10.0, 0.5), (10.0, 0.5)).is_none());
        }
        // Both versions have the same candidates, and the dynamic structure has six terms.
        assert_eq!(
            ArchChoice::Auto.candidates_for(fz),
            ArchChoice::Auto.candidates_for(&dynamic)
        );
        let (terms, _) = crate::estimators::greybox::LinearPhysics::structure(&dynamic).unwrap();
        assert_eq!(terms.len(), 6);
    }

    #[test]
    fn only_the_yaw_rate_gets_the_speed_input_and_its_candidates() {
        let specs = catalogue(&CatalogueConfig::default());
        let yaw = find(&specs, "yaw_rate").unwrap();
        let fast = yaw.with_speed().unwrap();
        assert!(fast.has_speed() && !yaw.has_speed());
        assert_eq!(fast.inputs.last().unwrap().name(), "vx");
        assert_eq!(fast.without_extension(), *yaw);
        assert_eq!(yaw.without_extension(), *yaw);
        assert!(fast.with_speed().is_none());
        for s in specs.iter().filter(|s| s.name != "yaw_rate") {
            assert!(s.with_speed().is_none() && !s.has_speed(), "{}", s.name);
        }
        let names = |c: Vec<Candidate>| c.iter().map(|c| c.name()).collect::<Vec<_>>();
        // Auto: the same candidates for every version of the yaw rate.
        let loaded = yaw.with_loads().unwrap();
        assert!(loaded.has_loads() && !loaded.has_speed() && loaded.is_extended());
        assert_eq!(loaded.without_extension(), *yaw);
        assert!(loaded.with_loads().is_none() && fast.with_loads().is_none());
        assert_eq!(
            loaded.inputs[4].run_time_estimator(),
            Some("fz_fl"),
            "the front loads come from the Fz estimators at run time"
        );
        let (terms, _) = crate::estimators::greybox::LinearPhysics::structure(&loaded).unwrap();
        assert_eq!(terms, [vec![], vec![0], vec![1], vec![3, 4], vec![3, 5]]);
        for s in [yaw, &fast, &loaded] {
            assert_eq!(
                names(ArchChoice::Auto.candidates_for(s)),
                [
                    "mlp",
                    "cascade",
                    "greybox",
                    "physics",
                    "greybox+vx",
                    "physics+vx",
                    "greybox+fz",
                    "physics+fz"
                ]
            );
        }
        for s in specs.iter().filter(|s| s.name != "yaw_rate") {
            assert!(s.with_loads().is_none() && !s.has_loads(), "{}", s.name);
        }
        let fz = find(&specs, "fz_fl").unwrap();
        assert_eq!(
            names(ArchChoice::Auto.candidates_for(fz)),
            [
                "mlp",
                "cascade",
                "greybox",
                "physics",
                "greybox+lp",
                "physics+lp"
            ]
        );
        // The yaw rate has no dynamic form: asked for, the structure without it.
        assert_eq!(
            names(ArchChoice::PhysicsDynamic.candidates_for(yaw)),
            ["physics"]
        );
        // Asked for where there is no speed input: the structure without it.
        assert_eq!(
            names(ArchChoice::PhysicsSpeed.candidates_for(fz)),
            ["physics"]
        );
        let slip = find(&specs, "slip_fl").unwrap();
        assert_eq!(
            names(ArchChoice::GreyBoxSpeed.candidates_for(slip)),
            ["mlp"]
        );
        let all: Vec<String> = specs.iter().map(|s| s.name.clone()).collect();
        let plan = ArchPlan::parse("auto,fz_fl=physics+lp", &all).unwrap();
        assert_eq!(plan.choice(fz), ArchChoice::PhysicsDynamic);
        let plan = ArchPlan::parse("auto,yaw_rate=physics+vx", &all).unwrap();
        assert_eq!(plan.choice(yaw), ArchChoice::PhysicsSpeed);
        assert_eq!(plan.describe(), "auto,yaw_rate=physics+vx");
        assert!(!plan.leaves_choice(yaw) && plan.leaves_choice(fz));
        let e = ArchPlan::parse("yaw_rate=physics+speed", &all).unwrap_err();
        assert!(e.contains("greybox+vx, physics+vx"), "{e}");
    }

    #[test]
    fn the_catalogue_has_the_papers_networks() {
        let specs = catalogue(&CatalogueConfig::default());
        assert_eq!(specs.len(), 14);
        let mut names: Vec<&str> = specs.iter().map(|s| s.name.as_str()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), 14, "names are unique");
        for s in &specs {
            if let Some(h) = s.variable.paper_hidden() {
                assert_eq!(s.hidden, h, "{}", s.name);
            }
            assert_eq!(s.variable.per_wheel(), s.wheel.is_some());
            assert_eq!(s.wheel_index().is_some(), s.wheel.is_some());
        }
        let fz = find(&specs, "fz_rl").unwrap();
        assert_eq!(fz.inputs.len(), 2);
        let fy = find(&specs, "fy_fr").unwrap();
        assert!(matches!(fy.filter, SampleFilter::Turning { .. }));
        let yaw = find(&specs, "yaw_rate").unwrap();
        assert_eq!(yaw.inputs[0].name(), "omega_fl-omega_fr");
        assert_eq!(yaw.inputs[1].name(), "omega_fl-omega_rl");
    }

    #[test]
    fn slip_networks_read_their_wheels_estimated_vertical_force() {
        let specs = catalogue(&CatalogueConfig::default());
        for w in WHEELS {
            let slip = find(&specs, &format!("slip_{w}")).unwrap();
            let fz = slip.inputs[2].run_time_estimator().unwrap();
            assert_eq!(fz, format!("fz_{w}"));
            assert!(find(&specs, fz).is_some());
            assert_eq!(slip.inputs[1].name(), format!("omega_{w}"));
        }
    }

    #[test]
    fn the_wheel_order_is_the_baselines_and_the_logs() {
        for (w, s) in crate::log::channels::Wheel::ALL.iter().zip(WHEELS) {
            assert_eq!(w.suffix(), s);
        }
    }

    #[test]
    fn filters_keep_what_they_say() {
        let t = SampleFilter::Turning { min_abs_rad: 0.1 };
        assert!(t.keeps(-0.2) && t.keeps(0.1) && !t.keeps(0.05));
        let m = SampleFilter::Moving { min_speed: 2.0 };
        assert!(m.keeps(-3.0) && !m.keeps(1.0));
        assert!(SampleFilter::All.keeps(f64::NAN));
    }

    #[test]
    fn channels_list_inputs_target_and_filter_once() {
        let specs = catalogue(&CatalogueConfig::default());
        let slip = find(&specs, "slip_fl").unwrap();
        assert_eq!(slip.channels(), vec!["vx", "omega_fl", "fz_fl", "slip_fl"]);
        let yaw = find(&specs, "yaw_rate").unwrap();
        assert_eq!(
            yaw.channels(),
            vec!["omega_fl", "omega_fr", "omega_rl", "ay", "yaw_rate"]
        );
    }
}
