//! What an export computes, once, for every format: the raw inputs (with units), the features
//! computed from them, the networks in the order they run (each with its normalisation, its
//! clamping and its ensemble), and the outputs in `vestim estimate`'s order. A plan with
//! low-pass features also carries a state between samples ([`Plan::state_size`], stepped by
//! [`Plan::step`]), which every export lays out the same way.
//!
//! The C, ONNX and FMU writers only translate a [`Plan`]; none of them looks at a model file.
//! [`Plan::evaluate`] runs a plan in Rust (sample by sample, `std`'s `tanh`), so the plan itself
//! is checked against [`IntegratedModel::estimate`] and [`Model::predict`] without any runtime.
//!
//! Pure: no I/O.

use crate::data::features::Feature;
use crate::data::SampleFilter;
use crate::estimators::greybox::LinearPhysics;
use crate::estimators::integrated::IntegratedModel;
use crate::log::channels;
use crate::nn::{Layout, Model, Normalization};

/// A plan that cannot be made from a model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// Two uses of one channel disagree on its unit.
    #[error("channel {channel} is read in [{a}] by one network and in [{b}] by another; retrain so that they agree")]
    UnitConflict {
        /// The channel.
        channel: String,
        /// One unit.
        a: String,
        /// The other.
        b: String,
    },
    /// A name is both an input and an output.
    #[error("{0} is both an input and an output of the model; exports need distinct names")]
    NameClash(String),
    /// The export name is not a C identifier.
    #[error("export name {0:?} is not usable: it must be a C identifier (letters, digits and _, not starting with a digit), e.g. vestim")]
    BadName(String),
}

/// A named signal: an input or output of the export.
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    /// vestim's name (a log channel, `fz_fl_est`, `turning`): ONNX and FMU names.
    pub name: String,
    /// The name as a C identifier (struct field).
    pub ident: String,
    /// Unit (`""` when the model does not say).
    pub unit: String,
    /// One line for people.
    pub description: String,
}

/// A network input computed from the raw inputs (indices into [`Plan::inputs`]).
#[derive(Debug, Clone, PartialEq)]
pub enum FeatureExpr {
    /// A raw input as it is.
    Input(usize),
    /// `a - b`.
    Difference(usize, usize),
    /// `a / max(|b|, floor)`.
    Ratio {
        /// Numerator.
        numerator: usize,
        /// Denominator.
        denominator: usize,
        /// Smallest magnitude of the denominator.
        floor: f64,
    },
    /// Input `input` through the low-pass [`crate::data::features::LowPass`], stepped on the
    /// time input `time`; its state is the plan's state ([`Plan::state_size`]).
    LowPass {
        /// The input filtered.
        input: usize,
        /// The time input \[s\].
        time: usize,
        /// The filter.
        filter: crate::data::features::LowPass,
    },
}

/// Where one network input comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// A feature ([`Plan::features`] index).
    Feature(usize),
    /// An earlier estimator's output ([`Plan::estimators`] index): the integrated wiring.
    Estimator(usize),
}

/// One network of an ensemble.
#[derive(Debug, Clone, PartialEq)]
pub struct Net {
    /// Its shape.
    pub layout: Layout,
    /// Parameters in [`Layout`] order.
    pub params: Vec<f64>,
    /// Its normalisation, if it works on normalised values.
    pub norm: Option<Normalization>,
}

impl Net {
    /// The normalised input `u = (x - lo) * gain + offset` of input `i`: `(lo, hi, gain,
    /// offset)`, the same operations as [`crate::nn::MinMax::apply`] (a constant column has
    /// gain 1 and offset 0, so `u = x - lo`).
    pub fn input_map(&self, i: usize) -> Option<[f64; 4]> {
        let r = self.norm.as_ref()?.inputs[i];
        let (gain, offset) = if r.is_constant() {
            (1.0, 0.0)
        } else {
            (r.gain(), -1.0)
        };
        Some([r.min, r.max, gain, offset])
    }

    /// The output map `y = (v + offset) / gain + lo`: `(lo, gain, offset)`, the operations of
    /// [`crate::nn::MinMax::reverse`].
    pub fn output_map(&self) -> Option<[f64; 3]> {
        let r = self.norm.as_ref()?.output;
        Some(if r.is_constant() {
            [r.min, 1.0, 0.0]
        } else {
            [r.min, r.gain(), 1.0]
        })
    }
}

/// One estimator: the mean of its networks.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimator {
    /// Its name (`fz_fl`).
    pub name: String,
    /// Its inputs, in network input order.
    pub sources: Vec<Source>,
    /// The names of its inputs (feature names, for comments).
    pub source_names: Vec<String>,
    /// The ensemble (one or more networks).
    pub nets: Vec<Net>,
    /// Whether each network's inputs are clamped to its normalisation range first (as
    /// [`crate::estimators::integrated::TrainedEstimator::predict`] does; `vestim predict`
    /// does not).
    pub clamp: bool,
    /// A grey-box estimator's physical structure on the raw, unclamped inputs, added to the
    /// networks' mean ([`crate::estimators::greybox`]).
    pub physics: Option<LinearPhysics>,
}

/// What one output is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OutputKind {
    /// An estimator's output ([`Plan::estimators`] index).
    Estimator(usize),
    /// `1` where `|input| >= threshold`, else `0` (the validity flags of `vestim estimate`).
    Flag {
        /// The raw input ([`Plan::inputs`] index).
        input: usize,
        /// The threshold.
        threshold: f64,
    },
}

/// One output.
#[derive(Debug, Clone, PartialEq)]
pub struct Output {
    /// Name, unit, description.
    pub signal: Signal,
    /// What it is.
    pub kind: OutputKind,
}

/// Which kind of model a plan was made from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelKind {
    /// The integrated estimator (`vestim train-estimators`), as `vestim estimate` runs it.
    Integrated,
    /// One network (`vestim train`), as `vestim predict` runs it.
    Network,
}

/// Everything an export computes.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The export's name: a C identifier, prefix of every C symbol, FMU model identifier.
    pub name: String,
    /// One paragraph saying what it is.
    pub description: String,
    /// Where it came from.
    pub kind: ModelKind,
    /// The raw inputs, one per channel read.
    pub inputs: Vec<Signal>,
    /// Features, each computed once.
    pub features: Vec<FeatureExpr>,
    /// Estimators in run order (an estimator reads only earlier ones).
    pub estimators: Vec<Estimator>,
    /// The outputs, in `vestim estimate`'s (or `vestim predict`'s) column order without `t`.
    pub outputs: Vec<Output>,
}

const C_KEYWORDS: [&str; 37] = [
    "auto",
    "break",
    "case",
    "char",
    "const",
    "continue",
    "default",
    "do",
    "double",
    "else",
    "enum",
    "extern",
    "float",
    "for",
    "goto",
    "if",
    "inline",
    "int",
    "long",
    "register",
    "restrict",
    "return",
    "short",
    "signed",
    "sizeof",
    "static",
    "struct",
    "switch",
    "typedef",
    "union",
    "unsigned",
    "void",
    "volatile",
    "while",
    "_Bool",
    "_Complex",
    "_Imaginary",
];

/// Whether `s` is a C identifier that is not a keyword.
pub fn is_c_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !C_KEYWORDS.contains(&s)
}

/// `name` as a C identifier: other characters become `_`, a leading digit gets `x_`, a
/// keyword gets a trailing `_`, and a clash with `taken` gets `_2`, `_3`, ...
fn c_ident(name: &str, taken: &[String]) -> String {
    let mut s: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if s.is_empty() || s.starts_with(|c: char| c.is_ascii_digit()) {
        s.insert_str(0, "x_");
    }
    if C_KEYWORDS.contains(&s.as_str()) {
        s.push('_');
    }
    let base = s.clone();
    let mut k = 2;
    while taken.contains(&s) {
        s = format!("{base}_{k}");
        k += 1;
    }
    s
}

/// `(u1)/(u2)` split into its two units (the unit [`Feature::unit`] gives a ratio).
fn split_ratio_unit(unit: &str) -> Option<(String, String)> {
    let inner = unit.strip_prefix('(')?.strip_suffix(')')?;
    let (a, b) = inner.split_once(")/(")?;
    Some((a.to_string(), b.to_string()))
}

struct Builder {
    inputs: Vec<Signal>,
    features: Vec<FeatureExpr>,
}

impl Builder {
    fn input(&mut self, channel: &str, unit: Option<&str>) -> Result<usize, PlanError> {
        let known = channels::describe(channel);
        let unit = unit.filter(|u| !u.is_empty());
        if let Some(k) = self.inputs.iter().position(|s| s.name == channel) {
            let s = &mut self.inputs[k];
            match unit {
                Some(u) if s.unit.is_empty() => s.unit = u.to_string(),
                Some(u) if s.unit != u => {
                    return Err(PlanError::UnitConflict {
                        channel: channel.into(),
                        a: s.unit.clone(),
                        b: u.into(),
                    })
                }
                _ => {}
            }
            return Ok(k);
        }
        let taken: Vec<String> = self.inputs.iter().map(|s| s.ident.clone()).collect();
        self.inputs.push(Signal {
            name: channel.into(),
            ident: c_ident(channel, &taken),
            unit: unit
                .map(str::to_string)
                .or_else(|| known.as_ref().map(|c| c.unit.clone()))
                .unwrap_or_default(),
            description: known
                .map(|c| c.description)
                .unwrap_or_else(|| format!("input {channel}")),
        });
        Ok(self.inputs.len() - 1)
    }

    fn feature(&mut self, f: FeatureExpr) -> usize {
        if let Some(k) = self.features.iter().position(|g| *g == f) {
            return k;
        }
        self.features.push(f);
        self.features.len() - 1
    }
}

fn nets_of(models: &[Model]) -> Vec<Net> {
    models
        .iter()
        .map(|m| Net {
            layout: m.network.layout(),
            params: m.network.params().to_vec(),
            norm: m.normalization.clone(),
        })
        .collect()
}

fn output_ident(name: &str, outputs: &[Output]) -> String {
    let taken: Vec<String> = outputs.iter().map(|o| o.signal.ident.clone()).collect();
    c_ident(name, &taken)
}

impl Plan {
    /// The plan of an integrated estimator, computing what [`IntegratedModel::estimate`]
    /// computes (without the `t` column).
    pub fn from_integrated(model: &IntegratedModel, name: &str) -> Result<Plan, PlanError> {
        if !is_c_identifier(name) {
            return Err(PlanError::BadName(name.into()));
        }
        let mut b = Builder {
            inputs: Vec::new(),
            features: Vec::new(),
        };
        let all = model.estimators();
        // Run order: unchained networks first, then those reading their outputs, as
        // `IntegratedModel::run` does.
        let order: Vec<usize> = [false, true]
            .iter()
            .flat_map(|&chained| (0..all.len()).filter(move |&k| all[k].is_chained() == chained))
            .collect();
        // Raw inputs in the order the shared inputs first appear (the left column of Fig. 8).
        let mut estimators: Vec<Estimator> = Vec::new();
        let mut plan_index = vec![usize::MAX; all.len()];
        for &k in &order {
            let e = &all[k];
            let mut sources = Vec::new();
            for (i, f) in e.spec.inputs.iter().enumerate() {
                let unit = e.input_channels()[i].unit.as_str();
                let src = match f {
                    Feature::Channel { name } => {
                        let a = b.input(name, Some(unit))?;
                        Source::Feature(b.feature(FeatureExpr::Input(a)))
                    }
                    Feature::Difference {
                        minuend,
                        subtrahend,
                    } => {
                        let a = b.input(minuend, Some(unit))?;
                        let c = b.input(subtrahend, Some(unit))?;
                        Source::Feature(b.feature(FeatureExpr::Difference(a, c)))
                    }
                    Feature::Ratio {
                        numerator,
                        denominator,
                        floor,
                    } => {
                        let (ua, ub) = split_ratio_unit(unit).unzip();
                        let a = b.input(numerator, ua.as_deref())?;
                        let c = b.input(denominator, ub.as_deref())?;
                        Source::Feature(b.feature(FeatureExpr::Ratio {
                            numerator: a,
                            denominator: c,
                            floor: *floor,
                        }))
                    }
                    Feature::LowPass {
                        channel,
                        natural_frequency,
                        damping,
                    } => {
                        let a = b.input(channel, Some(unit))?;
                        let time = b.input("t", Some("s"))?;
                        Source::Feature(b.feature(FeatureExpr::LowPass {
                            input: a,
                            time,
                            filter: crate::data::features::LowPass::new(
                                *natural_frequency,
                                *damping,
                            ),
                        }))
                    }
                    Feature::Estimated { estimator, .. } => {
                        let d = all
                            .iter()
                            .position(|o| o.spec.name == *estimator)
                            .expect("validated on load: the estimator exists");
                        Source::Estimator(plan_index[d])
                    }
                };
                sources.push(src);
            }
            plan_index[k] = estimators.len();
            estimators.push(Estimator {
                name: e.spec.name.clone(),
                sources,
                source_names: e.spec.inputs.iter().map(Feature::name).collect(),
                nets: nets_of(&e.networks),
                clamp: true,
                physics: e.physics.clone(),
            });
        }
        let mut outputs: Vec<Output> = Vec::new();
        for (k, e) in all.iter().enumerate() {
            let name = format!("{}_est", e.spec.target);
            outputs.push(Output {
                signal: Signal {
                    ident: output_ident(&name, &outputs),
                    name,
                    unit: e.unit().to_string(),
                    description: format!(
                        "{} estimated by {} from {}",
                        e.spec.target,
                        e.describe(),
                        e.spec
                            .inputs
                            .iter()
                            .map(Feature::name)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                },
                kind: OutputKind::Estimator(plan_index[k]),
            });
        }
        // The validity flags, as `IntegratedModel::estimate` adds them.
        let mut flags: Vec<&str> = Vec::new();
        for e in all {
            let name = match e.spec.filter {
                SampleFilter::All => continue,
                SampleFilter::Turning { .. } => "turning",
                SampleFilter::Moving { .. } => "moving",
            };
            if flags.contains(&name) {
                continue;
            }
            flags.push(name);
            let channel = e.spec.filter.channel().expect("filtered");
            let threshold = match e.spec.filter {
                SampleFilter::Turning { min_abs_rad } => min_abs_rad,
                SampleFilter::Moving { min_speed } => min_speed,
                SampleFilter::All => unreachable!(),
            };
            let input = b.input(channel, None)?;
            outputs.push(Output {
                signal: Signal {
                    ident: output_ident(name, &outputs),
                    name: name.into(),
                    unit: "-".into(),
                    description: format!("1 where {}, else 0", e.spec.filter.describe()),
                },
                kind: OutputKind::Flag { input, threshold },
            });
        }
        let plan = Plan {
            name: name.into(),
            description: format!(
                "The integrated estimator of vestim (Khaled et al., Fig. 8): {} estimators on {} \
                 measured inputs; each network's inputs are clamped to their training range, \
                 ensembles are averaged, and the estimated vertical forces feed the slip \
                 networks. Outputs equal `vestim estimate`'s.",
                all.len(),
                b.inputs.len()
            ),
            kind: ModelKind::Integrated,
            inputs: b.inputs,
            features: b.features,
            estimators,
            outputs,
        };
        plan.check_names()?;
        Ok(plan)
    }

    /// The plan of one network, computing what [`Model::predict`] (`vestim predict`)
    /// computes: normalisation, no clamping.
    pub fn from_network(model: &Model, name: &str) -> Result<Plan, PlanError> {
        if !is_c_identifier(name) {
            return Err(PlanError::BadName(name.into()));
        }
        let mut b = Builder {
            inputs: Vec::new(),
            features: Vec::new(),
        };
        let mut sources = Vec::new();
        for c in &model.inputs {
            let a = b.input(&c.name, Some(&c.unit))?;
            sources.push(Source::Feature(b.feature(FeatureExpr::Input(a))));
        }
        let out_name = format!("{}_est", model.output.name);
        let layout = model.network.layout();
        let plan = Plan {
            name: name.into(),
            description: format!(
                "A {}-{}-1 MLP of vestim estimating {} from {}; outputs equal `vestim predict`'s.",
                layout.inputs,
                layout.hidden,
                model.output.name,
                model
                    .inputs
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            kind: ModelKind::Network,
            inputs: b.inputs,
            features: b.features,
            estimators: vec![Estimator {
                name: model.output.name.clone(),
                sources,
                source_names: model.inputs.iter().map(|c| c.name.clone()).collect(),
                nets: nets_of(std::slice::from_ref(model)),
                clamp: false,
                physics: None,
            }],
            outputs: vec![Output {
                signal: Signal {
                    ident: c_ident(&out_name, &[]),
                    description: format!("{} estimated by the network", model.output.name),
                    name: out_name,
                    unit: model.output.unit.clone(),
                },
                kind: OutputKind::Estimator(0),
            }],
        };
        plan.check_names()?;
        Ok(plan)
    }

    fn check_names(&self) -> Result<(), PlanError> {
        for o in &self.outputs {
            if self.inputs.iter().any(|i| i.name == o.signal.name) {
                return Err(PlanError::NameClash(o.signal.name.clone()));
            }
        }
        Ok(())
    }

    /// The raw inputs each output depends on (indices into [`Plan::inputs`], sorted), for the
    /// FMU's model structure.
    pub fn dependencies(&self, output: usize) -> Vec<usize> {
        fn of_estimator(plan: &Plan, k: usize, out: &mut Vec<usize>) {
            for s in &plan.estimators[k].sources {
                match *s {
                    Source::Estimator(j) => of_estimator(plan, j, out),
                    Source::Feature(f) => match plan.features[f] {
                        FeatureExpr::Input(a) => out.push(a),
                        FeatureExpr::Difference(a, b)
                        | FeatureExpr::Ratio {
                            numerator: a,
                            denominator: b,
                            ..
                        }
                        | FeatureExpr::LowPass {
                            input: a, time: b, ..
                        } => out.extend([a, b]),
                    },
                }
            }
        }
        let mut out = Vec::new();
        match self.outputs[output].kind {
            OutputKind::Estimator(k) => of_estimator(self, k, &mut out),
            OutputKind::Flag { input, .. } => out.push(input),
        }
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Number of network parameters (weights and biases of every network).
    pub fn parameter_count(&self) -> usize {
        self.estimators
            .iter()
            .flat_map(|e| &e.nets)
            .map(|n| n.params.len())
            .sum()
    }

    /// The low-pass features, in [`Plan::features`] order: each holds two values of the state.
    pub fn low_passes(&self) -> Vec<(usize, crate::data::features::LowPass)> {
        self.features
            .iter()
            .filter_map(|f| match *f {
                FeatureExpr::LowPass { input, filter, .. } => Some((input, filter)),
                _ => None,
            })
            .collect()
    }

    /// Whether an output depends on earlier samples (a low-pass feature): the exports then
    /// carry a state between samples.
    pub fn is_dynamic(&self) -> bool {
        !self.low_passes().is_empty()
    }

    /// Number of values of the state between samples, 0 for a static plan: the last sample's
    /// time, whether a sample was seen (0 or 1), then each low-pass's output and its rate
    /// ([`crate::data::features::LowPassState`]), in feature order. Every export lays its
    /// state out so (the C `state` array, the ONNX `state` input and output); all zeros is
    /// the state before the first sample.
    pub fn state_size(&self) -> usize {
        match self.low_passes().len() {
            0 => 0,
            n => 2 + 2 * n,
        }
    }

    /// Runs a static plan on one sample of raw inputs (in [`Plan::inputs`] order) in f64 with
    /// `std`'s `tanh`, the operations every export performs: the outputs in
    /// [`Plan::outputs`] order. A dynamic plan gets the outputs of a first sample (each
    /// low-pass at rest on its input); use [`Plan::step`] to run it over a log.
    pub fn evaluate(&self, x: &[f64]) -> Vec<f64> {
        let mut state = vec![0.0; self.state_size()];
        self.step(&mut state, x)
            .expect("a first sample steps from rest")
    }

    /// Runs the plan on one sample of raw inputs, advancing `state` (of
    /// [`Plan::state_size`] values, all zeros before the first sample). `Err` with the
    /// refused time step when the time does not increase or steps further than a low-pass
    /// takes ([`crate::data::features::LowPass::max_step`]); the state is then left as it was.
    /// A sample with a NaN or infinite input gets its outputs (not meaningful) and leaves the
    /// state as it was too, so that one bad sample does not poison every later one.
    pub fn step(&self, state: &mut [f64], x: &[f64]) -> Result<Vec<f64>, f64> {
        assert_eq!(state.len(), self.state_size(), "the plan's state size");
        let finite = x.iter().all(|v| v.is_finite());
        let mut next = state.to_vec();
        let started = state.get(1).is_some_and(|&s| s != 0.0);
        let mut lp = 0;
        let mut f: Vec<f64> = Vec::with_capacity(self.features.len());
        for g in &self.features {
            f.push(match *g {
                FeatureExpr::Input(a) => x[a],
                FeatureExpr::Difference(a, b) => x[a] - x[b],
                FeatureExpr::Ratio {
                    numerator,
                    denominator,
                    floor,
                } => x[numerator] / x[denominator].abs().max(floor),
                FeatureExpr::LowPass {
                    input,
                    time,
                    filter,
                } => {
                    let (y, v) = (2 + 2 * lp, 3 + 2 * lp);
                    lp += 1;
                    if started {
                        let dt = x[time] - state[0];
                        if finite && !filter.takes(dt) {
                            return Err(dt);
                        }
                        let mut s = crate::data::features::LowPassState {
                            y: state[y],
                            v: state[v],
                            t: Some(state[0]),
                        };
                        filter.advance(&mut s, x[input], dt);
                        next[y] = s.y;
                        next[v] = s.v;
                    } else {
                        next[y] = x[input];
                        next[v] = 0.0;
                    }
                    next[y]
                }
            });
        }
        if let (true, Some(time)) = (finite, self.time_input()) {
            next[0] = x[time];
            next[1] = 1.0;
            state.copy_from_slice(&next);
        }
        let mut e: Vec<f64> = Vec::with_capacity(self.estimators.len());
        for est in &self.estimators {
            let xs: Vec<f64> = est
                .sources
                .iter()
                .map(|s| match *s {
                    Source::Feature(k) => f[k],
                    Source::Estimator(k) => e[k],
                })
                .collect();
            let mut sum = 0.0;
            for net in &est.nets {
                sum += net_output(net, est.clamp, &xs);
            }
            let physics = est.physics.as_ref().map_or(0.0, |p| p.value(&xs));
            // The structure alone has no network: its mean is 0, not 0 / 0.
            let mean = if est.nets.is_empty() {
                0.0
            } else {
                sum / est.nets.len() as f64
            };
            e.push(mean + physics);
        }
        Ok(self
            .outputs
            .iter()
            .map(|o| match o.kind {
                OutputKind::Estimator(k) => e[k],
                OutputKind::Flag { input, threshold } => {
                    f64::from(u8::from(x[input].abs() >= threshold))
                }
            })
            .collect())
    }

    /// The time input the low-passes step on (`None` for a static plan).
    pub fn time_input(&self) -> Option<usize> {
        self.features.iter().find_map(|f| match *f {
            FeatureExpr::LowPass { time, .. } => Some(time),
            _ => None,
        })
    }
}

/// One network on one sample, as the exports compute it.
fn net_output(net: &Net, clamp: bool, x: &[f64]) -> f64 {
    let l = net.layout;
    let normalised = |clamp: bool| -> Vec<f64> {
        (0..l.inputs)
            .map(|i| match net.input_map(i) {
                Some([lo, hi, gain, offset]) => {
                    let v = if clamp { x[i].clamp(lo, hi) } else { x[i] };
                    (v - lo) * gain + offset
                }
                None => x[i],
            })
            .collect()
    };
    let u = normalised(clamp);
    let mut y = crate::nn::mlp::forward(&l, &net.params, &u);
    // A cascade's direct terms read the inputs unclamped (as `vestim estimate`).
    if clamp && l.skips() > 0 {
        let raw = normalised(false);
        let wl = &net.params[l.skip()..];
        y += (0..l.inputs).map(|i| wl[i] * (raw[i] - u[i])).sum::<f64>();
    }
    match net.output_map() {
        Some([lo, gain, offset]) => (y + offset) / gain + lo,
        None => y,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::dataset::LabelledLog;
    use crate::estimators::train::tests::small_model;

    /// A plan whose one output is `ax` through a low-pass.
    fn low_pass_plan() -> Plan {
        let signal = |n: &str| Signal {
            name: n.into(),
            ident: n.into(),
            unit: String::new(),
            description: String::new(),
        };
        Plan {
            name: "lp".into(),
            description: String::new(),
            kind: ModelKind::Integrated,
            inputs: vec![signal("ax"), signal("t")],
            features: vec![FeatureExpr::LowPass {
                input: 0,
                time: 1,
                filter: crate::data::features::LowPass::new(10.0, 0.5),
            }],
            estimators: vec![Estimator {
                name: "e".into(),
                sources: vec![Source::Feature(0)],
                source_names: vec!["lowpass(ax)".into()],
                nets: vec![],
                clamp: true,
                physics: Some(LinearPhysics {
                    describe: "x".into(),
                    terms: vec![vec![0]],
                    coef: vec![1.0],
                }),
            }],
            outputs: vec![Output {
                signal: signal("e_est"),
                kind: OutputKind::Estimator(0),
            }],
        }
    }

    #[test]
    fn a_dynamic_plan_steps_like_the_feature_and_keeps_its_state_on_bad_samples() {
        use crate::data::features::Feature;
        use crate::log::{ChannelInfo, Log};
        let plan = low_pass_plan();
        assert!(plan.is_dynamic() && plan.state_size() == 4 && plan.time_input() == Some(1));
        let ax: Vec<f64> = (0..300).map(|k| (k as f64 * 0.05).sin() + 0.3).collect();
        let t: Vec<f64> = (0..300).map(|k| k as f64 * 0.01).collect();
        let log = Log::from_columns(
            vec![
                ChannelInfo::new("t", "s", ""),
                ChannelInfo::new("ax", "m/s^2", ""),
            ],
            vec![t.clone(), ax.clone()],
        )
        .unwrap();
        let want = Feature::low_pass("ax", 10.0, 0.5)
            .evaluate(&log, "x")
            .unwrap();
        let mut state = vec![0.0; 4];
        for k in 0..300 {
            // A NaN sample between two good ones changes nothing that follows.
            if k == 100 {
                let before = state.clone();
                assert!(plan.step(&mut state, &[f64::NAN, t[k]]).unwrap()[0].is_nan());
                assert_eq!(state, before);
            }
            assert_eq!(
                plan.step(&mut state, &[ax[k], t[k]]).unwrap(),
                vec![want[k]]
            );
        }
        // A time that goes back, or steps too far, is refused and leaves the state alone.
        let before = state.clone();
        assert_eq!(plan.step(&mut state, &[0.0, t[299]]), Err(0.0));
        assert!(plan.step(&mut state, &[0.0, t[299] + 0.2]).is_err());
        assert_eq!(state, before);
        // evaluate is the first sample: at rest on its input.
        assert_eq!(plan.evaluate(&[2.5, 7.0]), vec![2.5]);
    }

    #[test]
    fn identifiers_are_made_safe_and_unique() {
        assert_eq!(c_ident("omega_fl-omega_fr", &[]), "omega_fl_omega_fr");
        assert_eq!(c_ident("3d", &[]), "x_3d");
        assert_eq!(c_ident("int", &[]), "int_");
        assert_eq!(c_ident("a b", &["a_b".into()]), "a_b_2");
        assert!(is_c_identifier("vestim") && !is_c_identifier("9x") && !is_c_identifier("for"));
        assert_eq!(
            split_ratio_unit("(rad/s)/(m/s)"),
            Some(("rad/s".into(), "m/s".into()))
        );
    }

    #[test]
    fn the_plan_computes_what_estimate_computes() {
        let (model, test) = small_model(10);
        let plan = Plan::from_integrated(&model, "vestim").unwrap();
        let est = model
            .estimate(LabelledLog {
                label: "test",
                log: &test,
            })
            .unwrap();
        // Every raw input with its unit, in the log's units.
        for s in &plan.inputs {
            let c = test.channels().iter().find(|c| c.name == s.name).unwrap();
            assert_eq!(s.unit, c.unit, "{}", s.name);
        }
        let cols: Vec<&[f64]> = plan
            .inputs
            .iter()
            .map(|s| test.column(&s.name).unwrap())
            .collect();
        for r in 0..test.len() {
            let x: Vec<f64> = cols.iter().map(|c| c[r]).collect();
            let y = plan.evaluate(&x);
            for (o, v) in plan.outputs.iter().zip(&y) {
                let want = est.column(&o.signal.name).unwrap()[r];
                assert!(
                    (v - want).abs() <= 1e-12 * want.abs().max(1.0),
                    "{} row {r}: {v} vs {want}",
                    o.signal.name
                );
            }
        }
        // The slip network reads the Fz network.
        let slip = plan
            .estimators
            .iter()
            .find(|e| e.name == "slip_fl")
            .unwrap();
        assert!(slip
            .sources
            .iter()
            .any(|s| matches!(s, Source::Estimator(k) if plan.estimators[*k].name == "fz_fl")));
        let k = plan
            .outputs
            .iter()
            .position(|o| o.signal.name == "slip_fl_est")
            .unwrap();
        let deps: Vec<&str> = plan
            .dependencies(k)
            .iter()
            .map(|&i| plan.inputs[i].name.as_str())
            .collect();
        assert!(
            deps.contains(&"ax") && deps.contains(&"omega_fl"),
            "{deps:?}"
        );
    }
}
