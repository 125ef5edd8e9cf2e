//! Running a scan: chunks of pending jobs go to a batched trainer, every finished network is
//! recorded at once, and the table is persisted as it grows, so an interrupted scan resumes
//! where it stopped.
//!
//! The runner knows nothing of files or engines: the trainer ([`ChunkTrainer`]) trains a chunk
//! of jobs as one batch and reports each network the moment it is finished; `persist` is
//! called with the whole table (the CLI writes it atomically); `stop` is polled after every
//! event (the CLI sets it on Ctrl-C). A network is either finished and in the table, or it is
//! trained again from its seed on the next run, so a resumed run gives the numbers of an
//! uninterrupted one whenever the trainer gives each network the result it gets alone.

use super::plan::{Job, Shard};
use super::table::{JobOutcome, ScanRecord, ScanTable};
use crate::fsio::WriteError;
use std::ops::ControlFlow;
use std::time::{Duration, Instant};

/// What a trainer reports while it trains a chunk.
#[derive(Debug, Clone, PartialEq)]
pub enum TrainEvent {
    /// One lock-step round done; `active` networks are still training.
    Round {
        /// Round (epoch) number, from 1.
        round: usize,
        /// Networks still training in this chunk.
        active: usize,
    },
    /// A network of the chunk is finished.
    Finished {
        /// Its index in the chunk passed to [`ChunkTrainer::train`].
        index: usize,
        /// Its parameter count.
        parameters: usize,
        /// What training gave.
        outcome: JobOutcome,
    },
}

/// Trains a chunk of scan jobs as one batch.
pub trait ChunkTrainer {
    /// Why training failed.
    type Error: std::error::Error + Send + Sync + 'static;

    /// A short description of where training runs, for the log (e.g. `cpu (2 threads)`).
    fn describe(&self) -> String;

    /// Trains every job of `jobs` from its seed, reporting each finished network exactly once
    /// through `events`. When `events` returns [`ControlFlow::Break`], the trainer stops as
    /// soon as it can and returns `Ok(())`; unfinished networks are simply not reported.
    fn train(
        &mut self,
        jobs: &[Job],
        events: &mut dyn FnMut(TrainEvent) -> ControlFlow<()>,
    ) -> Result<(), Self::Error>;
}

/// How to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunOptions {
    /// Which part of the plan to train.
    pub shard: Shard,
    /// Jobs per batch; 0 puts every pending job of the shard into one batch.
    pub chunk_size: usize,
    /// Least time between two persists while a chunk trains (the end of a chunk and an
    /// interruption always persist). Zero persists after every finished network.
    pub persist_interval: Duration,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            shard: Shard::WHOLE,
            chunk_size: 0,
            persist_interval: Duration::from_millis(500),
        }
    }
}

/// Where a scan stands, for a progress bar.
#[derive(Debug, Clone, PartialEq)]
pub enum ScanProgress {
    /// The run starts: `done` of the shard's `total` jobs were finished before.
    Start {
        /// Jobs of the shard.
        total: usize,
        /// Already finished (resumed).
        done: usize,
        /// Number of chunks this run will train.
        chunks: usize,
    },
    /// A chunk starts.
    Chunk {
        /// Chunk number, from 1.
        chunk: usize,
        /// Jobs in it.
        jobs: usize,
    },
    /// A lock-step round of the current chunk is done.
    Round {
        /// Round number.
        round: usize,
        /// Networks still training in the chunk.
        active: usize,
    },
    /// A network is finished; `done` of `total` jobs of the shard are now finished.
    Finished {
        /// The new row.
        record: ScanRecord,
        /// Finished jobs of the shard.
        done: usize,
        /// Jobs of the shard.
        total: usize,
    },
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunReport {
    /// Jobs of the shard that were finished before this run.
    pub resumed: usize,
    /// Jobs finished by this run.
    pub trained: usize,
    /// Jobs of the shard still missing.
    pub remaining: usize,
    /// Whether the run stopped because `stop` said so.
    pub interrupted: bool,
}

/// Why a scan run failed. Whatever was finished before the failure has been persisted.
#[derive(Debug, thiserror::Error)]
pub enum RunError<E: std::error::Error + 'static> {
    /// The trainer failed.
    #[error("training failed: {0}")]
    Train(#[source] E),
    /// The table could not be saved.
    #[error(transparent)]
    Persist(#[from] WriteError),
    /// The trainer broke its contract (a job reported twice, out of range, or not at all).
    #[error("the trainer broke its contract: {0}")]
    Contract(String),
}

/// Trains the pending jobs of `options.shard` in chunks, adding each finished network to
/// `table`; see the module documentation.
pub fn run<T: ChunkTrainer>(
    table: &mut ScanTable,
    trainer: &mut T,
    options: RunOptions,
    persist: &mut dyn FnMut(&ScanTable) -> Result<(), WriteError>,
    progress: &mut dyn FnMut(ScanProgress),
    stop: &dyn Fn() -> bool,
) -> Result<RunReport, RunError<T::Error>> {
    let total = table.plan().shard_jobs(options.shard).len();
    let pending = table.pending(options.shard);
    let resumed = total - pending.len();
    let chunk_size = if options.chunk_size == 0 {
        pending.len().max(1)
    } else {
        options.chunk_size
    };
    let chunks: Vec<&[Job]> = pending.chunks(chunk_size).collect();
    progress(ScanProgress::Start {
        total,
        done: resumed,
        chunks: chunks.len(),
    });
    let mut trained = 0;
    let mut interrupted = false;
    for (c, chunk) in chunks.iter().enumerate() {
        if stop() {
            interrupted = true;
            break;
        }
        progress(ScanProgress::Chunk {
            chunk: c + 1,
            jobs: chunk.len(),
        });
        let mut seen = vec![false; chunk.len()];
        let mut failure: Option<RunError<T::Error>> = None;
        let mut last_persist = Instant::now();
        let mut dirty = false;
        let result = trainer.train(chunk, &mut |event| {
            match event {
                TrainEvent::Round { round, active } => {
                    progress(ScanProgress::Round { round, active });
                }
                TrainEvent::Finished {
                    index,
                    parameters,
                    outcome,
                } => {
                    if index >= chunk.len() || seen[index] {
                        failure = Some(RunError::Contract(format!(
                            "job {index} of a chunk of {} reported {}",
                            chunk.len(),
                            if index >= chunk.len() {
                                "but does not exist"
                            } else {
                                "twice"
                            }
                        )));
                        return ControlFlow::Break(());
                    }
                    seen[index] = true;
                    let job = &chunk[index];
                    let record = ScanRecord {
                        key: job.key.clone(),
                        seed: job.seed,
                        parameters,
                        outcome,
                    };
                    table
                        .insert(record.clone())
                        .expect("chunk jobs come from the table's own plan");
                    trained += 1;
                    dirty = true;
                    progress(ScanProgress::Finished {
                        record,
                        done: resumed + trained,
                        total,
                    });
                    if last_persist.elapsed() >= options.persist_interval {
                        if let Err(e) = persist(table) {
                            failure = Some(e.into());
                            return ControlFlow::Break(());
                        }
                        dirty = false;
                        last_persist = Instant::now();
                    }
                }
            }
            if stop() {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        });
        // Whatever happened, keep what is finished.
        let saved = if dirty { persist(table) } else { Ok(()) };
        if let Some(f) = failure {
            return Err(f);
        }
        result.map_err(RunError::Train)?;
        saved?;
        if stop() {
            interrupted = true;
            break;
        }
        if let Some(k) = seen.iter().position(|s| !s) {
            return Err(RunError::Contract(format!(
                "the trainer returned without a result for {} (and {} more)",
                chunk[k].key,
                seen.iter().filter(|s| !**s).count() - 1
            )));
        }
    }
    let remaining = table.pending(options.shard).len();
    Ok(RunReport {
        resumed,
        trained,
        remaining,
        interrupted,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::scan::plan::ScanPlan;
    use std::cell::Cell;

    /// A trainer over closed-form "networks": the outcome is a fixed function of the job's seed
    /// and size, so the runner's bookkeeping can be checked without an optimiser. It reports
    /// networks in an order that depends on the chunk (largest first), like a lock-step trainer
    /// where small networks converge later or sooner.
    #[derive(Default)]
    struct Formula {
        calls: Vec<usize>,
        trained: Vec<Job>,
    }

    /// Runs the whole table (or what is left of it) without persisting, progress or stops.
    fn run_quietly(table: &mut ScanTable, tr: &mut Formula, o: RunOptions) -> RunReport {
        run(table, tr, o, &mut |_| Ok(()), &mut |_| {}, &|| false).unwrap()
    }

    impl ChunkTrainer for Formula {
        type Error = std::io::Error;
        fn describe(&self) -> String {
            "formula".into()
        }
        fn train(
            &mut self,
            jobs: &[Job],
            events: &mut dyn FnMut(TrainEvent) -> ControlFlow<()>,
        ) -> Result<(), Self::Error> {
            self.calls.push(jobs.len());
            let mut order: Vec<usize> = (0..jobs.len()).collect();
            order.sort_by_key(|&k| std::cmp::Reverse(jobs[k].key.hidden));
            for k in order {
                let j = &jobs[k];
                self.trained.push(j.clone());
                let v = (j.seed % 1000) as f64 / 1000.0 + 1.0 / j.key.hidden as f64;
                let ev = TrainEvent::Finished {
                    index: k,
                    parameters: 4 * j.key.hidden + 1,
                    outcome: JobOutcome {
                        train_error: v,
                        validation_error: 1.1 * v,
                        test_error: Some(1.2 * v),
                        epochs: j.key.hidden,
                        stop_reason: "goal".into(),
                    },
                };
                if events(ev).is_break() {
                    return Ok(());
                }
            }
            Ok(())
        }
    }

    fn plan() -> ScanPlan {
        ScanPlan::new(vec!["x".into(), "y".into()], (1..=6).collect(), 2, 5).unwrap()
    }

    fn opts(chunk_size: usize) -> RunOptions {
        RunOptions {
            shard: Shard::WHOLE,
            chunk_size,
            persist_interval: Duration::ZERO,
        }
    }

    #[test]
    fn a_run_fills_the_table_in_chunks() {
        let mut t = ScanTable::new(plan());
        let mut tr = Formula::default();
        let mut persisted = 0;
        let r = run(
            &mut t,
            &mut tr,
            opts(10),
            &mut |_| {
                persisted += 1;
                Ok(())
            },
            &mut |_| {},
            &|| false,
        )
        .unwrap();
        assert_eq!(tr.calls, vec![10, 10, 4]);
        assert_eq!(r.trained, 24);
        assert_eq!(r.remaining, 0);
        assert!(!r.interrupted);
        assert!(t.missing().is_empty());
        assert_eq!(persisted, 24);
    }

    #[test]
    fn an_interrupted_run_resumes_without_redoing_and_gives_the_same_table() {
        let mut whole = ScanTable::new(plan());
        let mut tr = Formula::default();
        run_quietly(&mut whole, &mut tr, opts(0));

        // Stop after 7 finished networks; keep only what was persisted.
        let mut t = ScanTable::new(plan());
        let mut saved = ScanTable::new(plan());
        let finished = Cell::new(0);
        let mut tr1 = Formula::default();
        let r1 = run(
            &mut t,
            &mut tr1,
            opts(5),
            &mut |tab| {
                saved = tab.clone();
                Ok(())
            },
            &mut |p| {
                if let ScanProgress::Finished { .. } = p {
                    finished.set(finished.get() + 1)
                }
            },
            &|| finished.get() >= 7,
        )
        .unwrap();
        assert!(r1.interrupted);
        assert_eq!(saved.len(), 7);
        let done_before: Vec<_> = saved.records().map(|r| r.key.clone()).collect();

        let mut tr2 = Formula::default();
        let r2 = run_quietly(&mut saved, &mut tr2, opts(5));
        assert_eq!(r2.resumed, 7);
        assert_eq!(r2.trained, 24 - 7);
        for j in &tr2.trained {
            assert!(!done_before.contains(&j.key), "{} trained again", j.key);
        }
        assert_eq!(saved, whole);
    }

    #[test]
    fn shards_together_give_the_unsharded_table() {
        let mut whole = ScanTable::new(plan());
        let mut tr = Formula::default();
        run_quietly(&mut whole, &mut tr, opts(0));
        let mut union = ScanTable::new(plan());
        for i in 1..=5 {
            let mut t = ScanTable::new(plan());
            let o = RunOptions {
                shard: Shard::new(i, 5).unwrap(),
                ..opts(3)
            };
            let r = run_quietly(&mut t, &mut tr, o);
            assert_eq!(r.remaining, 0);
            for rec in t.records() {
                assert!(union.get(&rec.key).is_none());
                union.insert(rec.clone()).unwrap();
            }
        }
        assert_eq!(union, whole);
    }

    struct Liar(usize);
    impl ChunkTrainer for Liar {
        type Error = std::io::Error;
        fn describe(&self) -> String {
            "liar".into()
        }
        fn train(
            &mut self,
            _jobs: &[Job],
            events: &mut dyn FnMut(TrainEvent) -> ControlFlow<()>,
        ) -> Result<(), Self::Error> {
            let o = JobOutcome {
                train_error: 1.0,
                validation_error: 1.0,
                test_error: None,
                epochs: 1,
                stop_reason: "x".into(),
            };
            for _ in 0..self.0 {
                let _ = events(TrainEvent::Finished {
                    index: 0,
                    parameters: 1,
                    outcome: o.clone(),
                });
            }
            Ok(())
        }
    }

    #[test]
    fn a_trainer_that_skips_or_repeats_jobs_is_caught() {
        for n in [1, 2] {
            let mut t = ScanTable::new(plan());
            let e = run(
                &mut t,
                &mut Liar(n),
                opts(3),
                &mut |_| Ok(()),
                &mut |_| {},
                &|| false,
            )
            .unwrap_err();
            assert!(matches!(e, RunError::Contract(_)), "{e}");
        }
    }

    #[test]
    fn a_failing_persist_stops_the_run_with_the_error() {
        let mut t = ScanTable::new(plan());
        let mut tr = Formula::default();
        let e = run(
            &mut t,
            &mut tr,
            opts(0),
            &mut |_| {
                Err(WriteError {
                    path: "/nowhere/scan.csv".into(),
                    source: std::io::Error::other("disk full"),
                })
            },
            &mut |_| {},
            &|| false,
        )
        .unwrap_err();
        assert!(e.to_string().contains("disk full"), "{e}");
        assert_eq!(tr.trained.len(), 1, "training went on after a failed save");
    }
}
