//! EKF-SLAM for estim: a robot and a map of landmarks in one growing
//! state ([`GrowingEkf`](estim_core::growing::GrowingEkf), its covariance on
//! faer), range-bearing sensing of point landmarks, association by nearest
//! neighbour or JCBB, Guivant and Nebot's compressed filter in local areas
//! ([`Slam::enter_area`], [`LocalAreas`]), and the reader of GTSAM's planar
//! SLAM datasets (Victoria Park).
//!
//! The models are estim's as everywhere: the robot moves by any `Process`
//! on its pose (estim-robot's unicycle, odometry or pose increments), a
//! sighting is a `Measurement` of the pose and one landmark, a new landmark
//! comes from its `InverseMeasurement`; every Jacobian is derived unless the
//! model gives it.
//!
//! ```
//! use estim_core::growing::GrowingEkf;
//! use estim_robot::{Compounding, Increment, Pose, RangeBearing};
//! use estim_slam::{RangeBearingSensor, Slam, Sighting};
//! use nalgebra::{Matrix3, Vector2};
//!
//! let mut slam = Slam::new(GrowingEkf::<Pose<f64>, Vector2<f64>>::new(Pose::new(0.0, 0.0, 0.0), Matrix3::zeros()).unwrap()).unwrap();
//! let sensor = RangeBearingSensor::new(0.1, 0.01).unwrap();
//! assert_eq!(slam.observe(7, &sensor, &RangeBearing { range: 5.0, bearing: 0.0 }).unwrap(), Sighting::Made { id: 7 });
//! let step = Increment { dx: 1.0, dy: 0.0, dtheta: 0.0, covariance: Matrix3::identity() * 1e-2 };
//! slam.predict(&Compounding, &step, 1.0).unwrap();
//! // the tree is 4 m ahead now: the odometry was right, and the sighting agrees
//! let seen = slam.observe(7, &sensor, &RangeBearing { range: 4.0, bearing: 0.0 }).unwrap();
//! assert!(matches!(seen, Sighting::Fused { id: 7, .. }));
//! assert!((slam.robot().x - 1.0).abs() < 1e-9);
//! ```
#![deny(missing_docs)]

pub mod area;
pub mod association;
pub mod dataset;
pub mod map;
pub mod run;
pub mod sensor;
pub mod sim;

pub use area::LocalAreas;
pub use association::{Association, Gates};
pub use dataset::{Dataset, DatasetError, Record, read_dataset};
pub use map::{FirstEstimateMotion, Sighting, Slam};
pub use run::{NoiseScale, Run, RunOptions, SensorModel, dead_reckoning, gtsam_sensor, reading, run_slam};
pub use sensor::{Point, PointSensor, PoseAndPoint, RangeBearingSensor};
pub use sim::{SimConfig, SimFilter, SimRun, SimStep, World, run_simulation, simulate};
