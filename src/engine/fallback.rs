//! An engine that falls back to another when its device fails.
//!
//! `--backend auto` trains on the GPU when there is one, but a GPU can fail mid-run: the
//! driver resets, memory runs out, the device is unplugged. [`FallbackEngine`] wraps the
//! primary engine; on the first [`EngineError::Device`] it builds the fallback engine (the
//! CPU engine), replays every sample set into it and evaluates the failed call again there.
//! The optimiser only sees a successful round, so a training run continues from the last
//! completed round instead of crashing; every later call goes to the fallback.
//!
//! The wrapper keeps a copy of each sample set it was given (to replay it), so the host holds
//! the samples twice while the primary engine is in use.

use super::{EngineError, Evaluation, GradientEngine, Request, Samples, SamplesId};

/// Builds the fallback engine when it is first needed.
pub type MakeEngine = Box<dyn FnOnce() -> Result<Box<dyn GradientEngine>, EngineError>>;

/// Receives the one-line notice of a switch.
pub type Notice = Box<dyn FnMut(&str)>;

/// A primary engine with a fallback for device failures. See the module documentation.
pub struct FallbackEngine {
    primary: Option<Box<dyn GradientEngine>>,
    primary_name: String,
    make_fallback: Option<MakeEngine>,
    fallback: Option<Box<dyn GradientEngine>>,
    /// Every sample set added, in order: the wrapper's id `k` is `samples[k]`.
    samples: Vec<Samples>,
    /// The active engine's id of each sample set.
    ids: Vec<SamplesId>,
    switched: Option<String>,
    on_switch: Option<Notice>,
}

impl FallbackEngine {
    /// Wraps `primary`; `make_fallback` is called once, on the first device failure.
    pub fn new(
        primary: Box<dyn GradientEngine>,
        make_fallback: impl FnOnce() -> Result<Box<dyn GradientEngine>, EngineError> + 'static,
    ) -> Self {
        Self {
            primary_name: primary.name(),
            primary: Some(primary),
            make_fallback: Some(Box::new(make_fallback)),
            fallback: None,
            samples: Vec::new(),
            ids: Vec::new(),
            switched: None,
            on_switch: None,
        }
    }

    /// Calls `notice` with a one-line explanation when the wrapper switches engines (the CLI
    /// prints it to stderr).
    pub fn on_switch(mut self, notice: impl FnMut(&str) + 'static) -> Self {
        self.on_switch = Some(Box::new(notice));
        self
    }

    /// Why the wrapper switched to the fallback engine, once it has.
    pub fn switched(&self) -> Option<&str> {
        self.switched.as_deref()
    }

    /// The engine calls go to now.
    fn active(&mut self) -> &mut dyn GradientEngine {
        match (&mut self.fallback, &mut self.primary) {
            (Some(f), _) => f.as_mut(),
            (None, Some(p)) => p.as_mut(),
            (None, None) => unreachable!("the primary is only dropped once the fallback exists"),
        }
    }

    /// Replaces the primary by the fallback after `reason`, replaying every sample set.
    fn switch(&mut self, reason: String) -> Result<(), EngineError> {
        let make = self.make_fallback.take().ok_or_else(|| {
            EngineError::Other(format!(
                "{} failed ({reason}) and no fallback engine is left",
                self.primary_name
            ))
        })?;
        let mut fallback = make()?;
        let mut ids = Vec::with_capacity(self.samples.len());
        for s in &self.samples {
            ids.push(fallback.add_samples(s)?);
        }
        let notice = format!(
            "{} failed: {reason}; continuing on {} from the last completed round",
            self.primary_name,
            fallback.name()
        );
        self.ids = ids;
        self.fallback = Some(fallback);
        self.primary = None;
        if let Some(f) = self.on_switch.as_mut() {
            f(&notice);
        }
        self.switched = Some(notice);
        Ok(())
    }

    fn translate<'a>(&self, requests: &[Request<'a>]) -> Result<Vec<Request<'a>>, EngineError> {
        requests
            .iter()
            .enumerate()
            .map(|(k, r)| {
                let id = self
                    .ids
                    .get(r.samples.0)
                    .copied()
                    .ok_or(EngineError::UnknownSamples {
                        request: k,
                        samples: r.samples,
                    })?;
                Ok(Request { samples: id, ..*r })
            })
            .collect()
    }
}

impl GradientEngine for FallbackEngine {
    fn name(&self) -> String {
        match (&self.fallback, &self.switched) {
            (Some(f), Some(why)) => format!("{} (fallback: {why})", f.name()),
            _ => format!(
                "{} (falls back to the CPU on a device error)",
                self.primary_name
            ),
        }
    }

    fn add_samples(&mut self, samples: &Samples) -> Result<SamplesId, EngineError> {
        let id = match self.active().add_samples(samples) {
            Ok(id) => id,
            Err(EngineError::Device(reason)) if self.fallback.is_none() => {
                // The replay below adds this set too.
                self.samples.push(samples.clone());
                if let Err(e) = self.switch(reason) {
                    self.samples.pop();
                    return Err(e);
                }
                return Ok(SamplesId(self.samples.len() - 1));
            }
            Err(e) => return Err(e),
        };
        self.samples.push(samples.clone());
        self.ids.push(id);
        Ok(SamplesId(self.samples.len() - 1))
    }

    fn predict(
        &mut self,
        layout: crate::nn::Layout,
        params: &[f64],
        x: &[f64],
    ) -> Result<Vec<f64>, EngineError> {
        match self.active().predict(layout, params, x) {
            Err(EngineError::Device(reason)) if self.fallback.is_none() => {
                self.switch(reason)?;
                self.active().predict(layout, params, x)
            }
            other => other,
        }
    }

    fn evaluate(&mut self, requests: &[Request<'_>]) -> Result<Vec<Evaluation>, EngineError> {
        let inner = self.translate(requests)?;
        match self.active().evaluate(&inner) {
            Err(EngineError::Device(reason)) if self.fallback.is_none() => {
                self.switch(reason)?;
                let inner = self.translate(requests)?;
                self.active().evaluate(&inner)
            }
            other => other,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::Layout;
    use std::cell::RefCell;
    use std::rc::Rc;

    /// The mean squared error and its gradient by a direct f64 loop over samples.
    struct Exact {
        sets: Vec<Samples>,
    }

    impl GradientEngine for Exact {
        fn name(&self) -> String {
            "exact".into()
        }
        fn add_samples(&mut self, s: &Samples) -> Result<SamplesId, EngineError> {
            self.sets.push(s.clone());
            Ok(SamplesId(self.sets.len() - 1))
        }
        fn evaluate(&mut self, requests: &[Request<'_>]) -> Result<Vec<Evaluation>, EngineError> {
            super::super::validate_requests(requests, |id| {
                self.sets.get(id.0).map(|s| s.inputs())
            })?;
            Ok(requests
                .iter()
                .map(|r| {
                    let (l, p, s) = (r.layout, r.params, &self.sets[r.samples.0]);
                    let n = s.len() as f64;
                    let mut ev = Evaluation {
                        loss: 0.0,
                        gradient: vec![0.0; if r.gradient { l.len() } else { 0 }],
                    };
                    for k in 0..s.len() {
                        let x = s.x_row(k);
                        let t: Vec<f64> = (0..l.hidden)
                            .map(|h| {
                                let a: f64 = (0..l.inputs).map(|i| p[l.w1_at(h, i)] * x[i]).sum();
                                (a + p[l.b1() + h]).tanh()
                            })
                            .collect();
                        let out =
                            p[l.b2()] + (0..l.hidden).map(|h| p[l.w2() + h] * t[h]).sum::<f64>();
                        let e = out - s.y()[k];
                        ev.loss += e * e / n;
                        if r.gradient {
                            let c = 2.0 * e / n;
                            let g = &mut ev.gradient;
                            g[l.b2()] += c;
                            for h in 0..l.hidden {
                                g[l.w2() + h] += c * t[h];
                                let d = c * p[l.w2() + h] * (1.0 - t[h] * t[h]);
                                g[l.b1() + h] += d;
                                for i in 0..l.inputs {
                                    g[l.w1_at(h, i)] += d * x[i];
                                }
                            }
                        }
                    }
                    ev
                })
                .collect())
        }
    }

    /// An exact engine that reports a device failure on call number `fail_at` (0-based,
    /// counting add_samples and evaluate) and on every call after it.
    struct Failing {
        inner: Exact,
        calls: usize,
        fail_at: usize,
    }

    impl Failing {
        fn tick(&mut self) -> Result<(), EngineError> {
            self.calls += 1;
            if self.calls > self.fail_at {
                Err(EngineError::Device("device lost (test)".into()))
            } else {
                Ok(())
            }
        }
    }

    impl GradientEngine for Failing {
        fn name(&self) -> String {
            "failing".into()
        }
        fn add_samples(&mut self, s: &Samples) -> Result<SamplesId, EngineError> {
            self.tick()?;
            // Offset the ids so that the wrapper must translate them.
            self.inner.add_samples(s).map(|id| SamplesId(id.0 + 100))
        }
        fn evaluate(&mut self, requests: &[Request<'_>]) -> Result<Vec<Evaluation>, EngineError> {
            self.tick()?;
            let inner: Vec<Request> = requests
                .iter()
                .map(|r| Request {
                    samples: SamplesId(r.samples.0 - 100),
                    ..*r
                })
                .collect();
            self.inner.evaluate(&inner)
        }
    }

    fn wrapped(fail_at: usize) -> FallbackEngine {
        FallbackEngine::new(
            Box::new(Failing {
                inner: Exact { sets: Vec::new() },
                calls: 0,
                fail_at,
            }),
            || Ok(Box::new(Exact { sets: Vec::new() }) as Box<dyn GradientEngine>),
        )
    }

    fn data(shift: f64) -> Samples {
        let x: Vec<f64> = (0..14).map(|k| (k as f64 * 0.37 + shift).sin()).collect();
        let y: Vec<f64> = (0..7).map(|k| (k as f64 * 0.5 - shift).cos()).collect();
        Samples::new(2, x, y).unwrap()
    }

    #[test]
    fn a_device_failure_mid_run_repeats_the_round_on_the_fallback() {
        let layout = Layout::new(2, 3).unwrap();
        let p: Vec<f64> = (0..layout.len()).map(|k| 0.1 * k as f64 - 0.4).collect();
        let mut exact = Exact { sets: Vec::new() };
        let mut engine = wrapped(3); // two add_samples and one evaluate succeed
        let notices = Rc::new(RefCell::new(Vec::new()));
        let sink = Rc::clone(&notices);
        engine = engine.on_switch(move |m| sink.borrow_mut().push(m.to_string()));
        let a = engine.add_samples(&data(0.0)).unwrap();
        let b = engine.add_samples(&data(1.0)).unwrap();
        assert_eq!((a, b), (SamplesId(0), SamplesId(1)));
        exact.add_samples(&data(0.0)).unwrap();
        exact.add_samples(&data(1.0)).unwrap();
        let req = |s| Request {
            layout,
            samples: s,
            params: &p,
            gradient: true,
        };
        let round = [req(b), req(a)];
        let want = exact.evaluate(&round).unwrap();
        assert_eq!(engine.evaluate(&round).unwrap(), want);
        assert!(engine.switched().is_none());
        // The primary fails now: the same round comes back from the fallback, once.
        assert_eq!(engine.evaluate(&round).unwrap(), want);
        let why = engine.switched().expect("switched").to_string();
        assert!(
            why.contains("device lost (test)") && why.contains("exact"),
            "{why}"
        );
        assert_eq!(notices.borrow().as_slice(), std::slice::from_ref(&why));
        assert!(engine.name().starts_with("exact"));
        // Later rounds and sets go to the fallback with the same ids.
        let c = engine.add_samples(&data(2.0)).unwrap();
        assert_eq!(c, SamplesId(2));
        exact.add_samples(&data(2.0)).unwrap();
        let round = [req(c), req(a)];
        assert_eq!(
            engine.evaluate(&round).unwrap(),
            exact.evaluate(&round).unwrap()
        );
        assert_eq!(notices.borrow().len(), 1);
    }

    #[test]
    fn a_failure_while_adding_samples_switches_and_keeps_the_set() {
        let layout = Layout::new(2, 2).unwrap();
        let p = vec![0.3; layout.len()];
        let mut engine = wrapped(1);
        let a = engine.add_samples(&data(0.0)).unwrap();
        let b = engine.add_samples(&data(1.0)).unwrap(); // fails on the primary
        assert!(engine.switched().is_some());
        let mut exact = Exact { sets: Vec::new() };
        exact.add_samples(&data(0.0)).unwrap();
        exact.add_samples(&data(1.0)).unwrap();
        let round = [Request {
            layout,
            samples: b,
            params: &p,
            gradient: false,
        }];
        assert_eq!(
            engine.evaluate(&round).unwrap(),
            exact.evaluate(&round).unwrap()
        );
        assert_eq!((a, b), (SamplesId(0), SamplesId(1)));
    }

    #[test]
    fn errors_that_are_not_device_failures_pass_through() {
        let layout = Layout::new(2, 2).unwrap();
        let p = vec![0.3; layout.len() - 1];
        let mut engine = wrapped(10);
        let a = engine.add_samples(&data(0.0)).unwrap();
        let bad = [Request {
            layout,
            samples: a,
            params: &p,
            gradient: true,
        }];
        assert!(matches!(
            engine.evaluate(&bad),
            Err(EngineError::ParamLength { .. })
        ));
        let unknown = [Request {
            samples: SamplesId(7),
            ..bad[0]
        }];
        assert!(matches!(
            engine.evaluate(&unknown),
            Err(EngineError::UnknownSamples { request: 0, .. })
        ));
        assert!(engine.switched().is_none());
    }

    #[test]
    fn a_fallback_that_cannot_start_reports_both_failures() {
        let mut engine = FallbackEngine::new(
            Box::new(Failing {
                inner: Exact { sets: Vec::new() },
                calls: 0,
                fail_at: 0,
            }),
            || Err(EngineError::Other("no CPU engine (test)".into())),
        );
        let e = engine.add_samples(&data(0.0)).unwrap_err().to_string();
        assert!(e.contains("no CPU engine (test)"), "{e}");
        // Nothing is left to fall back to: later device failures say so.
        let e = engine.add_samples(&data(0.0)).unwrap_err().to_string();
        assert!(e.contains("no fallback engine is left"), "{e}");
    }
}
