//! The lock-step driver: every job (one network's optimiser, with its validation checks) says
//! which evaluations it needs this round; the driver gathers all of them into one
//! [`GradientEngine::evaluate`] call and hands each job its results. Finished jobs ask for
//! nothing and so drop out of the batch.
//!
//! Because an engine evaluates each request on its own (the trait's contract), a job's
//! results do not depend on which other jobs share its rounds: a network trained in a batch
//! follows exactly the path it follows alone.

use crate::engine::{EngineError, Evaluation, GradientEngine, Request};
use rayon::prelude::*;

/// One participant of the lock-step driver. Jobs receive their results in parallel (each
/// job's update, e.g. a BFGS step, depends on its own results only, so this is deterministic).
pub trait Job: Send {
    /// Appends the evaluations this job needs in this round (none when it is finished).
    fn requests<'a>(&'a self, out: &mut Vec<Request<'a>>);

    /// Takes the evaluations of the requests it appended in the same round, in order.
    fn receive(&mut self, evaluations: Vec<Evaluation>);

    /// Whether the job wants no more evaluations.
    fn is_finished(&self) -> bool;
}

/// Runs one round: gathers the requests of every unfinished job, evaluates them in one engine
/// call and distributes the results. Returns the number of jobs that took part (0: all
/// finished, nothing was evaluated). On an engine error no job has changed, so the round can be
/// repeated, on another engine if need be.
pub fn round<J: Job>(
    engine: &mut dyn GradientEngine,
    jobs: &mut [J],
) -> Result<usize, EngineError> {
    let mut counts = Vec::with_capacity(jobs.len());
    let evaluations = {
        let mut requests = Vec::new();
        for job in jobs.iter() {
            let before = requests.len();
            if !job.is_finished() {
                job.requests(&mut requests);
            }
            counts.push(requests.len() - before);
        }
        if requests.is_empty() {
            return Ok(0);
        }
        let evaluations = engine.evaluate(&requests)?;
        check_shapes(engine, &requests, &evaluations)?;
        evaluations
    };
    let mut it = evaluations.into_iter();
    let per_job: Vec<Vec<Evaluation>> = counts
        .iter()
        .map(|&c| it.by_ref().take(c).collect())
        .collect();
    let active = counts.iter().filter(|&&c| c > 0).count();
    let deliver = |(job, evaluations): (&mut J, Vec<Evaluation>)| {
        if !evaluations.is_empty() {
            job.receive(evaluations);
        }
    };
    if active > 1 {
        jobs.par_iter_mut().zip(per_job).for_each(deliver);
    } else {
        // One job (a single network, or the last of a batch) gains nothing from the thread
        // pool but pays for the hand-over to it and back, once per round.
        jobs.iter_mut().zip(per_job).for_each(deliver);
    }
    Ok(active)
}

/// An engine that breaks the trait's contract is reported, not trusted.
fn check_shapes(
    engine: &dyn GradientEngine,
    requests: &[Request<'_>],
    evaluations: &[Evaluation],
) -> Result<(), EngineError> {
    if evaluations.len() != requests.len() {
        return Err(EngineError::Other(format!(
            "engine {} returned {} results for {} requests",
            engine.name(),
            evaluations.len(),
            requests.len()
        )));
    }
    for (k, (r, e)) in requests.iter().zip(evaluations).enumerate() {
        if r.gradient && e.gradient.len() != r.layout.len() {
            return Err(EngineError::Other(format!(
                "engine {} returned a gradient of {} values for request {k}, which needs {}",
                engine.name(),
                e.gradient.len(),
                r.layout.len()
            )));
        }
    }
    Ok(())
}
