//! Data association: which landmark of the map each reading of a scan is
//! of, or none. Nearest neighbour takes each reading on its own; JCBB takes
//! the scan's readings together, so that a pairing that fits alone but not
//! with the others is refused.

use estim_core::Error;
use serde::{Deserialize, Serialize};

/// How the readings of a scan are paired with landmarks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Association {
    /// Each reading alone: the landmark of least `NIS + ln det S` among
    /// those inside the pairing gate (Bailey's simulator's rule); two
    /// readings may take the same landmark.
    NearestNeighbour,
    /// Joint compatibility branch and bound (Neira and Tardós, IEEE T-RA
    /// 17(6), 2001): the largest set of pairings, each landmark used once,
    /// whose stacked innovation passes a chi-square test on all of them
    /// together; among sets of that size, the least joint NIS.
    Jcbb,
}

/// The gates of association and of making landmarks, on the NIS of a
/// reading against a landmark (2 degrees of freedom in the plane).
///
/// A reading is paired only inside `pair`; one that pairs with nothing
/// makes a new landmark only if it is outside `augment` for every landmark
/// of the map, and is ignored in between (as Tim Bailey's simulator's
/// `GATE_REJECT` and `GATE_AUGMENT`, there 4 and 25). Landmarks seen fewer
/// than `min_sightings` times once `probation` scans have passed since they
/// were made are pruned (0, the default, prunes nothing).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gates {
    /// The NIS below which a reading may pair with a landmark.
    pub pair: f64,
    /// The NIS above which (against every landmark) a reading makes one.
    pub augment: f64,
    /// The probability of JCBB's joint chi-square test. The test is never
    /// tighter than the pairing gate: with `pair` above the quantile of
    /// this probability, the pairing gate's own probability is taken, so
    /// that a pairing inside the gate also passes the joint test alone (as
    /// nearest neighbour takes it), and JCBB does not refuse what the
    /// gates let neither pair nor make a landmark.
    pub joint_probability: f64,
    /// The fewest sightings a landmark needs to stay, once on probation.
    pub min_sightings: u32,
    /// The scans a new landmark has to gather `min_sightings`.
    pub probation: u64,
}

impl Gates {
    /// Checks the gates: `pair` and `augment` finite and positive,
    /// `augment` not below `pair`, `joint_probability` in (0, 1).
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] naming the first that is not.
    pub fn check(&self) -> Result<(), Error> {
        let bad = |what, value, expected| Err(Error::InvalidParameter { what, value, expected });
        if !(self.pair > 0.0 && self.pair.is_finite()) {
            return bad("pairing gate", self.pair, "finite and positive");
        }
        if !(self.augment >= self.pair && self.augment.is_finite()) {
            return bad("augmentation gate", self.augment, "finite and not below the pairing gate");
        }
        if !(self.joint_probability > 0.0 && self.joint_probability < 1.0) {
            return bad("joint compatibility probability", self.joint_probability, "in (0, 1)");
        }
        Ok(())
    }
}

impl Default for Gates {
    /// Bailey's gates (4 and 25), JCBB at 99 %, no pruning.
    fn default() -> Self {
        Self { pair: 4.0, augment: 25.0, joint_probability: 0.99, min_sightings: 0, probation: 0 }
    }
}

/// One reading against one landmark: what the association needs of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Fit {
    /// The landmark's place in the filter.
    pub place: usize,
    /// `yᵀ S⁻¹ y`.
    pub nis: f64,
    /// `NIS + ln det S`: the negative log-likelihood up to a constant.
    pub score: f64,
}

/// Nearest neighbour: for each reading, the place of its best fit inside
/// the pairing gate, if any.
pub(crate) fn nearest_neighbour(fits: &[Vec<Fit>], pair: f64) -> Vec<Option<usize>> {
    fits.iter()
        .map(|fits| fits.iter().filter(|f| f.nis < pair).min_by(|a, b| a.score.total_cmp(&b.score)).map(|f| f.place))
        .collect()
}

/// How many joint tests one scan's JCBB may make before it keeps the best
/// hypothesis found so far.
pub const JCBB_BUDGET: usize = 20_000;

/// JCBB over the readings' individually compatible fits. `joint` says
/// whether a hypothesis (a place or none per reading) passes the joint test
/// and gives its joint NIS.
///
/// Branch and bound on two things: a branch that cannot reach the best
/// number of pairings is cut (Neira and Tardós's bound), and so is one that
/// can only tie it with a joint NIS already no lower than the best's (the
/// joint NIS of a hypothesis never falls as pairs are added: each adds a
/// Schur complement's quadratic form). Candidates are tried in order of
/// their own NIS, so good hypotheses come first. After [`JCBB_BUDGET`]
/// joint tests the search stops with the best it has.
pub(crate) fn jcbb(
    fits: &[Vec<Fit>],
    pair: f64,
    joint: &mut dyn FnMut(&[Option<usize>]) -> Option<f64>,
) -> Vec<Option<usize>> {
    let candidates: Vec<Vec<usize>> = fits
        .iter()
        .map(|fits| {
            let mut c: Vec<&Fit> = fits.iter().filter(|f| f.nis < pair).collect();
            c.sort_by(|a, b| a.nis.total_cmp(&b.nis));
            c.into_iter().map(|f| f.place).collect()
        })
        .collect();
    let mut search = Search {
        candidates: &candidates,
        best: vec![None; fits.len()],
        best_pairs: 0,
        best_nis: f64::INFINITY,
        budget: JCBB_BUDGET,
    };
    let mut hypothesis = Vec::with_capacity(fits.len());
    search.descend(&mut hypothesis, 0.0, joint);
    search.best
}

struct Search<'a> {
    candidates: &'a [Vec<usize>],
    best: Vec<Option<usize>>,
    best_pairs: usize,
    best_nis: f64,
    budget: usize,
}

impl Search<'_> {
    fn descend(
        &mut self,
        hypothesis: &mut Vec<Option<usize>>,
        nis: f64,
        joint: &mut dyn FnMut(&[Option<usize>]) -> Option<f64>,
    ) {
        let i = hypothesis.len();
        let pairs = hypothesis.iter().flatten().count();
        let potential = pairs + (self.candidates.len() - i);
        if potential < self.best_pairs || (potential == self.best_pairs && nis >= self.best_nis) {
            return;
        }
        if i == self.candidates.len() {
            if pairs > self.best_pairs || (pairs == self.best_pairs && pairs > 0 && nis < self.best_nis) {
                self.best = hypothesis.clone();
                self.best_pairs = pairs;
                self.best_nis = nis;
            }
            return;
        }
        for &place in &self.candidates[i] {
            if hypothesis.contains(&Some(place)) {
                continue;
            }
            if self.budget == 0 {
                break;
            }
            self.budget -= 1;
            hypothesis.push(Some(place));
            if let Some(joint_nis) = joint(hypothesis) {
                self.descend(hypothesis, joint_nis, joint);
            }
            hypothesis.pop();
        }
        // the star branch (reading i paired with nothing), bounded at the
        // next node
        {
            hypothesis.push(None);
            self.descend(hypothesis, nis, joint);
            hypothesis.pop();
        }
    }
}
