//! The campaign: every sensor x fault kind x size x onset (seeded) over the test manoeuvres
//! and conditions, and fault-free runs of the same logs, for the network and the physics-only
//! residuals alike.
//!
//! For each test log (see [`crate::experiments::diagnosis`] for the manoeuvres) and onset
//! index `j`, one draw of the sensors' measurement noise is added (seeded by the log and `j`)
//! and an onset is drawn uniformly in `[1 s, end - duration - 1 s]`; every fault of the grid
//! is applied to that noisy log in turn. A fault counts as *detected* when a threshold crossing
//! comes between its onset and [`DETECTION_GRACE`] after its end (also when it falls into an
//! episode a false alarm began); alarms before the onset are counted apart. The fault-free runs (each log with [`CampaignConfig::fault_free_draws`] noise draws)
//! give the false alarms per hour.
//!
//! Pure computation over signals already simulated: the caller simulates, writes and plots.

use super::calibrate::{diagnose_residuals, Calibration};
use super::detect::{normalise, Cusum};
use super::fault::{Fault, FaultKind};
use super::residual::{Residuals, Signals, COUNT, WINDOW};
use super::{DiagnoseError, ResidualSet, Sensor};
use crate::estimators::integrated::IntegratedModel;
use crate::log::channels::Wheel;
use crate::rng::{stream_seed, Rng};
use serde::{Deserialize, Serialize};

/// Time after a fault's end within which an alarm still detects it \[s\].
pub const DETECTION_GRACE: f64 = 1.0;

/// What the campaign runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignConfig {
    /// Master seed (noise, onsets, random faults).
    pub seed: u64,
    /// Onsets per test log.
    pub onsets: usize,
    /// Fault duration \[s\].
    pub duration: f64,
    /// Sensors faulted.
    pub sensors: Vec<Sensor>,
    /// Kinds applied.
    pub kinds: Vec<FaultKind>,
    /// Every other size of the default grid only (the quick campaign).
    pub coarse: bool,
    /// Noise draws of each fault-free test log. The full campaign's 150 give 5.2 h of
    /// fault-free driving per residual set, in which the target of at most 1 false alarm per
    /// hour allows 5; with 30 draws (1.03 h, the campaign before) one alarm more or less
    /// decided it.
    pub fault_free_draws: usize,
    /// Threshold scales of the ROC curves (1 = calibrated).
    pub threshold_scales: Vec<f64>,
    /// Noise draws of each log of other fault-free driving ([`Campaign::other_fault_free`]).
    #[serde(default)]
    pub other_draws: usize,
    /// Spikes per second.
    pub spike_rate: f64,
}

impl CampaignConfig {
    /// The full campaign: 3 onsets, every size, fault-free draws for over an hour of driving.
    pub fn full(seed: u64) -> Self {
        CampaignConfig {
            seed,
            onsets: 3,
            duration: 5.0,
            sensors: Sensor::ALL.to_vec(),
            kinds: FaultKind::ALL.to_vec(),
            coarse: false,
            fault_free_draws: 150,
            threshold_scales: vec![0.25, 0.35, 0.5, 0.7, 0.85, 1.0, 1.2, 1.5, 2.0, 3.0],
            other_draws: 10,
            spike_rate: super::scenario::DEFAULT_SPIKE_RATE,
        }
    }

    /// The quick campaign of `vestim reproduce`: one onset, every other size, 4 fault-free
    /// draws per log.
    pub fn quick(seed: u64) -> Self {
        CampaignConfig {
            onsets: 1,
            coarse: true,
            fault_free_draws: 4,
            other_draws: 1,
            ..Self::full(seed)
        }
    }

    /// The sizes of `kind` on `sensor` (SI; `None` for the kinds without a size).
    pub fn sizes(&self, sensor: Sensor, kind: FaultKind) -> Vec<Option<f64>> {
        let all = default_sizes(sensor, kind);
        if all.is_empty() {
            return vec![None];
        }
        let keep: Vec<f64> = if self.coarse {
            // Always keep the largest; the gyro bias keeps 2 deg/s (a target).
            all.iter()
                .enumerate()
                .filter(|(i, v)| {
                    (all.len() - 1 - i).is_multiple_of(2)
                        || (sensor == Sensor::YawRate
                            && kind == FaultKind::Bias
                            && (v.to_degrees() - 2.0).abs() < 1e-9)
                })
                .map(|(_, v)| *v)
                .collect()
        } else {
            all
        };
        keep.into_iter().map(Some).collect()
    }
}

/// The default size grid (SI units), smallest first.
pub fn default_sizes(sensor: Sensor, kind: FaultKind) -> Vec<f64> {
    let deg = |v: &[f64]| v.iter().map(|x| x.to_radians()).collect::<Vec<_>>();
    match (sensor, kind) {
        (_, FaultKind::StuckAt | FaultKind::Dropout) => vec![],
        (_, FaultKind::Gain) => vec![0.02, 0.05, 0.1, 0.2, 0.4],
        (Sensor::YawRate, FaultKind::Bias) => {
            deg(&[0.125, 0.18, 0.25, 0.35, 0.5, 0.71, 1.0, 1.41, 2.0, 4.0])
        }
        (Sensor::YawRate, FaultKind::Drift) => deg(&[0.05, 0.1, 0.3, 1.0, 3.0]),
        (Sensor::YawRate, FaultKind::Noise) => deg(&[0.2, 0.5, 1.0, 2.0, 4.0]),
        (Sensor::YawRate, FaultKind::Spikes) => deg(&[2.0, 5.0, 10.0, 20.0, 40.0]),
        (Sensor::Ax | Sensor::Ay, FaultKind::Bias) => vec![0.05, 0.1, 0.2, 0.4, 0.8],
        (Sensor::Ax | Sensor::Ay, FaultKind::Drift) => vec![0.02, 0.05, 0.1, 0.2, 0.5],
        (Sensor::Ax | Sensor::Ay, FaultKind::Noise) => vec![0.05, 0.1, 0.2, 0.4, 0.8],
        (Sensor::Ax | Sensor::Ay, FaultKind::Spikes) => vec![0.5, 1.0, 2.0, 4.0, 8.0],
        (Sensor::Wheel(_), FaultKind::Bias) => vec![0.1, 0.2, 0.5, 1.0, 2.0],
        (Sensor::Wheel(_), FaultKind::Drift) => vec![0.05, 0.1, 0.2, 0.5, 1.0],
        (Sensor::Wheel(_), FaultKind::Noise) => vec![0.1, 0.2, 0.5, 1.0, 2.0],
        (Sensor::Wheel(_), FaultKind::Spikes) => vec![1.0, 2.0, 5.0, 10.0, 20.0],
        (Sensor::SteeringWheel, FaultKind::Bias) => deg(&[0.5, 1.0, 2.0, 4.0, 8.0]),
        (Sensor::SteeringWheel, FaultKind::Drift) => deg(&[0.2, 0.5, 1.0, 2.0, 5.0]),
        (Sensor::SteeringWheel, FaultKind::Noise) => deg(&[0.2, 0.5, 1.0, 2.0, 4.0]),
        (Sensor::SteeringWheel, FaultKind::Spikes) => deg(&[2.0, 5.0, 10.0, 20.0, 40.0]),
    }
}

/// A size in the unit people read it in: deg/s, deg, m/s^2, rad/s, %.
pub fn display_size(sensor: Sensor, kind: FaultKind, size: f64) -> (f64, &'static str) {
    match (sensor, kind) {
        (_, FaultKind::Gain) => (size * 100.0, "%"),
        (Sensor::YawRate, FaultKind::Drift) => (size.to_degrees(), "deg/s/s"),
        (Sensor::YawRate, _) => (size.to_degrees(), "deg/s"),
        (Sensor::SteeringWheel, FaultKind::Drift) => (size.to_degrees(), "deg/s"),
        (Sensor::SteeringWheel, _) => (size.to_degrees(), "deg"),
        (Sensor::Ax | Sensor::Ay, FaultKind::Drift) => (size, "m/s^2/s"),
        (Sensor::Ax | Sensor::Ay, _) => (size, "m/s^2"),
        (Sensor::Wheel(_), FaultKind::Drift) => (size, "rad/s/s"),
        (Sensor::Wheel(_), _) => (size, "rad/s"),
    }
}

/// One fault run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Case {
    /// Residual set.
    pub set: ResidualSet,
    /// Test log.
    pub log: String,
    /// The fault.
    pub fault: Fault,
    /// Time from onset to the first alarm after it \[s\] (at the calibrated threshold), if
    /// detected.
    pub delay: Option<f64>,
    /// The sensor that alarm isolated.
    pub isolated: Option<Sensor>,
    /// The kind it named.
    pub kind: Option<FaultKind>,
    /// Alarms before the onset.
    pub early_alarms: usize,
    /// Delay at each threshold scale (ROC).
    pub delay_at_scale: Vec<Option<f64>>,
}

/// Fault-free runs of one test log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultFree {
    /// Residual set.
    pub set: ResidualSet,
    /// Test log.
    pub log: String,
    /// Driving time over all draws \[s\].
    pub seconds: f64,
    /// Alarms (episodes) at the calibrated threshold.
    pub alarms: usize,
    /// Alarms at each threshold scale.
    pub alarms_at_scale: Vec<usize>,
    /// Sensors named by those alarms (one entry per alarm).
    pub alarm_sensors: Vec<Sensor>,
}

/// The whole campaign.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Campaign {
    /// What ran.
    pub config: CampaignConfig,
    /// Fault runs.
    pub cases: Vec<Case>,
    /// Fault-free runs.
    pub fault_free: Vec<FaultFree>,
    /// Fault-free runs of other driving than the tests, the calibration and the tuning
    /// ([`fault_free_runs`]; none unless the caller adds them): hard driving on which both
    /// sets' false alarms are counted apart from the test driving's.
    #[serde(default)]
    pub other_fault_free: Vec<FaultFree>,
}

/// Every crossing sample in `from..until` with CUSUMs restarting after each, thresholds
/// `h * scale` (detection only, no isolation); with `episodes`, only the first crossing of
/// each episode (the alarms).
#[allow(clippy::needless_range_loop)] // index arithmetic over rows and columns reads as the maths
pub fn alarm_samples(
    z: &[Vec<f64>; COUNT],
    cal: &Calibration,
    scale: f64,
    from: usize,
    until: usize,
    episodes: bool,
) -> Vec<usize> {
    let mut c: Vec<Cusum> = cal
        .thresholds
        .iter()
        .map(|h| Cusum::new(cal.nu, h * scale))
        .collect();
    let mut out = Vec::new();
    let mut last: Option<usize> = None;
    for k in from.max(WINDOW)..until.min(z[0].len()) {
        let mut hit = false;
        for i in 0..COUNT {
            hit |= c[i].step(z[i][k], k).is_some();
        }
        if hit {
            // Alarms within the episode time of the last one are the same episode.
            let dt = 0.01;
            if !episodes || last.is_none_or(|l| (k - l) as f64 * dt > super::calibrate::EPISODE) {
                out.push(k);
            }
            last = Some(k);
            for x in &mut c {
                x.reset(k + 1);
            }
        }
    }
    out
}

/// Progress of a campaign: runs done of total.
pub type Progress<'a> = &'a mut dyn FnMut(usize, usize);

/// The faults of one (log, onset) cell.
fn faults_of(cfg: &CampaignConfig, onset: f64, seed: u64) -> Vec<Fault> {
    let mut out = Vec::new();
    for &sensor in &cfg.sensors {
        for &kind in &cfg.kinds {
            for size in cfg.sizes(sensor, kind) {
                out.push(Fault {
                    sensor,
                    kind,
                    onset,
                    duration: Some(cfg.duration),
                    size,
                    rate: cfg.spike_rate,
                    seed: stream_seed(seed, &format!("{sensor} {kind} {}", size.unwrap_or(0.0))),
                });
            }
        }
    }
    out
}

/// Runs the campaign for each calibration (residual set) over the test `logs`
/// (`(label, noise-free signals)`).
pub fn run(
    cfg: &CampaignConfig,
    model: Option<&IntegratedModel>,
    cals: &[&Calibration],
    logs: &[(String, Signals)],
    progress: Progress<'_>,
) -> Result<Campaign, DiagnoseError> {
    let per_cell = faults_of(cfg, 0.0, 0).len();
    let total = cals.len() * logs.len() * (cfg.onsets * per_cell + cfg.fault_free_draws);
    let mut done = 0usize;
    let mut cases = Vec::new();
    let mut fault_free = Vec::new();
    for cal in cals {
        let noise = cal.config.noise;
        for (label, base) in logs {
            let (t0, t1) = (base.t[0], base.t[base.len() - 1]);
            // Fault-free draws.
            fault_free.push(fault_free_log(
                cfg,
                model,
                cal,
                label,
                base,
                cfg.fault_free_draws,
                &mut || {
                    done += 1;
                    progress(done, total);
                },
            )?);
            // Fault runs.
            for j in 0..cfg.onsets {
                let cell_seed = stream_seed(cfg.seed, &format!("{label} onset {j}"));
                let mut rng = Rng::seed_from_u64(cell_seed);
                let hi = (t1 - cfg.duration - 1.0).max(t0 + 1.0);
                let onset = (rng.uniform(t0 + 1.0, hi) * 100.0).round() / 100.0;
                let mut noisy = base.clone();
                noisy.add_noise(&noise, cell_seed);
                let healthy = cal.residuals(model, &noisy)?;
                for fault in faults_of(cfg, onset, cell_seed) {
                    let mut s = noisy.clone();
                    s.apply(&[fault]);
                    let r = if needs_networks(cal.set, fault.sensor) {
                        cal.residuals(model, &s)?
                    } else {
                        recompute_without_networks(cal, &s, &healthy)
                    };
                    cases.push(judge(cfg, cal, &s, r, label, fault));
                    done += 1;
                    progress(done, total);
                }
            }
        }
    }
    Ok(Campaign {
        config: cfg.clone(),
        cases,
        fault_free,
        other_fault_free: Vec::new(),
    })
}

/// `draws` seeded noise draws of one fault-free log under `cal`: its alarms at the calibrated
/// threshold and at each threshold scale. `tick` is called after each draw.
#[allow(clippy::too_many_arguments)]
fn fault_free_log(
    cfg: &CampaignConfig,
    model: Option<&IntegratedModel>,
    cal: &Calibration,
    label: &str,
    base: &Signals,
    draws: usize,
    tick: &mut dyn FnMut(),
) -> Result<FaultFree, DiagnoseError> {
    let (t0, t1) = (base.t[0], base.t[base.len() - 1]);
    let mut ff = FaultFree {
        set: cal.set,
        log: label.to_string(),
        seconds: 0.0,
        alarms: 0,
        alarms_at_scale: vec![0; cfg.threshold_scales.len()],
        alarm_sensors: Vec::new(),
    };
    for d in 0..draws {
        let mut s = base.clone();
        s.add_noise(
            &cal.config.noise,
            stream_seed(cfg.seed, &format!("fault-free {label} {d}")),
        );
        let r = cal.residuals(model, &s)?;
        let z = normalise(&r, &cal.models);
        for (j, sc) in cfg.threshold_scales.iter().enumerate() {
            ff.alarms_at_scale[j] += alarm_samples(&z, cal, *sc, 0, s.len(), true).len();
        }
        let dg = diagnose_residuals(cal, &s, r, 1.0);
        ff.alarms += dg.alarms.len();
        ff.alarm_sensors.extend(dg.alarms.iter().map(|a| a.sensor));
        ff.seconds += t1 - t0;
        tick();
    }
    Ok(ff)
}

/// Fault-free runs of `logs` (`(label, noise-free signals)`) under each calibration, with
/// [`CampaignConfig::other_draws`] noise draws each: the false alarms of driving other than the
/// test logs ([`Campaign::other_fault_free`]).
pub fn fault_free_runs(
    cfg: &CampaignConfig,
    model: Option<&IntegratedModel>,
    cals: &[&Calibration],
    logs: &[(String, Signals)],
    progress: Progress<'_>,
) -> Result<Vec<FaultFree>, DiagnoseError> {
    let total = cals.len() * logs.len() * cfg.other_draws;
    let mut done = 0usize;
    let mut out = Vec::new();
    for cal in cals {
        for (label, base) in logs {
            out.push(fault_free_log(
                cfg,
                model,
                cal,
                label,
                base,
                cfg.other_draws,
                &mut || {
                    done += 1;
                    progress(done, total);
                },
            )?);
        }
    }
    Ok(out)
}

/// Whether a fault on `sensor` changes what the networks read (the yaw-rate network reads
/// `omega_fl`, `omega_fr`, `omega_rl`, `ay`).
fn needs_networks(set: ResidualSet, sensor: Sensor) -> bool {
    set == ResidualSet::Network
        && matches!(
            sensor,
            Sensor::Ay
                | Sensor::Wheel(Wheel::FL)
                | Sensor::Wheel(Wheel::FR)
                | Sensor::Wheel(Wheel::RL)
        )
}

/// Residuals of `s` reusing the networks' outputs of the healthy run (valid when the fault is
/// on a sensor no network reads).
fn recompute_without_networks(cal: &Calibration, s: &Signals, healthy: &Residuals) -> Residuals {
    let mut r = super::residual::compute(
        cal.set,
        &cal.geometry,
        &cal.coefficients,
        s,
        healthy.estimates.as_ref(),
    );
    if let Some(o) = &cal.operating {
        o.mark(&mut r);
    }
    r
}

fn judge(
    cfg: &CampaignConfig,
    cal: &Calibration,
    s: &Signals,
    r: Residuals,
    label: &str,
    fault: Fault,
) -> Case {
    let n = s.len();
    let k_on = s.t.partition_point(|t| *t < fault.onset);
    let t_last = fault.end() + DETECTION_GRACE;
    let k_last = s.t.partition_point(|t| *t <= t_last);
    let z = normalise(&r, &cal.models);
    let delay_at_scale: Vec<Option<f64>> = cfg
        .threshold_scales
        .iter()
        .map(|sc| {
            alarm_samples(&z, cal, *sc, 0, k_last, false)
                .into_iter()
                .find(|k| *k >= k_on)
                .map(|k| s.t[k] - fault.onset)
        })
        .collect();
    let d = diagnose_residuals(cal, s, r, 1.0);
    let early = d.alarms.iter().filter(|a| a.sample < k_on).count();
    let first = d
        .crossings
        .iter()
        .find(|a| a.sample >= k_on && a.sample < k_last.min(n));
    Case {
        set: cal.set,
        log: label.into(),
        fault,
        delay: first.map(|a| a.time - fault.onset),
        isolated: first.map(|a| a.sensor),
        kind: first.map(|a| a.kind),
        early_alarms: early,
        delay_at_scale,
    }
}

/// The `q`-quantile (0..1) of `v` by linear interpolation; `None` when empty.
pub fn quantile(v: &[f64], q: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let pos = q * (s.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    Some(s[lo] + (s[hi] - s[lo]) * (pos - lo as f64))
}

/// One line of the summary: a residual set, sensor, kind and size.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SummaryRow {
    /// Residual set.
    pub set: ResidualSet,
    /// Sensor.
    pub sensor: Sensor,
    /// Kind.
    pub kind: FaultKind,
    /// Size (SI), `None` for sizeless kinds.
    pub size: Option<f64>,
    /// Runs.
    pub cases: usize,
    /// Share detected.
    pub detection_rate: f64,
    /// Share detected within 1 s.
    pub detected_within_1s: f64,
    /// Median time to detect \[s\].
    pub delay_median: Option<f64>,
    /// 95th percentile time to detect \[s\].
    pub delay_p95: Option<f64>,
    /// Share of detected runs isolated to the right sensor.
    pub isolation_accuracy: Option<f64>,
    /// Share of detected runs given the right kind.
    pub kind_accuracy: Option<f64>,
}

impl Campaign {
    /// The summary per (set, sensor, kind, size).
    pub fn summary(&self) -> Vec<SummaryRow> {
        let mut keys: Vec<(ResidualSet, Sensor, FaultKind, Option<u64>)> = Vec::new();
        for c in &self.cases {
            let k = (
                c.set,
                c.fault.sensor,
                c.fault.kind,
                c.fault.size.map(f64::to_bits),
            );
            if !keys.contains(&k) {
                keys.push(k);
            }
        }
        keys.into_iter()
            .map(|(set, sensor, kind, size)| {
                let cs: Vec<&Case> = self
                    .cases
                    .iter()
                    .filter(|c| {
                        c.set == set
                            && c.fault.sensor == sensor
                            && c.fault.kind == kind
                            && c.fault.size.map(f64::to_bits) == size
                    })
                    .collect();
                row(set, sensor, kind, size.map(f64::from_bits), &cs)
            })
            .collect()
    }

    /// The gyro target in `set`: of the runs with a 2 deg/s gyro bias, how many were
    /// detected within 1 s and isolated to the gyro, and how many there were.
    pub fn gyro_bias_within_1s(&self, set: ResidualSet) -> (usize, usize) {
        self.target_count(
            |c| {
                c.set == set
                    && c.fault.sensor == Sensor::YawRate
                    && c.fault.kind == FaultKind::Bias
                    && c.fault
                        .size
                        .is_some_and(|s| (s.to_degrees() - 2.0).abs() < 1e-9)
            },
            1.0,
        )
    }

    /// The wheel-speed target in `set`: of the wheel-speed dropout runs, how many were
    /// detected within 0.2 s and isolated to the right wheel, and how many there were.
    pub fn wheel_dropout_within_0_2s(&self, set: ResidualSet) -> (usize, usize) {
        self.target_count(
            |c| {
                c.set == set
                    && matches!(c.fault.sensor, Sensor::Wheel(_))
                    && c.fault.kind == FaultKind::Dropout
            },
            0.2,
        )
    }

    /// Of the cases `pick` keeps: those detected within `within` seconds and isolated to the
    /// faulty sensor, and all of them.
    fn target_count(&self, pick: impl Fn(&Case) -> bool, within: f64) -> (usize, usize) {
        let cs: Vec<&Case> = self.cases.iter().filter(|c| pick(c)).collect();
        let ok = cs
            .iter()
            .filter(|c| c.delay.is_some_and(|d| d <= within) && c.isolated == Some(c.fault.sensor))
            .count();
        (ok, cs.len())
    }

    /// False alarms per hour of fault-free driving in `set` (all test logs).
    pub fn false_alarms_per_hour(&self, set: ResidualSet) -> (usize, f64, f64) {
        alarms_per_hour(&self.fault_free, set)
    }

    /// False alarms on the other fault-free driving in `set` ([`Campaign::other_fault_free`]):
    /// `(alarms, hours, per hour)`, zeros without any.
    pub fn other_false_alarms_per_hour(&self, set: ResidualSet) -> (usize, f64, f64) {
        alarms_per_hour(&self.other_fault_free, set)
    }

    /// False alarms per hour in `set` at each threshold scale over the test driving and, with
    /// `other`, the other fault-free driving too (pooled: all alarms over all hours).
    pub fn false_alarms_at_scales(&self, set: ResidualSet, other: bool) -> Vec<f64> {
        let runs: Vec<&FaultFree> = self
            .fault_free
            .iter()
            .chain(self.other_fault_free.iter().filter(|_| other))
            .filter(|f| f.set == set)
            .collect();
        let hours: f64 = runs.iter().map(|f| f.seconds).sum::<f64>() / 3600.0;
        (0..self.config.threshold_scales.len())
            .map(|j| {
                let alarms: usize = runs.iter().map(|f| f.alarms_at_scale[j]).sum();
                if hours > 0.0 {
                    alarms as f64 / hours
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// Confusion matrix of the isolation in `set`: `m[true][isolated]` over detected runs.
    pub fn confusion(&self, set: ResidualSet) -> [[usize; 8]; 8] {
        let mut m = [[0; 8]; 8];
        for c in self.cases.iter().filter(|c| c.set == set) {
            if let Some(s) = c.isolated {
                m[c.fault.sensor.index()][s.index()] += 1;
            }
        }
        m
    }

    /// Confusion matrix of the kind in `set` (runs isolated to the right sensor).
    pub fn kind_confusion(&self, set: ResidualSet) -> [[usize; 7]; 7] {
        let mut m = [[0; 7]; 7];
        let idx = |k: FaultKind| FaultKind::ALL.iter().position(|x| *x == k).expect("kind");
        for c in self.cases.iter().filter(|c| c.set == set) {
            if let (Some(s), Some(k)) = (c.isolated, c.kind) {
                if s == c.fault.sensor {
                    m[idx(c.fault.kind)][idx(k)] += 1;
                }
            }
        }
        m
    }

    /// The smallest size of `kind` on `sensor` from which on every size of the grid is
    /// detected in at least `rate` of the runs (within `within` seconds when given).
    pub fn smallest_detectable(
        &self,
        set: ResidualSet,
        sensor: Sensor,
        kind: FaultKind,
        rate: f64,
        within: Option<f64>,
    ) -> Option<f64> {
        let rows: Vec<SummaryRow> = self
            .summary()
            .into_iter()
            .filter(|r| r.set == set && r.sensor == sensor && r.kind == kind)
            .collect();
        let sizes: Vec<(f64, f64)> = rows
            .iter()
            .filter_map(|r| {
                let d = if within.is_some() {
                    r.detected_within_1s
                } else {
                    r.detection_rate
                };
                r.size.map(|s| (s, d))
            })
            .collect();
        smallest_from_the_top(sizes, rate)
    }

    /// Per threshold scale of the ROC curves (in the order of
    /// [`CampaignConfig::threshold_scales`]): the scale, the false alarms per hour of
    /// fault-free test driving in `set` at it, and the smallest size of `kind` on `sensor`
    /// from which on every size of the grid is detected in at least `rate` of the runs at it
    /// ([`Campaign::smallest_detectable`] at that threshold). What each set detects at the
    /// same false-alarm rate is read from it: the thresholds each set is calibrated to give
    /// each its own rate on the test driving.
    pub fn smallest_detectable_by_scale(
        &self,
        set: ResidualSet,
        sensor: Sensor,
        kind: FaultKind,
        rate: f64,
    ) -> Vec<(f64, f64, Option<f64>)> {
        let rates = self.false_alarms_at_scales(set, false);
        let cs: Vec<&Case> = self
            .cases
            .iter()
            .filter(|c| c.set == set && c.fault.sensor == sensor && c.fault.kind == kind)
            .collect();
        let mut sizes: Vec<u64> = cs
            .iter()
            .filter_map(|c| c.fault.size.map(f64::to_bits))
            .collect();
        sizes.sort_unstable();
        sizes.dedup();
        self.config
            .threshold_scales
            .iter()
            .zip(rates)
            .enumerate()
            .map(|(j, (scale, per_hour))| {
                // Each size's detection rate at this threshold, as the summary's at 1.
                let detected: Vec<(f64, f64)> = sizes
                    .iter()
                    .map(|size| {
                        let runs: Vec<&&Case> = cs
                            .iter()
                            .filter(|c| c.fault.size.map(f64::to_bits) == Some(*size))
                            .collect();
                        let found = runs
                            .iter()
                            .filter(|c| c.delay_at_scale[j].is_some())
                            .count();
                        (f64::from_bits(*size), found as f64 / runs.len() as f64)
                    })
                    .collect();
                (*scale, per_hour, smallest_from_the_top(detected, rate))
            })
            .collect()
    }

    /// ROC of `sensor` in `set`: `(false alarms per hour, detection rate)` per threshold scale.
    pub fn roc(&self, set: ResidualSet, sensor: Sensor) -> Vec<(f64, f64)> {
        let cs: Vec<&Case> = self
            .cases
            .iter()
            .filter(|c| c.set == set && c.fault.sensor == sensor)
            .collect();
        self.false_alarms_at_scales(set, false)
            .into_iter()
            .enumerate()
            .map(|(j, per_hour)| {
                let det = cs.iter().filter(|c| c.delay_at_scale[j].is_some()).count();
                (per_hour, det as f64 / cs.len().max(1) as f64)
            })
            .collect()
    }
}

/// `(alarms, hours, per hour)` of `set`'s runs among `runs` (zeros without any).
fn alarms_per_hour(runs: &[FaultFree], set: ResidualSet) -> (usize, f64, f64) {
    let (n, s) = runs
        .iter()
        .filter(|f| f.set == set)
        .fold((0, 0.0), |(n, s), f| (n + f.alarms, s + f.seconds));
    let hours = s / 3600.0;
    (n, hours, if s > 0.0 { n as f64 / hours } else { 0.0 })
}

/// The smallest detectable size from `(size, detection rate)` pairs: counting down from the
/// largest size, the last one detected in at least `rate` of its runs before the first that is
/// not ([`Campaign::smallest_detectable`]).
fn smallest_from_the_top(mut sizes: Vec<(f64, f64)>, rate: f64) -> Option<f64> {
    sizes.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut best = None;
    for (s, d) in sizes.iter().rev() {
        if *d >= rate {
            best = Some(*s);
        } else {
            break;
        }
    }
    best
}

fn row(
    set: ResidualSet,
    sensor: Sensor,
    kind: FaultKind,
    size: Option<f64>,
    cs: &[&Case],
) -> SummaryRow {
    let n = cs.len();
    let delays: Vec<f64> = cs.iter().filter_map(|c| c.delay).collect();
    let det = delays.len();
    let within = delays.iter().filter(|d| **d <= 1.0).count();
    let iso = cs
        .iter()
        .filter(|c| c.isolated == Some(c.fault.sensor))
        .count();
    let kinds = cs
        .iter()
        .filter(|c| c.isolated == Some(c.fault.sensor) && c.kind == Some(c.fault.kind))
        .count();
    SummaryRow {
        set,
        sensor,
        kind,
        size,
        cases: n,
        detection_rate: det as f64 / n.max(1) as f64,
        detected_within_1s: within as f64 / n.max(1) as f64,
        delay_median: quantile(&delays, 0.5),
        delay_p95: quantile(&delays, 0.95),
        isolation_accuracy: (det > 0).then(|| iso as f64 / det as f64),
        kind_accuracy: (det > 0).then(|| kinds as f64 / det as f64),
    }
}
