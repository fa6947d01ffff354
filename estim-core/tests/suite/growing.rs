//! The growing state ([`GrowingEkf`]) against second methods:
//!
//! 1. **With its blocks fixed from the start it is the fixed-size `Ekf`** on
//!    the same stacked state (pose and three landmarks, 9 states): the same
//!    models written on the stacked space, run by the core's `Ekf` (its
//!    dense `F P Fᵀ` and Joseph update), give the same estimate and the same
//!    covariance to 1e-9 relative after every step.
//! 2. **Augmentation is the first-order transform of the joint covariance**:
//!    `P_bb = G_f P_ff G_fᵀ + G_z R G_zᵀ` and `P_b· = G_f P_f·`, with `G`
//!    taken by central differences of the inverse model in the test.
//! 3. **Removal is marginalisation**: the covariance with the block's rows
//!    and columns struck out (the last block moved into the hole).
//! 4. **The derived Jacobians** of a measurement of the joint space and of
//!    the inverse model equal the analytic ones and central differences.
//! 5. **Bad input** is a typed error and leaves the filter bit for bit as it
//!    was; snapshots round-trip bit for bit and bad ones are refused.
#![cfg(feature = "growing")]
#![deny(clippy::float_cmp)]

use estim_core::growing::{CompressedEkf, GrowingEkf, InverseMeasurement};
use estim_core::jacobian::{central_difference, check_measurement_jacobian};
use estim_core::random::SplitMix64;
use estim_core::space::Joint;
use estim_core::{Cov, Ekf, Error, Estimator, Measurement, Predict, Process, Real, Space, State, Update, wrap_angle};
use nalgebra::{Matrix2, Matrix2x3, Matrix3, SMatrix, SVector, Vector2, Vector3};

/// A planar pose.
#[derive(State, Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
struct Pose<T> {
    x: T,
    y: T,
    #[angle]
    heading: T,
}

/// A range and a bearing.
#[derive(State, Clone, Copy, Debug, PartialEq)]
struct RangeBearing<T> {
    range: T,
    #[angle]
    bearing: T,
}

/// The pose and three landmarks, stacked: the fixed-size twin.
#[derive(State, Clone, Copy, Debug, PartialEq)]
struct Stacked<T> {
    x: T,
    y: T,
    #[angle]
    heading: T,
    landmarks: SVector<T, 6>,
}

/// Speed and turn rate.
struct Drive {
    v: f64,
    w: f64,
}

const Q: [f64; 3] = [0.02, 0.03, 0.004];

fn drive<T: Real>(x: T, y: T, heading: T, u: &Drive, dt: f64) -> (T, T, T) {
    let (s, c) = heading.sin_cos();
    (x + c * (u.v * dt), y + s * (u.v * dt), heading + u.w * dt)
}

/// The unicycle on the pose.
struct Unicycle;

impl Process for Unicycle {
    type State = Pose<f64>;
    type Input = Drive;
    fn predict<T: Real>(&self, p: &Pose<T>, u: &Drive, dt: f64) -> Pose<T> {
        let (x, y, heading) = drive(p.x, p.y, p.heading, u, dt);
        Pose { x, y, heading }
    }
    fn noise(&self, _x: &Pose<f64>, _u: &Drive, dt: f64) -> Cov<Pose<f64>> {
        Matrix3::from_diagonal(&Vector3::from(Q)) * dt
    }
}

/// The same unicycle on the stacked state, landmarks still.
struct StackedUnicycle;

impl Process for StackedUnicycle {
    type State = Stacked<f64>;
    type Input = Drive;
    fn predict<T: Real>(&self, p: &Stacked<T>, u: &Drive, dt: f64) -> Stacked<T> {
        let (x, y, heading) = drive(p.x, p.y, p.heading, u, dt);
        Stacked { x, y, heading, landmarks: p.landmarks }
    }
    fn noise(&self, _x: &Stacked<f64>, _u: &Drive, dt: f64) -> Cov<Stacked<f64>> {
        let mut q = SMatrix::<f64, 9, 9>::zeros();
        for (i, v) in Q.iter().enumerate() {
            q[(i, i)] = v * dt;
        }
        q
    }
}

const R: [f64; 2] = [0.01, 0.0004];

fn range_bearing<T: Real>(x: T, y: T, heading: T, lx: T, ly: T) -> RangeBearing<T> {
    let (dx, dy) = (lx - x, ly - y);
    RangeBearing { range: (dx * dx + dy * dy).sqrt(), bearing: wrap_angle(dy.atan2(dx) - heading) }
}

/// Range and bearing to one landmark, on the joint space (pose, landmark).
struct Sighting;

impl Measurement<Joint<Pose<f64>, Vector2<f64>, 5>> for Sighting {
    type Output = RangeBearing<f64>;
    fn measure<T: Real>(&self, j: &Joint<Pose<T>, Vector2<T>, 5>) -> RangeBearing<T> {
        range_bearing(j.fixed.x, j.fixed.y, j.fixed.heading, j.block.x, j.block.y)
    }
    fn noise(&self, _x: &Joint<Pose<f64>, Vector2<f64>, 5>) -> Cov<RangeBearing<f64>> {
        Matrix2::from_diagonal(&Vector2::from(R))
    }
}

impl InverseMeasurement<Pose<f64>, Vector2<f64>> for Sighting {
    type Reading = RangeBearing<f64>;
    fn invert<T: Real>(&self, p: &Pose<T>, z: &RangeBearing<T>) -> Vector2<T> {
        let (s, c) = (p.heading + z.bearing).sin_cos();
        Vector2::new(p.x + z.range * c, p.y + z.range * s)
    }
}

/// The same sensor with its analytic Jacobians (Bailey's `observe_model`
/// and `add_one_z`, written out by hand).
struct AnalyticSighting;

impl Measurement<Joint<Pose<f64>, Vector2<f64>, 5>> for AnalyticSighting {
    type Output = RangeBearing<f64>;
    fn measure<T: Real>(&self, j: &Joint<Pose<T>, Vector2<T>, 5>) -> RangeBearing<T> {
        Sighting.measure(j)
    }
    fn noise(&self, x: &Joint<Pose<f64>, Vector2<f64>, 5>) -> Cov<RangeBearing<f64>> {
        Sighting.noise(x)
    }
    fn jacobian(&self, j: &Joint<Pose<f64>, Vector2<f64>, 5>) -> Option<SMatrix<f64, 2, 5>> {
        let (dx, dy) = (j.block.x - j.fixed.x, j.block.y - j.fixed.y);
        let q = dx * dx + dy * dy;
        let d = q.sqrt();
        Some(SMatrix::<f64, 2, 5>::from_row_slice(&[
            -dx / d,
            -dy / d,
            0.0,
            dx / d,
            dy / d,
            dy / q,
            -dx / q,
            -1.0,
            -dy / q,
            dx / q,
        ]))
    }
}

impl InverseMeasurement<Pose<f64>, Vector2<f64>> for AnalyticSighting {
    type Reading = RangeBearing<f64>;
    fn invert<T: Real>(&self, p: &Pose<T>, z: &RangeBearing<T>) -> Vector2<T> {
        Sighting.invert(p, z)
    }
    fn inverse_jacobian(&self, p: &Pose<f64>, z: &RangeBearing<f64>) -> Option<(Matrix2x3<f64>, Matrix2<f64>)> {
        let (s, c) = (p.heading + z.bearing).sin_cos();
        let gf = Matrix2x3::new(1.0, 0.0, -z.range * s, 0.0, 1.0, z.range * c);
        let gz = Matrix2::new(c, -z.range * s, s, z.range * c);
        Some((gf, gz))
    }
}

/// Range and bearing to landmark `i` of the stacked state.
struct StackedSighting(usize);

impl Measurement<Stacked<f64>> for StackedSighting {
    type Output = RangeBearing<f64>;
    fn measure<T: Real>(&self, s: &Stacked<T>) -> RangeBearing<T> {
        range_bearing(s.x, s.y, s.heading, s.landmarks[2 * self.0], s.landmarks[2 * self.0 + 1])
    }
    fn noise(&self, _x: &Stacked<f64>) -> Cov<RangeBearing<f64>> {
        Matrix2::from_diagonal(&Vector2::from(R))
    }
}

const LANDMARKS: [[f64; 2]; 3] = [[5.0, 1.0], [2.0, -4.0], [-3.0, 3.0]];
const LANDMARK_VARIANCE: [[f64; 3]; 3] = [[0.5, 0.1, 0.3], [0.2, -0.05, 0.4], [1.0, 0.0, 1.0]];

fn pose_prior() -> Matrix3<f64> {
    Matrix3::new(0.1, 0.02, 0.0, 0.02, 0.2, 0.01, 0.0, 0.01, 0.05)
}

fn landmark_prior(i: usize) -> Matrix2<f64> {
    let [a, b, c] = LANDMARK_VARIANCE[i];
    Matrix2::new(a, b, b, c)
}

fn growing() -> GrowingEkf<Pose<f64>, Vector2<f64>> {
    let mut g = GrowingEkf::new(Pose { x: 0.0, y: 0.0, heading: 0.3 }, pose_prior()).unwrap();
    for (i, l) in LANDMARKS.iter().enumerate() {
        assert_eq!(g.push(Vector2::new(l[0], l[1]), landmark_prior(i)).unwrap(), i);
    }
    g
}

fn stacked() -> Ekf<Stacked<f64>> {
    let mut p = SMatrix::<f64, 9, 9>::zeros();
    p.fixed_view_mut::<3, 3>(0, 0).copy_from(&pose_prior());
    for i in 0..3 {
        p.fixed_view_mut::<2, 2>(3 + 2 * i, 3 + 2 * i).copy_from(&landmark_prior(i));
    }
    let landmarks = SVector::<f64, 6>::from_iterator(LANDMARKS.iter().flatten().copied());
    Ekf::new(Stacked { x: 0.0, y: 0.0, heading: 0.3, landmarks }, p).unwrap()
}

fn assert_same(g: &GrowingEkf<Pose<f64>, Vector2<f64>>, e: &Ekf<Stacked<f64>>, step: &str) {
    let x = e.state();
    let mut stacked = vec![x.x, x.y, x.heading];
    stacked.extend(x.landmarks.iter());
    let mut grown = vec![g.fixed().x, g.fixed().y, g.fixed().heading];
    for b in g.blocks() {
        grown.extend(b.iter());
    }
    for (a, b) in grown.iter().zip(&stacked) {
        assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "{step}: state {grown:?} against {stacked:?}");
    }
    let p = e.covariance();
    let scale = p.amax();
    for i in 0..9 {
        for j in 0..9 {
            let (a, b) = (g.covariance(i, j), p[(i, j)]);
            assert!((a - b).abs() <= 1e-9 * scale, "{step}: P({i}, {j}) = {a:e} against {b:e}");
        }
    }
}

#[test]
fn with_blocks_fixed_from_the_start_it_is_the_fixed_size_ekf() {
    let (mut g, mut e) = (growing(), stacked());
    assert_same(&g, &e, "start");
    // a drive with turns and a sighting of each landmark in turn, twice
    // round, from the true landmarks (the pose drifts): correlations build
    // between every pair of blocks
    for step in 0..12 {
        let u = Drive { v: 1.0, w: 0.2 * ((step % 4) as f64 - 1.5) };
        g.predict(&Unicycle, &u, 0.5).unwrap();
        e.predict(&StackedUnicycle, &u, 0.5).unwrap();
        assert_same(&g, &e, &format!("predict {step}"));
        let i = step % 3;
        let truth = Joint::<Pose<f64>, Vector2<f64>, 5>::new(
            Pose { x: 0.4 * step as f64, y: 0.1 * step as f64, heading: 0.3 },
            Vector2::new(LANDMARKS[i][0] + 0.3, LANDMARKS[i][1] - 0.2),
        );
        let z = Sighting.measure(&truth);
        let a = g.update(i, &Sighting, &z).unwrap();
        let b = e.update(&StackedSighting(i), &z).unwrap();
        assert!((a.nis - b.nis).abs() <= 1e-9 * (1.0 + b.nis), "NIS {} against {}", a.nis, b.nis);
        assert_same(&g, &e, &format!("update {step}"));
    }
}

#[test]
fn augmentation_is_the_first_order_transform_of_the_joint_covariance() {
    for analytic in [false, true] {
        let mut g = growing();
        g.predict(&Unicycle, &Drive { v: 1.0, w: 0.3 }, 1.0).unwrap();
        g.update(1, &Sighting, &RangeBearing { range: 4.0, bearing: -1.2 }).unwrap();
        let before = g.clone();
        let z = RangeBearing { range: 6.0, bearing: 0.7 };
        let index = if analytic { g.augment(&AnalyticSighting, &z) } else { g.augment(&Sighting, &z) }.unwrap();
        assert_eq!((index, g.len(), g.dim()), (3, 4, 11));
        // G by central differences of g(f, z) on the joint space
        let at = Joint::<Pose<f64>, RangeBearing<f64>, 5>::new(*before.fixed(), z);
        let gj = central_difference::<_, Vector2<f64>, _, 5, 2>(&at, 1e-6, |j| Sighting.invert(&j.fixed, &j.block));
        let (gf, gz) = (gj.fixed_columns::<3>(0).into_owned(), gj.fixed_columns::<2>(3).into_owned());
        let r = Matrix2::from_diagonal(&Vector2::from(R));
        let pbb = gf * before.fixed_covariance() * gf.transpose() + gz * r * gz.transpose();
        assert!((g.block_covariance(3).unwrap() - pbb).amax() < 1e-7, "P_bb");
        for j in 0..9 {
            let expected: f64 = (0..3).map(|k| gf[(0, k)] * before.covariance(k, j)).sum();
            assert!((g.covariance(9, j) - expected).abs() < 1e-7, "P_b{j}");
            assert!(
                (g.covariance(j, 10) - (0..3).map(|k| gf[(1, k)] * before.covariance(k, j)).sum::<f64>()).abs() < 1e-7
            );
        }
        // the old entries are untouched, and the landmark sits where the reading puts it
        for i in 0..9 {
            for j in 0..9 {
                assert_eq!(g.covariance(i, j).to_bits(), before.covariance(i, j).to_bits());
            }
        }
        let seen = Sighting.measure(&g.joint::<5>(3).unwrap());
        assert!((seen.range - 6.0).abs() < 1e-12 && (seen.bearing - 0.7).abs() < 1e-12);
    }
}

#[test]
fn removal_is_marginalisation() {
    let mut g = growing();
    for i in 0..3 {
        g.predict(&Unicycle, &Drive { v: 1.0, w: 0.1 }, 1.0).unwrap();
        g.update(i, &Sighting, &RangeBearing { range: 4.0 + i as f64, bearing: 0.5 - 0.4 * i as f64 }).unwrap();
    }
    let full = g.covariance_matrix();
    let blocks = g.blocks().to_vec();
    let removed = g.remove(0).unwrap();
    assert_eq!(removed, blocks[0]);
    // block 2 moved into place 0; the rest keep their places
    assert_eq!(g.blocks(), &[blocks[2], blocks[1]]);
    let old = [0, 1, 2, 7, 8, 5, 6];
    for (i, &oi) in old.iter().enumerate() {
        for (j, &oj) in old.iter().enumerate() {
            assert_eq!(g.covariance(i, j).to_bits(), full[(oi, oj)].to_bits(), "({i}, {j})");
        }
    }
    // removing the last block drops it and nothing else
    let last = g.remove(1).unwrap();
    assert_eq!(last, blocks[1]);
    assert_eq!(g.dim(), 5);
    assert!(matches!(g.remove(1), Err(Error::NoSuchBlock { index: 1, len: 1 })));
}

#[test]
fn derived_jacobians_on_the_joint_space_match_analytic_and_differences() {
    let j = Joint::<Pose<f64>, Vector2<f64>, 5>::new(Pose { x: 1.0, y: -2.0, heading: 2.9 }, Vector2::new(-3.0, 1.5));
    // derived against central differences (estim's check), analytic against both
    check_measurement_jacobian(&Sighting, &j, 1e-7).unwrap();
    check_measurement_jacobian(&AnalyticSighting, &j, 1e-7).unwrap();
    // the inverse model: augmenting with either gives the same numbers
    let z = RangeBearing { range: 3.0, bearing: -2.5 };
    let (mut a, mut b) = (growing(), growing());
    a.augment(&Sighting, &z).unwrap();
    b.augment(&AnalyticSighting, &z).unwrap();
    for i in 0..a.dim() {
        for k in 0..a.dim() {
            assert!((a.covariance(i, k) - b.covariance(i, k)).abs() < 1e-12);
        }
    }
}

fn json(g: &GrowingEkf<Pose<f64>, Vector2<f64>>) -> String {
    serde_json::to_string(g).unwrap()
}

#[test]
fn bad_input_is_a_typed_error_and_changes_nothing() {
    let mut g = growing();
    g.update(0, &Sighting, &RangeBearing { range: 5.0, bearing: 0.0 }).unwrap();
    let before = json(&g);
    let nan = RangeBearing { range: f64::NAN, bearing: 0.0 };
    assert!(matches!(g.update(0, &Sighting, &nan), Err(Error::NonFinite { what: "measurement z" })));
    assert!(matches!(
        g.update(3, &Sighting, &RangeBearing { range: 1.0, bearing: 0.0 }),
        Err(Error::NoSuchBlock { index: 3, len: 3 })
    ));
    assert!(matches!(g.augment(&Sighting, &nan), Err(Error::NonFinite { .. })));
    assert!(matches!(g.predict(&Unicycle, &Drive { v: 1.0, w: 0.0 }, -1.0), Err(Error::InvalidTimeStep { .. })));
    assert!(matches!(g.predict(&Unicycle, &Drive { v: f64::NAN, w: 0.0 }, 1.0), Err(Error::NonFinite { .. })));
    assert!(matches!(g.push(Vector2::new(f64::INFINITY, 0.0), Matrix2::identity()), Err(Error::NonFinite { .. })));
    assert!(matches!(
        g.push(Vector2::zeros(), Matrix2::new(1.0, 3.0, 3.0, 1.0)),
        Err(Error::NotPositiveDefinite { .. })
    ));
    // a landmark on the robot: the bearing's derivative is not finite
    let on_top = g.joint::<5>(0).unwrap();
    let mut at_robot = g.clone();
    at_robot.push(Vector2::new(on_top.fixed.x, on_top.fixed.y), Matrix2::identity()).unwrap();
    let frozen = json(&at_robot);
    assert!(at_robot.update(3, &Sighting, &RangeBearing { range: 1.0, bearing: 0.0 }).is_err());
    assert_eq!(json(&at_robot), frozen);
    assert_eq!(json(&g), before);
    assert!(matches!(g.block_covariance(7), Err(Error::NoSuchBlock { index: 7, len: 3 })));
}

#[test]
fn a_gated_reading_changes_nothing() {
    struct Gated;
    impl Measurement<Joint<Pose<f64>, Vector2<f64>, 5>> for Gated {
        type Output = RangeBearing<f64>;
        fn measure<T: Real>(&self, j: &Joint<Pose<T>, Vector2<T>, 5>) -> RangeBearing<T> {
            Sighting.measure(j)
        }
        fn noise(&self, x: &Joint<Pose<f64>, Vector2<f64>, 5>) -> Cov<RangeBearing<f64>> {
            Sighting.noise(x)
        }
        fn gate(&self) -> estim_core::Gate {
            estim_core::Gate::chi_square(0.99, 2).unwrap()
        }
    }
    let mut g = growing();
    let before = json(&g);
    let report = g.update(0, &Gated, &RangeBearing { range: 50.0, bearing: 0.0 }).unwrap();
    assert!(!report.accepted && report.test_ratio > 1.0);
    assert_eq!(json(&g), before);
    // the NIS is the chi-square statistic of the residual under S: yᵀ S⁻¹ y
    let y = report.residual;
    let expected = (y.transpose() * report.covariance.try_inverse().unwrap() * y)[(0, 0)];
    assert!((report.nis - expected).abs() < 1e-9 * expected);
}

#[test]
fn snapshots_round_trip_bit_for_bit_and_bad_ones_are_refused() {
    let mut g = growing();
    g.augment(&Sighting, &RangeBearing { range: 6.0, bearing: 0.7 }).unwrap();
    g.update(3, &Sighting, &RangeBearing { range: 6.1, bearing: 0.69 }).unwrap();
    g.remove(1).unwrap();
    let text = json(&g);
    let mut back: GrowingEkf<Pose<f64>, Vector2<f64>> = serde_json::from_str(&text).unwrap();
    assert_eq!(back, g);
    for step in 0..5 {
        let u = Drive { v: 1.0, w: 0.1 * step as f64 };
        g.predict(&Unicycle, &u, 0.3).unwrap();
        back.predict(&Unicycle, &u, 0.3).unwrap();
        let z = RangeBearing { range: 5.0, bearing: 0.1 };
        g.update(step % 3, &Sighting, &z).unwrap();
        back.update(step % 3, &Sighting, &z).unwrap();
        assert_eq!(json(&back), json(&g));
    }
    // a tampered snapshot: the packed triangle of a 3 + 2 state has 15 entries
    let one = GrowingEkf::<Pose<f64>, Vector2<f64>>::from_snapshot(
        Pose { x: 0.0, y: 0.0, heading: 0.0 },
        vec![Vector2::zeros()],
        &[1.0; 14],
    );
    assert!(matches!(one, Err(Error::Dimension { expected: 15, found: 14, .. })));
    let mut tri = vec![0.0; 15];
    for (at, v) in [(0, 1.0), (5, 1.0), (9, 1.0), (12, -1.0), (14, 1.0)] {
        tri[at] = v;
    }
    let negative = GrowingEkf::<Pose<f64>, Vector2<f64>>::from_snapshot(
        Pose { x: 0.0, y: 0.0, heading: 0.0 },
        vec![Vector2::zeros()],
        &tri,
    );
    assert!(matches!(negative, Err(Error::NegativeVariance { index: 3, .. })));
    // diagonal fine, but the (3, 0) correlation is 2: indefinite
    tri[12] = 1.0;
    tri[3] = 2.0;
    let indefinite = GrowingEkf::<Pose<f64>, Vector2<f64>>::from_snapshot(
        Pose { x: 0.0, y: 0.0, heading: 0.0 },
        vec![Vector2::zeros()],
        &tri,
    );
    assert!(matches!(indefinite, Err(Error::NotPositiveDefinite { .. })));
    let text = text.replacen("\"covariance\":[", "\"covariance\":[NaN,", 1);
    assert!(serde_json::from_str::<GrowingEkf<Pose<f64>, Vector2<f64>>>(&text).is_err());
    // the packed layout: column by column, the diagonal first in each
    tri[3] = 0.0;
    let ok = GrowingEkf::<Pose<f64>, Vector2<f64>>::from_snapshot(
        Pose { x: 0.0, y: 0.0, heading: 0.0 },
        vec![Vector2::zeros()],
        &tri,
    )
    .unwrap();
    assert!((0..5).all(|i| (ok.covariance(i, i) - 1.0).abs() < 1e-15));
    let _ = ok.fixed().oplus(&Vector3::zeros());
}

/// A perfect reading (`R = 0`) of a block known exactly: `P - K Uᵀ` rounded
/// the updated variance below zero in about 45 % of these cases (a
/// reviewer's reproduction), and the update was refused. `R` is lost in
/// `S` there, so the columns the reading touches now come from the Joseph
/// form (`growing/update.rs`): every update is taken, its variances are
/// not negative, and its snapshot reads back (a filter whose own snapshot
/// it would refuse must not be made). A refusal still changes nothing.
#[test]
fn a_perfect_reading_of_an_exact_block_is_a_covariance() {
    struct Offset(f64);
    impl Measurement<Joint<f64, f64, 2>> for Offset {
        type Output = f64;
        fn measure<T: Real>(&self, x: &Joint<T, T, 2>) -> T {
            x.block - x.fixed
        }
        fn noise(&self, _x: &Joint<f64, f64, 2>) -> Cov<f64> {
            nalgebra::Matrix1::new(self.0)
        }
    }
    let mut refused = 0;
    for k in 0..200 {
        let mut g = GrowingEkf::<f64, f64>::new(0.0, nalgebra::Matrix1::new(0.1)).unwrap();
        g.push(1.0, nalgebra::Matrix1::new(0.4)).unwrap();
        g.update(0, &Offset(0.0), &(1.0 + 0.01 * k as f64)).unwrap();
        g.push(2.0, nalgebra::Matrix1::new(0.0)).unwrap();
        let before = serde_json::to_string(&g).unwrap();
        match g.update(1, &Offset(0.0), &(2.5 + 0.003 * k as f64)) {
            Ok(_) => {
                // accepted: a covariance, whose snapshot reads back
                assert!((0..3).all(|i| g.covariance(i, i) >= 0.0), "k = {k}");
                let text = serde_json::to_string(&g).unwrap();
                assert!(serde_json::from_str::<GrowingEkf<f64, f64>>(&text).is_ok());
            }
            Err(e) => {
                assert!(matches!(e, Error::NegativeVariance { what: "updated covariance P", .. }), "{e}");
                assert_eq!(serde_json::to_string(&g).unwrap(), before);
                refused += 1;
            }
        }
    }
    assert_eq!(refused, 0);
}

// ---------------------------------------------------------------------------
// The compressed filter (Guivant and Nebot 2001) against the full one
// ---------------------------------------------------------------------------

/// A ring of landmarks, the robot driving round inside it.
fn ring(n: usize) -> Vec<Vector2<f64>> {
    (0..n)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / n as f64;
            Vector2::new(8.0 * a.cos() + 0.3 * (i % 3) as f64, 8.0 * a.sin())
        })
        .collect()
}

fn assert_close(a: &GrowingEkf<Pose<f64>, Vector2<f64>>, b: &GrowingEkf<Pose<f64>, Vector2<f64>>, step: &str) {
    assert_eq!(a.len(), b.len(), "{step}: blocks");
    let scale = (0..b.dim()).map(|i| b.covariance(i, i)).fold(0.0, f64::max);
    for i in 0..b.dim() {
        for j in 0..=i {
            let (x, y) = (a.covariance(i, j), b.covariance(i, j));
            assert!((x - y).abs() <= 1e-10 * scale, "{step}: P({i}, {j}) = {x:e} against {y:e}");
        }
    }
    let f = |g: &GrowingEkf<Pose<f64>, Vector2<f64>>| {
        let mut v = vec![g.fixed().x, g.fixed().y, g.fixed().heading];
        g.blocks().iter().for_each(|b| v.extend(b.iter()));
        v
    };
    for (x, y) in f(a).iter().zip(&f(b)) {
        assert!((x - y).abs() <= 1e-10 * (1.0 + y.abs()), "{step}: state {x} against {y}");
    }
}

/// The compressed filter's whole map after leaving an area is the full
/// filter's (the paper's claim: the same estimate, to rounding), with
/// landmarks made inside areas, readings of the area only, and areas
/// re-entered every few steps; inside an area its local filter is the full
/// filter's fixed part and area blocks.
#[test]
fn the_compressed_filter_leaves_each_area_where_the_full_filter_is() {
    let truth = ring(16);
    let start = GrowingEkf::new(Pose { x: 0.0, y: 0.0, heading: 0.0 }, Matrix3::zeros()).unwrap();
    let (mut full, mut compressed) = (start.clone(), CompressedEkf::new(start));
    let mut rng = SplitMix64::new(7);
    let mut robot = Pose { x: 0.0, y: 0.0, heading: 0.0 };
    // the whole place of each true landmark once made
    let mut made: Vec<Option<usize>> = vec![None; truth.len()];
    let (mut areas, mut outside) = (0, 0);
    for step in 0..120 {
        let u = Drive { v: 1.0, w: 0.25 };
        robot = Unicycle.predict::<f64>(&robot, &u, 0.5);
        full.predict(&Unicycle, &u, 0.5).unwrap();
        compressed.predict(&Unicycle, &u, 0.5).unwrap();
        if step % 10 == 0 {
            // a new area: the made landmarks within 9 m of the robot's estimate
            compressed.leave().unwrap();
            assert_close(compressed.whole().unwrap(), &full, &format!("leaving at step {step}"));
            let at = compressed.local().fixed();
            let near: Vec<usize> = (0..compressed.whole_len())
                .filter(|&p| (compressed.local().block(p) - Vector2::new(at.x, at.y)).norm() < 9.0)
                .collect();
            compressed.enter(&near).unwrap();
            areas += 1;
            outside = outside.max(compressed.whole_len() - near.len());
        }
        for (i, l) in truth.iter().enumerate() {
            let true_joint = Joint::<Pose<f64>, Vector2<f64>, 5>::new(robot, *l);
            let mut z = Sighting.measure(&true_joint);
            if z.range > 6.0 {
                continue;
            }
            z.range += 0.1 * rng.normal();
            z.bearing += 0.02 * rng.normal();
            let local = (0..compressed.local().len()).find(|&b| compressed.whole_place(b) == made[i]);
            match (made[i], local) {
                (None, _) => {
                    let place = full.augment(&Sighting, &z).unwrap();
                    let index = compressed.augment(&Sighting, &z).unwrap();
                    assert_eq!(compressed.whole_place(index), Some(place));
                    made[i] = Some(place);
                }
                (Some(place), Some(index)) => {
                    let a = full.update(place, &Sighting, &z).unwrap();
                    let b = compressed.update(index, &Sighting, &z).unwrap();
                    assert!((a.nis - b.nis).abs() <= 1e-9 * (1.0 + a.nis), "step {step}: NIS {} {}", a.nis, b.nis);
                }
                // outside the area: not seen (the areas are wider than the sensor's range)
                (Some(_), None) => panic!("step {step}: landmark {i} in range but outside the area"),
            }
        }
        // inside the area, the local filter is the full filter's restriction
        let local = compressed.local();
        assert!(
            (local.fixed().x - full.fixed().x).abs() < 1e-10
                && (local.fixed().heading - full.fixed().heading).abs() < 1e-10
        );
        for b in 0..local.len() {
            let w = compressed.whole_place(b).unwrap();
            assert!((local.block(b) - full.block(w)).norm() < 1e-10, "step {step}: block {b}");
            let (ol, ow) = (local.offset(b), full.offset(w));
            assert!((local.covariance(ol, 0) - full.covariance(ow, 0)).abs() < 1e-10);
        }
    }
    // the check means something: areas left landmarks out, and landmarks
    // were made inside them
    assert!(areas == 12 && outside >= 3 && full.len() >= 8, "{areas} areas, {outside} outside, {}", full.len());
    let whole = compressed.into_whole().unwrap();
    assert_close(&whole, &full, "end");
}

/// The compressed filter's own bad input: places past the end or given
/// twice are refused before the area changes, and a bad reading in an area
/// changes nothing (the local filter, the auxiliary matrices: the whole map
/// after leaving is the same as without the bad reading).
#[test]
fn the_compressed_filter_refuses_bad_areas_and_bad_readings() {
    let g = growing();
    let mut c = CompressedEkf::new(g.clone());
    assert!(matches!(c.enter(&[0, 3]), Err(Error::NoSuchBlock { index: 3, len: 3 })));
    assert!(matches!(c.enter(&[1, 1]), Err(Error::InvalidParameter { .. })));
    assert!(!c.in_area());
    c.enter(&[1]).unwrap();
    let mut twin = c.clone();
    let z = RangeBearing { range: 5.0, bearing: 0.2 };
    c.update(0, &Sighting, &z).unwrap();
    twin.update(0, &Sighting, &z).unwrap();
    let nan = RangeBearing { range: f64::NAN, bearing: 0.0 };
    assert!(matches!(c.update(0, &Sighting, &nan), Err(Error::NonFinite { .. })));
    assert!(matches!(c.update(1, &Sighting, &z), Err(Error::NoSuchBlock { index: 1, len: 1 })));
    assert!(matches!(c.predict(&Unicycle, &Drive { v: 1.0, w: 0.0 }, -1.0), Err(Error::InvalidTimeStep { .. })));
    assert!(c.augment(&Sighting, &nan).is_err());
    assert_eq!(c.whole_len(), 3);
    assert_eq!(json(&c.into_whole().unwrap()), json(&twin.into_whole().unwrap()));
}
