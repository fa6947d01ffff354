//! Data association: which landmark of the map each reading of a scan is
//! of, or none. Nearest neighbour takes each reading on its own; JCBB takes
//! the scan's readings together, so that a pairing that fits alone but not
//! with the others is refused.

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
    /// The probability of JCBB's joint chi-square test.
    pub joint_probability: f64,
    /// The fewest sightings a landmark needs to stay, once on probation.
    pub min_sightings: u32,
    /// The scans a new landmark has to gather `min_sightings`.
    pub probation: u64,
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

/// JCBB over the readings' individually compatible fits. `joint_passes`
/// says whether a hypothesis (a place or none per reading) passes the joint
/// test and gives its joint NIS.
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
    let mut search =
        Search { candidates: &candidates, best: vec![None; fits.len()], best_pairs: 0, best_nis: f64::INFINITY };
    let mut hypothesis = Vec::with_capacity(fits.len());
    search.descend(&mut hypothesis, 0.0, joint);
    search.best
}

struct Search<'a> {
    candidates: &'a [Vec<usize>],
    best: Vec<Option<usize>>,
    best_pairs: usize,
    best_nis: f64,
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
            hypothesis.push(Some(place));
            if let Some(joint_nis) = joint(hypothesis) {
                self.descend(hypothesis, joint_nis, joint);
            }
            hypothesis.pop();
        }
        // the star branch (reading i paired with nothing) while it can
        // still match the best: pairs so far plus every reading left
        if pairs + (self.candidates.len() - i - 1) >= self.best_pairs {
            hypothesis.push(None);
            self.descend(hypothesis, nis, joint);
            hypothesis.pop();
        }
    }
}
