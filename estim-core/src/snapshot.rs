//! Snapshots as JSON text that read back to the same bits.
//!
//! estim's filters, histories, horizons and models are `serde`
//! serialisable; the filters, histories and horizons (and the growing
//! state, `Bounded`, `Lanes` and the trackers) check a snapshot when it is
//! read back, so a tampered one is refused. A model read back is the
//! caller's to trust: most are plain parameters. Restored mid-run, a snapshot continues **bit for bit**
//! when every float reads back to the bits it was written from. JSON
//! writers print the shortest decimal that reads back exactly, but
//! `serde_json`'s reader is exact only with its `float_roundtrip` feature:
//! without it, about four in ten snapshots of varied numbers come back
//! with some bits changed. estim depends on `serde_json` with that
//! feature, and Cargo turns a crate's features on for the whole build, so
//! a user's own plain `serde_json = "1"` reads exactly too; the two
//! functions below are the same calls, with estim's [`Error`]. (Another
//! format is the caller's affair: a binary one such as `bincode` is exact
//! by construction.)
//!
//! Cost: `O(size)` text, about 25 bytes per float.
//!
//! ```
//! use estim_core::snapshot::{from_json, to_json};
//! use estim_core::{Estimator, Kf};
//! use nalgebra::{Matrix2, Vector2};
//! let f = Kf::new(Vector2::new(0.1, 1.0 / 3.0), Matrix2::new(2.0, 0.3, 0.3, 0.7)).unwrap();
//! let json = to_json(&f).unwrap();
//! let back: Kf<Vector2<f64>> = from_json(&json).unwrap();
//! assert_eq!(back.state(), f.state());
//! assert_eq!(back.covariance(), f.covariance());
//! // a snapshot that fails its checks (a negative variance) is refused
//! let bad = json.replace("0.7", "-0.7");
//! assert!(matches!(from_json::<Kf<Vector2<f64>>>(&bad), Err(estim_core::Error::Snapshot { .. })));
//! ```

use crate::Error;
use serde::Serialize;
use serde::de::DeserializeOwned;

/// `value` as JSON text.
///
/// # Errors
///
/// [`Error::Snapshot`] when `value`'s serialisation fails (a map with
/// non-string keys; estim's own types never fail).
pub fn to_json<T: Serialize + ?Sized>(value: &T) -> Result<String, Error> {
    serde_json::to_string(value).map_err(|e| Error::Snapshot {
        message: format!("could not be written: {e}"),
        line: 0,
        column: 0,
    })
}

/// A value read back from [`to_json`]'s text, checked as its type checks
/// its snapshots.
///
/// # Errors
///
/// [`Error::Snapshot`] naming the line and column for malformed text, a
/// missing or mistyped field, or a snapshot its type's checks refuse.
pub fn from_json<T: DeserializeOwned>(json: &str) -> Result<T, Error> {
    serde_json::from_str(json).map_err(|e| Error::Snapshot {
        message: e.to_string(),
        line: e.line(),
        column: e.column(),
    })
}
