//! GTSAM's planar SLAM dataset format (its `victoria_park.txt`): one record
//! per line, space separated,
//!
//! - `ODOMETRY i j dx dy dθ c11 c12 c13 c22 c23 c33`: the motion from pose
//!   `i` to pose `j` in pose `i`'s frame, and the upper triangle of its
//!   covariance;
//! - `LANDMARK i j x y c11 c12 c22`: landmark `j` seen from pose `i` at
//!   `(x, y)` in the vehicle frame, and the upper triangle of that point's
//!   covariance.
//!
//! Fields are separated by any whitespace (as GTSAM reads them), each line
//! deserialised by serde through the csv crate's records; a bad line is
//! reported by its number.

use estim_core::check_covariance;
use estim_robot::Increment;
use nalgebra::{Matrix2, Matrix3};
use std::io::{BufRead, Read};
use std::path::Path;

/// One line of a dataset.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Record {
    /// The motion from pose `from` to pose `to`.
    Odometry {
        /// The line it was read from (1-based).
        line: u64,
        /// The pose it starts from.
        from: u64,
        /// The pose it ends at.
        to: u64,
        /// The motion in `from`'s frame, with its covariance.
        increment: Increment,
    },
    /// A landmark seen from a pose.
    Landmark {
        /// The line it was read from (1-based).
        line: u64,
        /// The pose it was seen from.
        pose: u64,
        /// The landmark's id (its true identity in Victoria Park).
        landmark: u64,
        /// Where it was seen, in the vehicle frame (x forward, y left).
        at: nalgebra::Vector2<f64>,
        /// The covariance of `at`.
        covariance: Matrix2<f64>,
    },
}

/// A dataset: its records in file order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Dataset {
    /// Every record, in the order of the file.
    pub records: Vec<Record>,
}

impl Dataset {
    /// The number of odometry records.
    pub fn odometry_count(&self) -> usize {
        self.records.iter().filter(|r| matches!(r, Record::Odometry { .. })).count()
    }

    /// The number of landmark sightings.
    pub fn sighting_count(&self) -> usize {
        self.records.len() - self.odometry_count()
    }
}

/// What went wrong reading a dataset.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// The file could not be opened or read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The reason.
        source: std::io::Error,
    },
    /// A line that is not a record of the format.
    #[error("line {line}: {message}")]
    Line {
        /// The line's number (1-based).
        line: u64,
        /// What is wrong with it.
        message: String,
    },
}

type OdometryRow = (String, u64, u64, f64, f64, f64, f64, f64, f64, f64, f64, f64);
type LandmarkRow = (String, u64, u64, f64, f64, f64, f64, f64);

/// Reads the dataset at `path`.
///
/// # Errors
///
/// [`DatasetError::Io`] when the file cannot be opened, [`DatasetError::Line`]
/// for a line that cannot be read, of another kind, with a field missing or
/// extra, a field that is not a number (or not finite), or a covariance
/// that is not one.
pub fn read_dataset(path: impl AsRef<Path>) -> Result<Dataset, DatasetError> {
    let path = path.as_ref();
    let file =
        std::fs::File::open(path).map_err(|source| DatasetError::Io { path: path.display().to_string(), source })?;
    parse_dataset(std::io::BufReader::new(file))
}

/// Reads a dataset from any reader (see [`read_dataset`]).
///
/// ```
/// use estim_slam::{Record, dataset::parse_dataset};
/// let text = "ODOMETRY 0 1 0.5 0 0.01 0.0001 0 0 4e-06 0 4e-06\nLANDMARK 1 9 3.0 4.0 0.4 0 0.4\n";
/// let data = parse_dataset(text.as_bytes()).unwrap();
/// assert!(matches!(data.records[1], Record::Landmark { pose: 1, landmark: 9, .. }));
/// let bad = parse_dataset("ODOMETRY 0 1 0.5 zero 0.01 0.0001 0 0 4e-06 0 4e-06\n".as_bytes());
/// assert_eq!(bad.unwrap_err().to_string().split(':').next(), Some("line 1"));
/// ```
///
/// # Errors
///
/// As [`read_dataset`], without the file.
pub fn parse_dataset(reader: impl Read) -> Result<Dataset, DatasetError> {
    let mut records = Vec::new();
    // lines are split here (so that CRLF endings, blank lines, tabs and runs
    // of spaces are read as GTSAM reads them, and every line keeps its
    // number); each line's fields become a csv record, deserialised by serde
    for (index, text) in std::io::BufReader::new(reader).lines().enumerate() {
        let line = index as u64 + 1;
        let text = text.map_err(|e| DatasetError::Line { line, message: e.to_string() })?;
        let fields: Vec<&str> = text.split_whitespace().collect();
        let bad = |message: String| DatasetError::Line { line, message };
        let row = csv::StringRecord::from(fields.clone());
        match fields.first().copied() {
            Some("ODOMETRY") => {
                if fields.len() != 12 {
                    return Err(bad(format!("an ODOMETRY record has 12 fields, this one {}", fields.len())));
                }
                let (_, from, to, dx, dy, dtheta, c11, c12, c13, c22, c23, c33): OdometryRow = row
                    .deserialize(None)
                    .map_err(|e| bad(format!("an ODOMETRY record needs `i j dx dy dθ` and 6 covariances: {e}")))?;
                finite(&[dx, dy, dtheta, c11, c12, c13, c22, c23, c33]).map_err(bad)?;
                let covariance = Matrix3::new(c11, c12, c13, c12, c22, c23, c13, c23, c33);
                check_covariance("odometry covariance", &covariance, true).map_err(|e| bad(e.to_string()))?;
                records.push(Record::Odometry { line, from, to, increment: Increment { dx, dy, dtheta, covariance } });
            }
            Some("LANDMARK") => {
                if fields.len() != 8 {
                    return Err(bad(format!("a LANDMARK record has 8 fields, this one {}", fields.len())));
                }
                let (_, pose, landmark, x, y, c11, c12, c22): LandmarkRow = row
                    .deserialize(None)
                    .map_err(|e| bad(format!("a LANDMARK record needs `i j x y` and 3 covariances: {e}")))?;
                finite(&[x, y, c11, c12, c22]).map_err(bad)?;
                let covariance = Matrix2::new(c11, c12, c12, c22);
                check_covariance("landmark covariance", &covariance, false).map_err(|e| bad(e.to_string()))?;
                records.push(Record::Landmark { line, pose, landmark, at: nalgebra::Vector2::new(x, y), covariance });
            }
            None => {}
            Some(other) => return Err(bad(format!("unknown record `{other}` (expected ODOMETRY or LANDMARK)"))),
        }
    }
    Ok(Dataset { records })
}

fn finite(values: &[f64]) -> Result<(), String> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(k) => Err(format!("value {} of the record is not finite", k + 1)),
        None => Ok(()),
    }
}
