//! [`Slam`]: a growing filter with landmark ids, scans of readings paired
//! by nearest neighbour or JCBB, new landmarks made behind two gates, and
//! pruning of landmarks seen too rarely.

use crate::association::{Association, Fit, Gates, jcbb, nearest_neighbour};
use estim_core::chi_square::{chi_square_cdf, chi_square_quantile};
use estim_core::growing::{CompressedEkf, GrowingEkf, InverseMeasurement};
use estim_core::jacobian::measurement_jacobian;
use estim_core::space::Joint;
use estim_core::{Error, Fused, Jacobian, Ldl, Measurement, Process, State};
use nalgebra::{Const, DMatrix, DVector, SMatrix, SVector};
use std::collections::HashMap;

/// What became of one reading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Sighting {
    /// It was fused into landmark `id`.
    Fused {
        /// The landmark's id.
        id: u64,
        /// The update's statistics.
        fused: Fused,
    },
    /// It made landmark `id`.
    Made {
        /// The new landmark's id.
        id: u64,
    },
    /// The sensor's own gate refused it for landmark `id`.
    Gated {
        /// The landmark's id.
        id: u64,
        /// The update's statistics.
        fused: Fused,
    },
    /// It paired with no landmark and was too close to one to make another.
    Ignored,
}

/// EKF-SLAM on a [`GrowingEkf`]: the fixed part `F` (the robot) and
/// landmarks `B`, each with an id that stays while the filter's places
/// move on removal.
///
/// Readings come one at a time with a known id ([`observe`](Self::observe)),
/// or as a scan to associate ([`scan`](Self::scan)). Ids of landmarks made
/// by a scan count up from 0 (or from past the largest known id).
///
/// In a local area ([`enter_area`](Self::enter_area)) the filter is
/// Guivant and Nebot's compressed one ([`CompressedEkf`]): readings are
/// associated with and fused into the area's landmarks at the area's cost,
/// and the rest of the map catches up when the area is left.
#[derive(Clone, Debug)]
pub struct Slam<F: State, B: State> {
    ekf: CompressedEkf<F, B>,
    /// Each landmark of the filter's blocks (the area's, in an area), by place.
    marks: Vec<Mark<B>>,
    /// Place by id, of the landmarks in `marks`.
    places: HashMap<u64, usize>,
    /// In an area: the whole map's marks and places as on entering.
    parked: Option<Parked<B>>,
    scans: u64,
    next_id: u64,
    iterations: usize,
    /// With first-estimates Jacobians: the fixed part as the latest
    /// prediction left it.
    first_estimates: Option<F>,
}

/// The whole map's marks and places, set aside in an area.
type Parked<B> = (Vec<Mark<B>>, HashMap<u64, usize>);

/// What the map keeps of a landmark beside the filter.
#[derive(Clone, Debug)]
struct Mark<B> {
    id: u64,
    sightings: u32,
    /// The scan count when it was made.
    made: u64,
    /// Its first estimate (where first-estimates Jacobians take `H`).
    first: B,
}

/// A robot state whose motion's first-estimates Jacobian is known: `Φ`
/// from the state the previous prediction gave and the one this
/// prediction gives (Huang, Mourikis and Roumeliotis, IJRR 29(5), 2010).
pub trait FirstEstimateMotion: State + Sized {
    /// `Φ_k` with the first estimates `before = x̂_{k|k-1}` and
    /// `after = x̂_{k+1|k}`.
    fn first_estimate_transition(before: &Self, after: &Self) -> Jacobian<Self, Self>;
}

impl FirstEstimateMotion for estim_robot::Pose<f64> {
    /// `[[I, J (p_after - p_before)], [0, 1]]`, `J` the rotation by 90°: the
    /// Jacobian of any rigid planar motion `p' = p + R(θ) d`, `θ' = θ + δ`
    /// (unicycle, odometry, compounding), with the displacement taken
    /// between first estimates so that products of `Φ` telescope.
    fn first_estimate_transition(before: &Self, after: &Self) -> nalgebra::Matrix3<f64> {
        let (dx, dy) = (after.x - before.x, after.y - before.y);
        nalgebra::Matrix3::new(1.0, 0.0, -dy, 0.0, 1.0, dx, 0.0, 0.0, 1.0)
    }
}

impl<F, B, const DF: usize, const DB: usize> Slam<F, B>
where
    F: State<Dim = Const<DF>>,
    B: State<Dim = Const<DB>>,
{
    /// SLAM from a filter with no landmarks yet.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] when the filter already has blocks
    /// (they would have no ids).
    pub fn new(ekf: GrowingEkf<F, B>) -> Result<Self, Error> {
        if !ekf.is_empty() {
            return Err(Error::InvalidParameter {
                what: "blocks of the filter given to Slam::new",
                value: ekf.len() as f64,
                expected: "none: landmarks are added through Slam",
            });
        }
        Ok(Self {
            ekf: CompressedEkf::new(ekf),
            marks: Vec::new(),
            places: HashMap::new(),
            parked: None,
            scans: 0,
            next_id: 0,
            iterations: 1,
            first_estimates: None,
        })
    }

    /// The same SLAM fusing every reading by an iterated update of up to
    /// `iterations` Gauss-Newton steps ([`GrowingEkf::update_iterated`];
    /// 1, the default, is the plain EKF update).
    pub fn with_iterations(mut self, iterations: usize) -> Self {
        self.iterations = iterations.max(1);
        self
    }

    /// The same SLAM with first-estimates Jacobians: every observation's
    /// `H` taken at the robot's latest prediction and the landmark's first
    /// estimate; predictions then go through
    /// [`predict_first_estimates`](Self::predict_first_estimates).
    pub fn with_first_estimates(mut self) -> Self {
        self.first_estimates = Some(self.robot().clone());
        self
    }

    /// The filter: in an area, the area's (the robot and the area's
    /// landmarks, current); otherwise the whole map's.
    pub fn filter(&self) -> &GrowingEkf<F, B> {
        self.ekf.local()
    }

    /// The robot's estimate.
    pub fn robot(&self) -> &F {
        self.ekf.local().fixed()
    }

    /// The number of landmarks of the whole map (in an area too).
    pub fn len(&self) -> usize {
        self.ekf.whole_len()
    }

    /// Whether the map is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Landmark `id`'s estimate and covariance, if the map has it (in an
    /// area: if the area has it).
    pub fn landmark(&self, id: u64) -> Option<(&B, SMatrix<f64, DB, DB>)> {
        let &place = self.places.get(&id)?;
        let ekf = self.ekf.local();
        Some((ekf.block(place), ekf.block_covariance(place).ok()?))
    }

    /// Every landmark's id, estimate and covariance, in the filter's order
    /// (in an area: the area's).
    pub fn landmarks(&self) -> impl Iterator<Item = (u64, &B, SMatrix<f64, DB, DB>)> + '_ {
        // marks and the filter's blocks have one length: every place is a block
        let ekf = self.ekf.local();
        self.marks.iter().enumerate().map(move |(place, m)| {
            let o = ekf.offset(place);
            (m.id, ekf.block(place), ekf.covariance_block::<DB, DB>(o, o))
        })
    }

    /// How many readings landmark `id` has taken (the one that made it
    /// included), if the map (the area, in one) has it.
    pub fn sightings(&self, id: u64) -> Option<u32> {
        self.places.get(&id).map(|&p| self.marks[p].sightings)
    }

    /// Whether the SLAM is in a local area.
    pub fn in_area(&self) -> bool {
        self.parked.is_some()
    }

    /// Leaves the area (if in one), then enters the local area of the
    /// landmarks `ids` ([`CompressedEkf::enter`]): until it is left, scans
    /// are associated with these landmarks only, and readings fused and
    /// landmarks made at the area's cost. A reading of a known id outside
    /// the area ([`observe`](Self::observe)), [`remove`](Self::remove) and
    /// pruning leave the area first.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] for an id the map does not have or
    /// given twice (nothing changes), and those of
    /// [`leave_area`](Self::leave_area).
    pub fn enter_area(&mut self, ids: &[u64]) -> Result<(), Error> {
        // the ids are checked before the area in force is left
        let mut seen = std::collections::HashSet::new();
        if let Some(&bad) = ids.iter().find(|id| !self.taken(**id) || !seen.insert(**id)) {
            return Err(Error::InvalidParameter {
                what: "landmark id of the area",
                value: bad as f64,
                expected: "a landmark of the map, given once",
            });
        }
        self.leave_area()?;
        let places = ids
            .iter()
            .map(|id| {
                self.places.get(id).copied().ok_or(Error::InvalidParameter {
                    what: "landmark id of the area",
                    value: *id as f64,
                    expected: "a landmark of the map",
                })
            })
            .collect::<Result<Vec<usize>, Error>>()?;
        self.ekf.enter(&places)?;
        let marks: Vec<Mark<B>> = places.iter().map(|&p| self.marks[p].clone()).collect();
        let local: HashMap<u64, usize> = marks.iter().enumerate().map(|(p, m)| (m.id, p)).collect();
        let whole = (std::mem::replace(&mut self.marks, marks), std::mem::replace(&mut self.places, local));
        self.parked = Some(whole);
        Ok(())
    }

    /// Leaves the area ([`CompressedEkf::leave`]): the whole map takes the
    /// area's readings, in one step of cost `O(n² n₀)`. Nothing to do
    /// outside an area.
    ///
    /// # Errors
    ///
    /// Those of [`CompressedEkf::leave`]; nothing changes on error.
    pub fn leave_area(&mut self) -> Result<(), Error> {
        let Some((mut whole, mut places)) = self.parked.take() else {
            return Ok(());
        };
        // where the area's landmarks go: back to their places, those it
        // made after the whole map's
        // (`marks` has one entry per block of the area's filter, so every
        // index below its length is a block with a place)
        let to: Vec<usize> = (0..self.marks.len())
            .map(|i| self.ekf.whole_place(i).expect("a block of the area has a place in the whole map"))
            .collect();
        if let Err(e) = self.ekf.leave() {
            self.parked = Some((whole, places));
            return Err(e);
        }
        for (m, place) in std::mem::take(&mut self.marks).into_iter().zip(to) {
            if place < whole.len() {
                whole[place] = m;
            } else {
                debug_assert_eq!(place, whole.len(), "made blocks join in order");
                places.insert(m.id, whole.len());
                whole.push(m);
            }
        }
        self.marks = whole;
        self.places = places;
        Ok(())
    }

    /// Whether id `id` is taken by a landmark of the whole map.
    fn taken(&self, id: u64) -> bool {
        self.places.contains_key(&id) || self.parked.as_ref().is_some_and(|(_, p)| p.contains_key(&id))
    }

    /// Moves the robot ([`GrowingEkf::predict`]), `F` at the estimate.
    /// With first estimates, use
    /// [`predict_first_estimates`](Self::predict_first_estimates) instead:
    /// here the robot's stored prediction (where the observations' `H` are
    /// taken) moves along, but `F` is the standard one.
    ///
    /// # Errors
    ///
    /// Those of [`GrowingEkf::predict`]; nothing changes on error.
    pub fn predict<P: Process<State = F>>(&mut self, model: &P, u: &P::Input, dt: f64) -> Result<(), Error> {
        self.ekf.predict(model, u, dt)?;
        if let Some(first) = &mut self.first_estimates {
            *first = self.ekf.local().fixed().clone();
        }
        Ok(())
    }

    /// Moves the robot with the first-estimates transition
    /// ([`FirstEstimateMotion`]) when the SLAM was made
    /// [`with_first_estimates`](Self::with_first_estimates), as
    /// [`predict`](Self::predict) otherwise.
    ///
    /// # Errors
    ///
    /// Those of [`GrowingEkf::predict_linearized`]; nothing changes on error.
    pub fn predict_first_estimates<P: Process<State = F>>(
        &mut self,
        model: &P,
        u: &P::Input,
        dt: f64,
    ) -> Result<(), Error>
    where
        F: FirstEstimateMotion,
    {
        let Some(first) = &self.first_estimates else {
            return self.predict(model, u, dt);
        };
        let mut after = model.predict::<f64>(self.robot(), u, dt);
        after.normalize();
        let phi = F::first_estimate_transition(first, &after);
        self.ekf.predict_linearized(model, u, dt, &phi)?;
        if let Some(first) = &mut self.first_estimates {
            *first = self.ekf.local().fixed().clone();
        }
        Ok(())
    }

    /// Fuses reading `z` of landmark `id` (known association), or makes
    /// the landmark from it when the map does not have it yet.
    ///
    /// # Errors
    ///
    /// Those of [`GrowingEkf::update`] and [`GrowingEkf::augment`];
    /// nothing changes on error.
    pub fn observe<M, Z, const D: usize>(&mut self, id: u64, sensor: &M, z: &Z) -> Result<Sighting, Error>
    where
        M: Measurement<Joint<F, B, D>, Output = Z> + InverseMeasurement<F, B, Reading = Z>,
        Z: State<Dim = Const<DB>>,
    {
        if !self.places.contains_key(&id) && self.taken(id) {
            // a landmark outside the area
            self.leave_area()?;
        }
        match self.places.get(&id) {
            Some(&place) => self.fuse(place, sensor, z),
            None => {
                self.make(id, sensor, z)?;
                Ok(Sighting::Made { id })
            }
        }
    }

    fn fuse<M, Z, const D: usize, const MZ: usize>(
        &mut self,
        place: usize,
        sensor: &M,
        z: &Z,
    ) -> Result<Sighting, Error>
    where
        M: Measurement<Joint<F, B, D>, Output = Z>,
        Z: State<Dim = Const<MZ>>,
    {
        let report = match &self.first_estimates {
            Some(first) => {
                let at = Joint::new(first.clone(), self.marks[place].first.clone());
                self.ekf.update_linearized(place, sensor, z, &at)?
            }
            None => self.ekf.update_iterated(place, sensor, z, self.iterations)?,
        };
        let (id, fused) = (self.marks[place].id, report.fused());
        if report.accepted {
            self.marks[place].sightings += 1;
            Ok(Sighting::Fused { id, fused })
        } else {
            Ok(Sighting::Gated { id, fused })
        }
    }

    fn make<M, Z, const D: usize>(&mut self, id: u64, sensor: &M, z: &Z) -> Result<(), Error>
    where
        M: Measurement<Joint<F, B, D>, Output = Z> + InverseMeasurement<F, B, Reading = Z>,
        Z: State<Dim = Const<DB>>,
    {
        let place = self.ekf.augment(sensor, z)?;
        let first = self.ekf.local().block(place).clone();
        self.places.insert(id, place);
        self.marks.push(Mark { id, sightings: 1, made: self.scans, first });
        self.next_id = self.next_id.max(id.saturating_add(1));
        Ok(())
    }

    /// An id for a landmark a scan makes: past every id given so far.
    fn fresh_id(&self) -> Result<u64, Error> {
        if self.taken(self.next_id) {
            return Err(Error::InvalidParameter {
                what: "landmark id",
                value: self.next_id as f64,
                expected: "a free id: ids up to u64::MAX are taken",
            });
        }
        Ok(self.next_id)
    }

    /// Associates the readings of one scan with the map by `association`,
    /// fuses the pairs one after another, makes a landmark of each reading
    /// outside `gates.augment` of every landmark, then prunes
    /// ([`prune`](Self::prune)). Returns what became of each reading, in
    /// order.
    ///
    /// The fits are computed once, on the estimate before the scan: for
    /// each reading and landmark, `y = z ⊟ h(x)`, `S = H P_jj Hᵀ + R` and
    /// its NIS, `O(L D²)` for `L` landmarks.
    ///
    /// Readings of one landmark the map does not have yet make one landmark
    /// each (they are not gated against each other).
    ///
    /// # Errors
    ///
    /// A non-finite reading, bad gates ([`Gates::check`]), a sensor gate
    /// built for another dimension, a reading whose landmark could not be
    /// made ([`GrowingEkf::check_augment`]), or no free id: all checked
    /// before anything changes, so such a scan changes nothing. An update
    /// whose result the filter refuses (an overflow, a variance rounded
    /// below zero) fails the scan with the readings before it applied.
    pub fn scan<M, Z, const D: usize>(
        &mut self,
        sensor: &M,
        readings: &[Z],
        association: Association,
        gates: &Gates,
    ) -> Result<Vec<Sighting>, Error>
    where
        M: Measurement<Joint<F, B, D>, Output = Z> + InverseMeasurement<F, B, Reading = Z>,
        Z: State<Dim = Const<DB>>,
    {
        gates.check()?;
        if readings.iter().any(|z| !z.is_finite()) {
            return Err(Error::NonFinite { what: "scan reading" });
        }
        if let estim_core::Gate::ChiSquare { dof, .. } = sensor.gate()
            && dof != DB
        {
            return Err(Error::GateDimension { gate: dof, measurement: DB });
        }
        let models: Vec<Vec<Model<DB, D>>> = readings.iter().map(|z| self.models(sensor, z)).collect();
        let fits: Vec<Vec<Fit>> = models.iter().map(|m| m.iter().map(|m| m.fit).collect()).collect();
        let pairs = match association {
            Association::NearestNeighbour => nearest_neighbour(&fits, gates.pair),
            Association::Jcbb => {
                // never tighter than the pairing gate (see `Gates::joint_probability`)
                // (a gate so wide its probability rounds to 1 keeps its
                // own value for a single pairing)
                let probability = gates.joint_probability.max(chi_square_cdf(gates.pair, DB as f64).min(1.0 - 1e-12));
                // (a lone pairing passes at its own gate, with a margin for
                // the joint factorisation's rounding of the same NIS)
                let mut threshold = vec![chi_square_quantile(probability, DB as f64)?.max(gates.pair * (1.0 + 1e-9))];
                let mut joint = |h: &[Option<usize>]| self.joint_nis(&models, h, probability, &mut threshold);
                jcbb(&fits, gates.pair, &mut joint)
            }
        };
        let least_nis: Vec<f64> = fits.iter().map(|f| f.iter().map(|f| f.nis).fold(f64::INFINITY, f64::min)).collect();
        // what would make a landmark is checked before anything moves
        let making: Vec<bool> =
            (0..readings.len()).map(|i| pairs[i].is_none() && least_nis[i] > gates.augment).collect();
        for (z, _) in readings.iter().zip(&making).filter(|(_, m)| **m) {
            self.ekf.local().check_augment(sensor, z)?;
        }
        // ids count up from past every id given, so they are free unless the
        // count ran into u64::MAX
        let count = making.iter().filter(|m| **m).count() as u64;
        if count > 0 && self.next_id.checked_add(count - 1).is_none() {
            return Err(Error::InvalidParameter {
                what: "landmark id",
                value: self.next_id as f64,
                expected: "free ids for the landmarks the scan makes",
            });
        }
        if count > 0 {
            self.fresh_id()?;
        }
        let mut out = Vec::with_capacity(readings.len());
        for (i, z) in readings.iter().enumerate() {
            let sighting = match pairs[i] {
                // places do not move within a scan: new landmarks are
                // appended, and pruning comes after
                Some(place) => self.fuse(place, sensor, z)?,
                None if making[i] => {
                    let id = self.fresh_id()?;
                    self.make(id, sensor, z)?;
                    Sighting::Made { id }
                }
                None => Sighting::Ignored,
            };
            out.push(sighting);
        }
        self.scans += 1;
        self.prune(gates);
        Ok(out)
    }

    /// Removes the landmarks that have taken fewer than
    /// `gates.min_sightings` readings once `gates.probation` scans have
    /// passed since they were made. Returns their ids.
    pub fn prune(&mut self, gates: &Gates) -> Vec<u64> {
        let scans = self.scans;
        let doomed = |m: &Mark<B>| scans.saturating_sub(m.made) > gates.probation && m.sightings < gates.min_sightings;
        // removal is from the whole map: leave the area first, if anything
        // is to go (a failed leaving keeps the area and prunes nothing)
        if !self.marks.iter().any(doomed) || self.leave_area().is_err() {
            return Vec::new();
        }
        let mut pruned = Vec::new();
        let mut place = 0;
        while place < self.marks.len() {
            if doomed(&self.marks[place]) {
                pruned.push(self.marks[place].id);
                self.remove_place(place);
            } else {
                place += 1;
            }
        }
        pruned
    }

    /// Removes landmark `id` from the map, returning its last estimate
    /// (leaving the area first, in one; `None` if the map does not have it
    /// or the area could not be left).
    pub fn remove(&mut self, id: u64) -> Option<B> {
        if self.taken(id) {
            self.leave_area().ok()?;
        }
        let place = *self.places.get(&id)?;
        Some(self.remove_place(place))
    }

    /// Removes the landmark at `place`, outside an area.
    fn remove_place(&mut self, place: usize) -> B {
        // callers (`prune`, `remove`) leave the area first and pass a place
        // below `marks.len()`, a block of the whole filter: the removal,
        // refused only in an area or past the end, cannot fail
        let b = self.ekf.remove(place).expect("a place of the map is a block of the filter");
        let gone = self.marks.swap_remove(place);
        self.places.remove(&gone.id);
        if let Some(m) = self.marks.get(place) {
            self.places.insert(m.id, place);
        }
        b
    }

    /// Reading `z` against every landmark: the linearised model of each.
    fn models<M, Z, const D: usize, const MZ: usize>(&self, sensor: &M, z: &Z) -> Vec<Model<MZ, D>>
    where
        M: Measurement<Joint<F, B, D>, Output = Z>,
        Z: State<Dim = Const<MZ>>,
    {
        let ekf = self.ekf.local();
        (0..ekf.len())
            .filter_map(|place| {
                let x = ekf.joint::<D>(place).ok()?;
                let (hx, h) = measurement_jacobian::<Joint<F, B, D>, M, D, MZ>(sensor, &x);
                let r = sensor.noise(&x);
                let y = z.ominus(&hx);
                let p = ekf.joint_covariance::<D>(place).ok()?;
                let s = h * p * h.transpose() + r;
                let ldl = Ldl::new(&s)?;
                let nis = ldl.quadratic(&y);
                nis.is_finite().then(|| Model { fit: Fit { place, nis, score: nis + ldl.log_det() }, y, h, r })
            })
            .collect()
    }

    /// The joint NIS of a hypothesis if it passes the joint chi-square
    /// test: `S_H` stacked from `H_a P_ab H_bᵀ (+ R_a on the diagonal)`.
    fn joint_nis<const MZ: usize, const D: usize>(
        &self,
        models: &[Vec<Model<MZ, D>>],
        hypothesis: &[Option<usize>],
        probability: f64,
        thresholds: &mut Vec<f64>,
    ) -> Option<f64> {
        let chosen: Vec<&Model<MZ, D>> = hypothesis
            .iter()
            .enumerate()
            .filter_map(|(i, p)| p.and_then(|place| models[i].iter().find(|m| m.fit.place == place)))
            .collect();
        let k = chosen.len();
        while thresholds.len() < k {
            let dof = (MZ * (thresholds.len() + 1)) as f64;
            thresholds.push(chi_square_quantile(probability, dof).ok()?);
        }
        let mut s = DMatrix::<f64>::zeros(k * MZ, k * MZ);
        let mut y = DVector::<f64>::zeros(k * MZ);
        for a in 0..k {
            y.rows_mut(a * MZ, MZ).copy_from(&chosen[a].y);
            for b in 0..=a {
                let pab =
                    self.ekf.local().joint_cross_covariance::<D>(chosen[a].fit.place, chosen[b].fit.place).ok()?;
                let mut block = chosen[a].h * pab * chosen[b].h.transpose();
                if a == b {
                    block += chosen[a].r;
                }
                s.view_mut((a * MZ, b * MZ), (MZ, MZ)).copy_from(&block);
                s.view_mut((b * MZ, a * MZ), (MZ, MZ)).copy_from(&block.transpose());
            }
        }
        let nis = y.dot(&s.cholesky()?.solve(&y));
        (nis < thresholds[k - 1]).then_some(nis)
    }
}

/// A reading linearised against one landmark.
struct Model<const MZ: usize, const D: usize> {
    fit: Fit,
    y: SVector<f64, MZ>,
    h: SMatrix<f64, MZ, D>,
    r: SMatrix<f64, MZ, MZ>,
}
