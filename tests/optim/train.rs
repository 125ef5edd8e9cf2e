//! The lock-step trainer: batches change nothing, trainbfg's stopping rules fire as documented,
//! and a failed round can be repeated.

use vestim::engine::cpu::CpuEngine;
use vestim::engine::{GradientEngine, Samples, SamplesId};
use vestim::nn::{init, Layout};
use vestim::optim::train::{train, StopReason, TrainJob, TrainResult, TrainSettings, Trainer};
use vestim::rng::Rng;

fn problem(rng: &mut Rng, n: usize, inputs: usize, shift: f64) -> Samples {
    let x: Vec<f64> = (0..n * inputs).map(|_| rng.uniform(-1.0, 1.0)).collect();
    let y = x
        .chunks(inputs)
        .map(|r| crate::common::problem::target(r) + shift)
        .collect();
    Samples::new(inputs, x, y).unwrap()
}

struct Setup {
    engine: CpuEngine,
    sets: Vec<SamplesId>,
}

fn setup() -> Setup {
    let mut rng = Rng::seed_from_u64(10);
    let mut engine = CpuEngine::new();
    let sets = vec![
        engine.add_samples(&problem(&mut rng, 400, 2, 0.0)).unwrap(),
        engine.add_samples(&problem(&mut rng, 80, 2, 0.0)).unwrap(),
        engine.add_samples(&problem(&mut rng, 300, 3, 0.0)).unwrap(),
        engine.add_samples(&problem(&mut rng, 60, 3, 0.0)).unwrap(),
    ];
    Setup { engine, sets }
}

fn jobs(s: &Setup) -> Vec<TrainJob> {
    let mut v = Vec::new();
    for (k, h) in [1usize, 3, 8, 19].into_iter().enumerate() {
        for (ni, train, val) in [
            (2, s.sets[0], Some(s.sets[1])),
            (3, s.sets[2], None),
            (3, s.sets[2], Some(s.sets[3])),
        ] {
            let layout = Layout::new(ni, h).unwrap();
            let params =
                init::nguyen_widrow(&layout, &mut Rng::for_stream(7, (k * 10 + ni) as u64));
            v.push(TrainJob {
                layout,
                params,
                train,
                validation: val,
            });
        }
    }
    v
}

#[test]
fn each_network_gets_exactly_the_result_it_gets_alone() {
    let mut s = setup();
    let settings = TrainSettings::default().with_epochs(60);
    let all = jobs(&s);
    let together = train(&mut s.engine, all.clone(), &settings, &mut |_| {}).unwrap();
    for (job, t) in all.into_iter().zip(&together) {
        let alone = train(&mut s.engine, vec![job], &settings, &mut |_| {})
            .unwrap()
            .remove(0);
        assert_eq!(&alone, t);
    }
}

#[test]
fn losses_never_increase_and_networks_learn() {
    let mut s = setup();
    let all = jobs(&s);
    let results = train(
        &mut s.engine,
        all,
        &TrainSettings::default().with_epochs(100),
        &mut |_| {},
    )
    .unwrap();
    for r in &results {
        assert!(
            r.loss.windows(2).all(|w| w[1] <= w[0]),
            "loss history {:?}",
            r.loss
        );
        assert_eq!(r.loss.len(), r.epochs + 1);
        assert!(r.evaluations > r.epochs);
    }
    // The 19-unit networks fit the smooth target far better than the initial network.
    for r in &results[results.len() - 3..] {
        assert!(
            r.loss_at_best() < 0.01 * r.loss[0],
            "{} -> {}",
            r.loss[0],
            r.loss_at_best()
        );
    }
}

#[test]
fn stopping_rules_fire_as_documented() {
    let mut s = setup();
    let layout = Layout::new(2, 6).unwrap();
    let params = init::nguyen_widrow(&layout, &mut Rng::seed_from_u64(3));
    let job = TrainJob {
        layout,
        params,
        train: s.sets[0],
        validation: None,
    };
    let run = |e: &mut CpuEngine, settings: TrainSettings| -> TrainResult {
        train(e, vec![job.clone()], &settings, &mut |_| {})
            .unwrap()
            .remove(0)
    };

    let r = run(&mut s.engine, TrainSettings::default().with_epochs(7));
    assert_eq!((r.stop, r.epochs, r.best_epoch), (StopReason::Epochs, 7, 7));

    let r = run(&mut s.engine, TrainSettings::default().with_epochs(0));
    assert_eq!((r.stop, r.epochs, r.loss.len()), (StopReason::Epochs, 0, 1));
    assert_eq!(r.params, job.params);

    let r0 = run(&mut s.engine, TrainSettings::default().with_epochs(0)).loss[0];
    let goal = r0 * 0.5;
    let r = run(
        &mut s.engine,
        TrainSettings::default().with_goal(goal).unwrap(),
    );
    assert_eq!(r.stop, StopReason::Goal);
    assert!(r.loss[r.epochs] <= goal && r.loss[r.epochs - 1] > goal);

    let r = run(
        &mut s.engine,
        TrainSettings::default().with_min_grad(1e-2).unwrap(),
    );
    assert_eq!(r.stop, StopReason::MinGrad);
    assert!(r.gradient_norm <= 1e-2);
}

#[test]
fn early_stopping_keeps_the_best_validation_epoch() {
    // The validation targets are shifted, so the validation loss bottoms out and rises while
    // the training loss keeps falling.
    let mut rng = Rng::seed_from_u64(20);
    let mut engine = CpuEngine::new();
    let train_id = engine.add_samples(&problem(&mut rng, 200, 2, 0.0)).unwrap();
    let val_id = engine
        .add_samples(&problem(&mut rng, 100, 2, 0.15))
        .unwrap();
    let layout = Layout::new(2, 10).unwrap();
    let params = vec![0.0; layout.len()]
        .iter()
        .enumerate()
        .map(|(k, _)| 0.3 * ((k as f64) * 1.7).sin())
        .collect::<Vec<_>>();
    let settings = TrainSettings::default().with_max_fail(4).unwrap();
    let job = TrainJob {
        layout,
        params,
        train: train_id,
        validation: Some(val_id),
    };
    let r = train(&mut engine, vec![job], &settings, &mut |_| {})
        .unwrap()
        .remove(0);
    assert_eq!(r.stop, StopReason::Validation);
    assert_eq!(r.validation_loss.len(), r.epochs + 1);
    let (best, _) =
        r.validation_loss
            .iter()
            .enumerate()
            .fold(
                (0, f64::INFINITY),
                |(bi, bv), (i, &v)| if v < bv { (i, v) } else { (bi, bv) },
            );
    assert_eq!(r.best_epoch, best);
    assert_eq!(r.epochs, r.best_epoch + 4);
    let v = engine
        .evaluate(&[vestim::engine::Request {
            layout,
            samples: val_id,
            params: &r.params,
            gradient: false,
        }])
        .unwrap()[0]
        .loss;
    assert_eq!(
        v, r.validation_loss[r.best_epoch],
        "the kept parameters are the best epoch's"
    );
}

#[test]
fn progress_is_reported_every_round_and_finished_networks_drop_out() {
    let mut s = setup();
    let settings = TrainSettings::default().with_epochs(30);
    let mut rounds = 0;
    let mut last_active = usize::MAX;
    let all = jobs(&s);
    let n_jobs = all.len();
    train(&mut s.engine, all, &settings, &mut |p| {
        rounds += 1;
        assert_eq!(p.round, rounds);
        assert_eq!(p.networks.len(), n_jobs);
        assert!(p.active <= last_active);
        assert_eq!(
            p.active,
            p.networks.iter().filter(|n| n.stop.is_none()).count()
        );
        last_active = p.active;
        for n in p.networks {
            assert!(n.epoch <= 30);
        }
    })
    .unwrap();
    assert_eq!(last_active, 0);
}

#[test]
fn a_failed_round_changes_nothing_and_can_be_repeated_elsewhere() {
    let s = setup();
    let settings = TrainSettings::default().with_epochs(20);
    let reference = {
        let mut e = setup().engine;
        train(&mut e, jobs(&s), &settings, &mut |_| {}).unwrap()
    };
    let mut trainer = Trainer::new(jobs(&s), &settings).unwrap();
    let mut good = setup().engine;
    for _ in 0..5 {
        trainer.round(&mut good).unwrap();
    }
    // An engine without the sample sets fails the round...
    let mut empty = CpuEngine::new();
    let before = format!("{:?}", trainer.progress().networks);
    assert!(trainer.round(&mut empty).is_err());
    assert_eq!(before, format!("{:?}", trainer.progress().networks));
    // ...and another engine holding the same sets carries on as if nothing happened.
    let mut other = setup().engine;
    while trainer.round(&mut other).unwrap() > 0 {}
    assert_eq!(trainer.finish(), reference);
}

#[test]
fn bad_jobs_and_settings_are_refused() {
    let s = setup();
    let layout = Layout::new(2, 3).unwrap();
    let job = TrainJob {
        layout,
        params: vec![0.0; 4],
        train: s.sets[0],
        validation: None,
    };
    let err = Trainer::new(vec![job], &TrainSettings::default()).unwrap_err();
    assert!(err.to_string().contains("training job 0"), "{err}");
    assert!(TrainSettings::default().with_goal(-1.0).is_err());
    assert!(TrainSettings::default()
        .with_min_grad(f64::INFINITY)
        .is_err());
    assert!(TrainSettings::default().with_max_fail(0).is_err());
    let unfinished = Trainer::new(jobs(&s), &TrainSettings::default())
        .unwrap()
        .finish();
    assert!(unfinished.iter().all(|r| r.stop == StopReason::Interrupted));
}
