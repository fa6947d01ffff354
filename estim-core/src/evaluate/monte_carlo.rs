//! The Monte-Carlo loop every scorecard user wrote: trials across cores,
//! each with its own seeded generator, merged into one [`Scorecard`] with
//! the same numbers however many threads ran them.

use super::Scorecard;
use crate::random::SplitMix64;
use crate::space::State;
use std::io::IsTerminal;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Runs Monte-Carlo trials of named filter variants and returns their
/// [`Scorecard`].
///
/// The caller writes one trial: simulate a scenario from the trial's
/// generator, run each variant on it, and show the scorecard what they
/// did (`estimate`, `innovation`, `time`, `failure`, by the variant's
/// index in the names given to [`MonteCarlo::run`]). The runner does the
/// rest: a generator per trial, seeded from the run's seed and the trial's
/// index, so a trial's draws do not depend on which thread ran it or in
/// what order; the trials spread over the machine's cores (scoped threads
/// of the standard library, a shared counter handing out trials); each
/// trial's scores on a card of its own, merged in trial order, so the
/// table is the same, to the bit, on one thread or many. On a terminal a
/// run that takes more than a second shows its progress on stderr.
///
/// Cost: the trials' own, divided by the threads, plus a scorecard merge
/// per trial (its length in steps).
///
/// ```
/// use estim_core::evaluate::{MonteCarlo, Scorecard};
/// use estim_core::random::SplitMix64;
/// use estim_core::{Belief, Error, Estimator, Kf, LinearModel, LinearSensor, Predict, Update, NO_INPUT};
/// use nalgebra::{Matrix1, Vector1};
///
/// // a constant hidden value, read with noise of variance 1: a Kalman filter
/// // against one that forgets (process noise 1e6: about the last reading)
/// let models = [0.0, 1e6].map(|q| LinearModel::without_control(Matrix1::new(1.0), Matrix1::new(q)).unwrap());
/// let sensor = LinearSensor::new(Matrix1::new(1.0), Matrix1::new(1.0)).unwrap();
/// let prior = Belief::new(Vector1::new(0.0), Matrix1::new(4.0)).unwrap();
/// let trial = |_: usize, rng: &mut SplitMix64, card: &mut Scorecard<Vector1<f64>>| -> Result<(), Error> {
///     let truth = prior.sample(rng)?;
///     let readings: Vec<Vector1<f64>> = (0..10).map(|_| truth + Vector1::new(rng.normal())).collect();
///     for (v, model) in models.iter().enumerate() {
///         let mut f = Kf::new(*prior.state(), *prior.covariance())?;
///         for (k, z) in readings.iter().enumerate() {
///             f.predict(model, &NO_INPUT, 1.0)?;
///             f.update(&sensor, z)?;
///             card.estimate(v, k, &truth, f.belief())?;
///         }
///     }
///     Ok(())
/// };
/// let card = MonteCarlo::new(200, 7).run(&["kf", "forgetful"], trial).unwrap();
/// let s = card.summary(0.95).unwrap();
/// assert_eq!(s[0].trials, 200);
/// assert!(s[0].rmse[0].1 < s[1].rmse[0].1); // the filter beats the last reading
/// // the same numbers on one thread
/// let again = MonteCarlo::new(200, 7).threads(1).run(&["kf", "forgetful"], trial).unwrap();
/// assert_eq!(again.summary(0.95).unwrap(), s);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MonteCarlo {
    trials: usize,
    seed: u64,
    threads: usize,
    progress: bool,
}

impl MonteCarlo {
    /// `trials` trials from `seed`, on every core, with progress on a
    /// terminal.
    pub fn new(trials: usize, seed: u64) -> Self {
        Self { trials, seed, threads: 0, progress: true }
    }

    /// At most `threads` threads (`0`: one per core, the default; `1`: the
    /// caller's thread only).
    pub fn threads(mut self, threads: usize) -> Self {
        self.threads = threads;
        self
    }

    /// Whether a long run on a terminal shows its progress on stderr.
    pub fn progress(mut self, progress: bool) -> Self {
        self.progress = progress;
        self
    }

    /// The generator trial `trial` of a run seeded `seed` draws from: the
    /// seed mixed with the trial's index by SplitMix64's own output
    /// function, so neighbouring trials get unrelated streams (seeding with
    /// `seed + trial` would make trial `k + 1`'s stream trial `k`'s shifted
    /// by one draw).
    pub fn generator(seed: u64, trial: usize) -> SplitMix64 {
        SplitMix64::new(seed ^ SplitMix64::new(trial as u64).next_u64())
    }

    /// Runs the trials of the variants named `methods`: `trial(index,
    /// generator, card)` for each index in `0..trials`, and the cards
    /// merged in index order.
    ///
    /// # Errors
    ///
    /// The error of the first trial (by index) that returned one; the
    /// other trials still run. (A variant's own failure is better counted
    /// on the card, [`Scorecard::failure`], and the trial carried on.)
    ///
    /// # Panics
    ///
    /// When a trial panics (after the other threads have stopped), as a
    /// loop written by hand would.
    pub fn run<S, E, F>(&self, methods: &[&str], trial: F) -> Result<Scorecard<S>, E>
    where
        S: State + Send,
        E: Send,
        F: Fn(usize, &mut SplitMix64, &mut Scorecard<S>) -> Result<(), E> + Sync,
    {
        let one = |i: usize| {
            let mut card = Scorecard::new(methods);
            trial(i, &mut Self::generator(self.seed, i), &mut card).map(|()| card)
        };
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let threads = if self.threads == 0 { cores } else { self.threads }.clamp(1, self.trials.max(1));
        let mut cards: Vec<Option<Result<Scorecard<S>, E>>> = Vec::new();
        cards.resize_with(self.trials, || None);
        if threads == 1 {
            for (i, card) in cards.iter_mut().enumerate() {
                *card = Some(one(i));
            }
        } else {
            let next = AtomicUsize::new(0);
            let done = AtomicUsize::new(0);
            let active = AtomicUsize::new(threads);
            let slots = Mutex::new(&mut cards);
            let panicked = std::thread::scope(|scope| {
                let workers: Vec<_> = (0..threads)
                    .map(|_| {
                        scope.spawn(|| {
                            // counted out however the worker ends (a
                            // panicking trial included), so the progress
                            // loop ends too
                            let _leaving = Leaving(&active);
                            loop {
                                let i = next.fetch_add(1, Ordering::Relaxed);
                                if i >= self.trials {
                                    break;
                                }
                                let card = one(i);
                                // the lock is held for the store only, where
                                // nothing panics: it is not poisoned
                                if let Ok(mut slots) = slots.lock() {
                                    slots[i] = Some(card);
                                }
                                done.fetch_add(1, Ordering::Relaxed);
                            }
                        })
                    })
                    .collect();
                if self.progress {
                    self.show_progress(&done, &active);
                }
                // joined here, so that a trial's own panic (its message),
                // not the scope's, is what the caller sees
                workers.into_iter().filter_map(|w| w.join().err()).next()
            });
            if let Some(payload) = panicked {
                std::panic::resume_unwind(payload);
            }
        }
        let mut total = Scorecard::new(methods);
        for card in cards.into_iter().flatten() {
            total.absorb(&card?);
        }
        Ok(total)
    }

    /// "trials k/N" on stderr, rewritten in place, while trials run; only
    /// on a terminal and once the run has taken a second.
    fn show_progress(&self, done: &AtomicUsize, active: &AtomicUsize) {
        let start = Instant::now();
        let mut shown = false;
        while active.load(Ordering::Relaxed) > 0 {
            let k = done.load(Ordering::Relaxed);
            if start.elapsed() > Duration::from_secs(1) && std::io::stderr().is_terminal() {
                eprint!("\rtrials {k}/{}", self.trials);
                shown = true;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        if shown {
            eprintln!("\rtrials {}/{}", self.trials, self.trials);
        }
    }
}

/// Counts a worker out when it ends.
struct Leaving<'a>(&'a AtomicUsize);

impl Drop for Leaving<'_> {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::Relaxed);
    }
}
