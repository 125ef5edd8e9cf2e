//! BFGS on classic test functions (Moré, Garbow and Hillstrom, "Testing unconstrained
//! optimization software", ACM TOMS 7(1), 1981), finite termination on quadratics, and the
//! inverse Hessian's symmetry and positive definiteness.

use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use vestim::optim::bfgs::{Bfgs, BfgsSettings, BfgsStatus, BfgsStop};
use vestim::optim::line_search::LineSearchSettings;

type Fg = dyn Fn(&[f64]) -> (f64, Vec<f64>);

/// Runs `opt` on `fg` to its stop (at most `max_evals` evaluations); calls `each` after every
/// accepted iterate.
fn run(opt: &mut Bfgs, fg: &Fg, max_evals: usize, each: &mut dyn FnMut(&Bfgs)) -> BfgsStop {
    for _ in 0..max_evals {
        let (f, g) = fg(opt.point());
        match opt.tell(f, &g).unwrap() {
            BfgsStatus::Evaluate => {}
            BfgsStatus::Iterate => {
                each(opt);
                if let Some(s) = opt.stopped() {
                    return s;
                }
            }
            BfgsStatus::Stopped(s) => return s,
        }
    }
    panic!("no stop within {max_evals} evaluations");
}

fn rosenbrock(x: &[f64]) -> (f64, Vec<f64>) {
    // Extended Rosenbrock: sum over pairs of 100 (x2 - x1^2)^2 + (1 - x1)^2.
    let mut f = 0.0;
    let mut g = vec![0.0; x.len()];
    for k in (0..x.len()).step_by(2) {
        let (a, b) = (x[k], x[k + 1]);
        f += 100.0 * (b - a * a).powi(2) + (1.0 - a).powi(2);
        g[k] += -400.0 * a * (b - a * a) - 2.0 * (1.0 - a);
        g[k + 1] += 200.0 * (b - a * a);
    }
    (f, g)
}

fn powell_singular(x: &[f64]) -> (f64, Vec<f64>) {
    let t = [
        x[0] + 10.0 * x[1],
        x[2] - x[3],
        x[1] - 2.0 * x[2],
        x[0] - x[3],
    ];
    let f = t[0].powi(2) + 5.0 * t[1].powi(2) + t[2].powi(4) + 10.0 * t[3].powi(4);
    let g = vec![
        2.0 * t[0] + 40.0 * t[3].powi(3),
        20.0 * t[0] + 4.0 * t[2].powi(3),
        10.0 * t[1] - 8.0 * t[2].powi(3),
        -10.0 * t[1] - 40.0 * t[3].powi(3),
    ];
    (f, g)
}

fn beale(x: &[f64]) -> (f64, Vec<f64>) {
    let (a, b) = (x[0], x[1]);
    let c = [1.5, 2.25, 2.625];
    let mut f = 0.0;
    let mut g = vec![0.0; 2];
    for (i, ci) in c.iter().enumerate() {
        let p = (i + 1) as i32;
        let r = ci - a * (1.0 - b.powi(p));
        f += r * r;
        g[0] += 2.0 * r * -(1.0 - b.powi(p));
        g[1] += 2.0 * r * a * p as f64 * b.powi(p - 1);
    }
    (f, g)
}

fn wood(x: &[f64]) -> (f64, Vec<f64>) {
    let (a, b, c, d) = (x[0], x[1], x[2], x[3]);
    let f = 100.0 * (b - a * a).powi(2)
        + (1.0 - a).powi(2)
        + 90.0 * (d - c * c).powi(2)
        + (1.0 - c).powi(2)
        + 10.0 * (b + d - 2.0).powi(2)
        + 0.1 * (b - d).powi(2);
    let g = vec![
        -400.0 * a * (b - a * a) - 2.0 * (1.0 - a),
        200.0 * (b - a * a) + 20.0 * (b + d - 2.0) + 0.2 * (b - d),
        -360.0 * c * (d - c * c) - 2.0 * (1.0 - c),
        180.0 * (d - c * c) + 20.0 * (b + d - 2.0) - 0.2 * (b - d),
    ];
    (f, g)
}

fn settings(gtol: f64) -> BfgsSettings {
    BfgsSettings::default()
        .with_gtol(gtol)
        .unwrap()
        .with_max_iterations(10_000)
}

#[test]
fn classic_functions_converge_to_their_minimisers() {
    let cases: Vec<(&str, &Fg, Vec<f64>, Vec<f64>)> = vec![
        ("rosenbrock", &rosenbrock, vec![-1.2, 1.0], vec![1.0, 1.0]),
        (
            "extended rosenbrock",
            &rosenbrock,
            [-1.2, 1.0].repeat(5),
            vec![1.0; 10],
        ),
        ("beale", &beale, vec![1.0, 1.0], vec![3.0, 0.5]),
        ("wood", &wood, vec![-3.0, -1.0, -3.0, -1.0], vec![1.0; 4]),
    ];
    for (name, fg, x0, xstar) in cases {
        let mut opt = Bfgs::new(x0, settings(1e-8)).unwrap();
        let mut last_f = f64::INFINITY;
        let stop = run(&mut opt, fg, 5000, &mut |o| {
            assert!(o.f() <= last_f, "{name}: f went up");
            last_f = o.f();
        });
        assert_eq!(stop, BfgsStop::Gradient, "{name}");
        for (a, b) in opt.x().iter().zip(&xstar) {
            assert!((a - b).abs() < 1e-6, "{name}: x = {:?}", opt.x());
        }
        assert!(
            opt.stats().iterations < 200,
            "{name}: {} iterations",
            opt.stats().iterations
        );
    }
}

#[test]
fn powell_singular_function_approaches_its_singular_minimum() {
    // The Hessian is singular at the minimiser 0, so convergence is only linear.
    let mut opt = Bfgs::new(vec![3.0, -1.0, 0.0, 1.0], settings(1e-10)).unwrap();
    run(&mut opt, &powell_singular, 5000, &mut |_| {});
    assert!(opt.f() < 1e-12, "f = {}", opt.f());
}

/// `f = 1/2 x'Ax - b'x` for an SPD `A`.
fn quadratic(a: DMatrix<f64>, b: DVector<f64>) -> impl Fn(&[f64]) -> (f64, Vec<f64>) {
    move |x: &[f64]| {
        let x = DVector::from_column_slice(x);
        let ax = &a * &x;
        (0.5 * x.dot(&ax) - b.dot(&x), (ax - &b).as_slice().to_vec())
    }
}

fn spd(n: usize, seed: u64) -> DMatrix<f64> {
    let mut rng = vestim::rng::Rng::seed_from_u64(seed);
    let m = DMatrix::from_fn(n, n, |_, _| rng.uniform(-1.0, 1.0));
    &m * m.transpose() + DMatrix::identity(n, n) * 0.5
}

#[test]
fn an_exact_line_search_on_a_quadratic_ends_within_n_plus_one_iterations() {
    // c2 = 1e-10 makes the Moré-Thuente search exact to working precision; on a quadratic
    // its cubic interpolation recovers the exact minimiser along the line.
    let exact = LineSearchSettings::default()
        .with_wolfe(1e-12, 1e-10)
        .unwrap();
    for (n, seed) in [(2, 1), (5, 2), (10, 3), (20, 4)] {
        let a = spd(n, seed);
        let b = DVector::from_fn(n, |i, _| (i as f64 * 0.7).sin());
        let fg = quadratic(a.clone(), b.clone());
        let g0 = DVector::from_vec(fg(&vec![0.0; n]).1).norm();
        let s = BfgsSettings::default()
            .with_gtol(1e-9 * g0)
            .unwrap()
            .with_max_iterations(10 * n)
            .with_line_search(exact);
        let mut opt = Bfgs::new(vec![0.0; n], s).unwrap();
        let stop = run(&mut opt, &fg, 100 * n, &mut |_| {});
        assert_eq!(stop, BfgsStop::Gradient, "n = {n}");
        assert!(
            opt.stats().iterations <= n + 1,
            "n = {n}: {} iterations",
            opt.stats().iterations
        );
        let xstar = a.cholesky().unwrap().solve(&b);
        for (x, y) in opt.x().iter().zip(xstar.iter()) {
            assert!((x - y).abs() < 1e-7 * (1.0 + y.abs()));
        }
    }
}

#[test]
fn the_initial_hessian_is_scaled_after_the_first_step() {
    // On f = c/2 |x|^2 the first pair gives y's / y'y = 1/c, so H becomes exactly (1/c) I and
    // stays there (the update keeps H y = s).
    let c = 250.0;
    let fg = move |x: &[f64]| {
        (
            0.5 * c * x.iter().map(|v| v * v).sum::<f64>(),
            x.iter().map(|v| c * v).collect(),
        )
    };
    let mut opt = Bfgs::new(vec![1.0, -2.0, 0.5], settings(1e-12)).unwrap();
    let mut seen = false;
    run(&mut opt, &fg, 100, &mut |o| {
        if o.stats().iterations == 1 {
            let h = o.inverse_hessian();
            for i in 0..3 {
                for j in 0..3 {
                    let expected = if i == j { 1.0 / c } else { 0.0 };
                    assert!((h[(i, j)] - expected).abs() < 1e-12 / c, "H = {h}");
                }
            }
            seen = true;
        }
    });
    assert!(seen);
}

#[test]
fn a_tiny_change_of_f_does_not_stop_the_run() {
    // f varies by 1e-14 over the whole path; only the gradient test may stop it.
    let fg = |x: &[f64]| {
        (
            1e-15 * (x[0] - 3.0).powi(2) + 7.0,
            vec![2e-15 * (x[0] - 3.0)],
        )
    };
    let mut opt = Bfgs::new(vec![0.0], settings(1e-22)).unwrap();
    let stop = run(&mut opt, &fg, 500, &mut |_| {});
    assert_eq!(stop, BfgsStop::Gradient);
    assert!((opt.x()[0] - 3.0).abs() < 1e-6, "x = {}", opt.x()[0]);
}

#[test]
fn a_wrong_gradient_ends_in_a_line_search_stop_not_a_loop() {
    // The gradient oracle points uphill, so no step along -H g lowers f.
    let fg = |x: &[f64]| {
        (
            (x[0] - 1.0).powi(2) + (x[1] + 1.0).powi(2),
            vec![-2.0 * (x[0] - 1.0), -2.0 * (x[1] + 1.0)],
        )
    };
    let mut opt = Bfgs::new(vec![0.0, 0.0], settings(1e-8)).unwrap();
    let stop = run(&mut opt, &fg, 1000, &mut |_| {});
    assert_eq!(stop, BfgsStop::LineSearch);
    assert_eq!(opt.x(), &[0.0, 0.0], "it must not accept an uphill step");
    assert!(
        opt.tell(0.0, &[0.0, 0.0]).is_err(),
        "a stopped optimiser refuses evaluations"
    );
}

#[test]
fn non_finite_values_are_handled() {
    // Overflow beyond |x| > 5: the line search retreats and the run still converges.
    let fg = |x: &[f64]| {
        if x[0].abs() > 5.0 {
            (f64::INFINITY, vec![f64::NAN])
        } else {
            ((x[0] - 2.0).powi(2), vec![2.0 * (x[0] - 2.0)])
        }
    };
    let mut opt = Bfgs::new(vec![-4.0], settings(1e-10)).unwrap();
    assert_eq!(run(&mut opt, &fg, 200, &mut |_| {}), BfgsStop::Gradient);
    assert!((opt.x()[0] - 2.0).abs() < 1e-9);
    let mut bad = Bfgs::new(vec![9.0], settings(1e-10)).unwrap();
    assert_eq!(
        run(&mut bad, &fg, 10, &mut |_| {}),
        BfgsStop::NonFiniteStart
    );
}

#[test]
fn limits_and_bad_tells_are_reported() {
    let mut opt = Bfgs::new(vec![-1.2, 1.0], settings(0.0).with_max_iterations(3)).unwrap();
    assert_eq!(
        run(&mut opt, &rosenbrock, 100, &mut |_| {}),
        BfgsStop::MaxIterations
    );
    assert_eq!(opt.stats().iterations, 3);
    let mut opt = Bfgs::new(vec![1.0, 2.0], BfgsSettings::default()).unwrap();
    assert!(opt.tell(1.0, &[1.0]).is_err());
    assert!(Bfgs::new(vec![], BfgsSettings::default()).is_err());
    assert!(BfgsSettings::default().with_gtol(-1.0).is_err());
    assert!(BfgsSettings::default().with_gtol(f64::NAN).is_err());
    assert!(BfgsSettings::default().with_curvature_eps(1.5).is_err());
}

fn is_spd(h: &DMatrix<f64>) -> bool {
    h.clone().cholesky().is_some()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// On random smooth non-convex functions `f = sum_i w_i (x_i - c_i)^2 + a sum_i cos(x_i)`
    /// plus a coupling term, the inverse Hessian stays exactly symmetric and positive definite
    /// after every iteration.
    #[test]
    fn the_inverse_hessian_stays_symmetric_positive_definite(
        n in 2usize..8,
        seed in 0u64..1000,
        amp in 0.0f64..3.0,
    ) {
        let mut rng = vestim::rng::Rng::seed_from_u64(seed);
        let w: Vec<f64> = (0..n).map(|_| rng.uniform(0.1, 10.0)).collect();
        let c: Vec<f64> = (0..n).map(|_| rng.uniform(-2.0, 2.0)).collect();
        let x0: Vec<f64> = (0..n).map(|_| rng.uniform(-3.0, 3.0)).collect();
        let fg = move |x: &[f64]| {
            let mut f = 0.0;
            let mut g = vec![0.0; x.len()];
            for i in 0..x.len() {
                f += w[i] * (x[i] - c[i]).powi(2) + amp * x[i].cos();
                g[i] += 2.0 * w[i] * (x[i] - c[i]) - amp * x[i].sin();
            }
            for i in 1..x.len() {
                f += 0.5 * (x[i] * x[i - 1]).powi(2);
                g[i] += x[i] * x[i - 1].powi(2);
                g[i - 1] += x[i - 1] * x[i].powi(2);
            }
            (f, g)
        };
        let mut opt = Bfgs::new(x0, settings(1e-9).with_max_iterations(300)).unwrap();
        let mut ok = true;
        run(&mut opt, &fg, 10_000, &mut |o| {
            let h = o.inverse_hessian();
            ok &= h == &h.transpose() && is_spd(h);
        });
        prop_assert!(ok);
    }

    /// Rosenbrock converges from random starting points.
    #[test]
    fn rosenbrock_converges_from_anywhere(x in -3.0f64..3.0, y in -3.0f64..3.0) {
        let mut opt = Bfgs::new(vec![x, y], settings(1e-9)).unwrap();
        let stop = run(&mut opt, &rosenbrock, 5000, &mut |_| {});
        prop_assert!(stop == BfgsStop::Gradient || stop == BfgsStop::LineSearch);
        prop_assert!((opt.x()[0] - 1.0).abs() < 1e-5 && (opt.x()[1] - 1.0).abs() < 1e-5,
            "x = {:?}, stop {:?}", opt.x(), stop);
    }
}
