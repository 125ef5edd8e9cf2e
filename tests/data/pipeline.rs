//! The data tools together, as a dataset builder uses them: a synthetic slalom-like log is
//! trimmed, split into training and validation blocks, its inputs noised (eq. 5), and the
//! physical baselines are scored with the shared metrics.

use vestim::data::noise::{apply_to_log, NoiseKind, NoiseModel};
use vestim::data::split::{split, SplitSpec};
use vestim::data::trim::{select, trim, TrimRule};
use vestim::estimators::physics::{BaselineParams, Physics};
use vestim::log::channels::{self, Quantity, Wheel};
use vestim::log::{ChannelInfo, Log};
use vestim::metrics;

fn physics() -> Physics {
    Physics::new(BaselineParams::EXAMPLE).unwrap()
}

/// 40 s at 10 ms: a slalom (sinusoidal ay) at a slowly changing speed, with the targets the
/// quasi-static formulas give (so the baselines are exact on it) plus a constant cruise at
/// the end that trimming should collapse.
fn slalom_log(p: &Physics) -> Log {
    let n = 4000;
    let names = [
        channels::T,
        channels::AX,
        channels::AY,
        channels::VX,
        channels::OMEGA_RL,
        channels::OMEGA_RR,
        channels::FZ_RL,
        channels::YAW_RATE,
    ];
    let mut cols: Vec<Vec<f64>> = vec![Vec::with_capacity(n); names.len()];
    for i in 0..n {
        let t = i as f64 * 0.01;
        let active = t < 30.0;
        let ay = if active { 4.0 * (0.8 * t).sin() } else { 0.0 };
        let ax = if active { 0.6 * (0.15 * t).cos() } else { 0.0 };
        let vx = 20.0 + if active { 2.0 * (0.15 * t).sin() } else { 0.0 };
        let yaw = ay / vx;
        let b = p.params().track_rear;
        let r = p.r_stat(Wheel::RL);
        let row = [
            t,
            ax,
            ay,
            vx,
            (vx - yaw * b / 2.0) / r,
            (vx + yaw * b / 2.0) / r,
            p.fz(ax, ay)[Wheel::RL.index()],
            yaw,
        ];
        for (c, v) in cols.iter_mut().zip(row) {
            c.push(v);
        }
    }
    let info = names.iter().map(|n| ChannelInfo::new(n, "", "")).collect();
    Log::from_columns(info, cols).unwrap()
}

#[test]
fn trimming_and_splitting_give_disjoint_representative_sets() {
    let p = physics();
    let log = slalom_log(&p);
    let ax = log.column(channels::AX).unwrap();
    let ay = log.column(channels::AY).unwrap();
    let fz = log.column(channels::FZ_RL).unwrap();
    let rule = TrimRule::default();
    let trimmed = trim(&[ax, ay], fz, &rule).unwrap();
    // The 10 s constant cruise thins to one sample in max_gap; the slalom keeps enough to
    // follow each wave.
    let cruise_kept = trimmed.kept.iter().filter(|&&i| i > 3001).count();
    let expected = (log.len() - 3002) / rule.max_gap;
    assert!(
        cruise_kept.abs_diff(expected) <= 2,
        "{cruise_kept} cruise samples kept, expected about {expected}"
    );
    assert!(trimmed.report.kept < log.len() / 2, "{}", trimmed.report);
    assert!(trimmed.report.kept > 200, "{}", trimmed.report);
    // The peak loads survive trimming.
    let kept_fz = select(fz, &trimmed.kept);
    let max = |v: &[f64]| v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let min = |v: &[f64]| v.iter().cloned().fold(f64::INFINITY, f64::min);
    assert_eq!(max(&kept_fz), max(fz));
    assert_eq!(min(&kept_fz), min(fz));

    let s = split(log.len(), &SplitSpec::new(7)).unwrap();
    let (train, validation) = s.partition(&trimmed.kept).unwrap();
    assert!(!validation.is_empty() && !train.is_empty());
    assert_eq!(train.len() + validation.len(), trimmed.kept.len());
    assert!(train.iter().all(|i| validation.binary_search(i).is_err()));
}

#[test]
fn baselines_are_exact_on_their_own_model_and_degrade_under_input_noise() {
    let p = physics();
    let log = slalom_log(&p);
    for target in [channels::FZ_RL, channels::YAW_RATE] {
        let y = log.column(target).unwrap();
        let e = p.baseline_for(target, &log).unwrap().unwrap();
        let m = metrics::compute(y, &e).unwrap();
        assert!(m.total_error_pct < 1e-9, "{target}: {m:?}");
        assert_eq!(m.within_pct, 100.0);
    }

    // Eq. 5 at 20 % on ax and ay: Fz is mostly static load, so its error stays far below
    // 20 %, and grows with the noise level.
    let y = log.column(channels::FZ_RL).unwrap();
    let mut last = 0.0;
    for level in [0.0, 0.1, 0.2, 0.4] {
        let noisy = apply_to_log(
            &log,
            &[channels::AX, channels::AY],
            &NoiseKind::UniformFactor.at_level(level),
            42,
        )
        .unwrap();
        let e = p.baseline_for(channels::FZ_RL, &noisy).unwrap().unwrap();
        let m = metrics::compute(y, &e).unwrap();
        assert!(m.total_error_pct >= last, "level {level}: {m:?}");
        assert!(m.total_error_pct <= 100.0 * level, "level {level}: {m:?}");
        last = m.total_error_pct;
    }
    assert!(last > 0.5, "40 % noise must show: {last}");

    // A constant bias on ay shifts the load by the lateral transfer it implies.
    let bias = NoiseModel::Bias {
        offset: 0.5,
        scale: vestim::data::noise::Scale::Absolute,
    };
    let noisy = apply_to_log(&log, &[channels::AY], &bias, 0).unwrap();
    let e = p.baseline_for(channels::FZ_RL, &noisy).unwrap().unwrap();
    let m = metrics::compute(y, &e).unwrap();
    assert!(
        m.bias < 0.0,
        "more ay to the left unloads the left wheel: {m:?}"
    );
    // A missing input channel is named in the error.
    match p.baseline_for(channels::wheel(Quantity::Slip, Wheel::FL), &log) {
        Err(e) => assert!(e.to_string().contains("omega_fl"), "{e}"),
        Ok(_) => panic!("the log has no omega_fl"),
    }
}
