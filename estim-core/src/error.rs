//! The error type: every way a call can fail, named precisely.

/// What went wrong. A filter method that returns an error has left the filter
/// exactly as it was before the call.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A number that must be finite was NaN or infinite.
    #[error("{what} is not finite (NaN or infinite)")]
    NonFinite {
        /// Which input or result.
        what: &'static str,
    },
    /// A matrix that must be symmetric positive definite is not.
    #[error("{what} is not positive definite (Cholesky failed)")]
    NotPositiveDefinite {
        /// Which matrix.
        what: &'static str,
    },
    /// A matrix that must be symmetric is not.
    #[error("{what} is not symmetric: entry ({row}, {col}) differs from its transpose by {difference:e}")]
    NotSymmetric {
        /// Which matrix.
        what: &'static str,
        /// The row of the worst entry.
        row: usize,
        /// The column of the worst entry.
        col: usize,
        /// `|m[row, col] - m[col, row]|`.
        difference: f64,
    },
    /// A variance (a diagonal entry) is negative.
    #[error("{what} has a negative variance {value:e} at index {index}")]
    NegativeVariance {
        /// Which matrix.
        what: &'static str,
        /// The diagonal index.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// A size read at run time does not fit the type.
    #[error("{what} has dimension {found}, expected {expected}")]
    Dimension {
        /// Which input.
        what: &'static str,
        /// The dimension the type needs.
        expected: usize,
        /// The dimension given.
        found: usize,
    },
    /// A time step that is negative or not finite.
    #[error("time step dt = {dt} is invalid: it must be finite and not negative")]
    InvalidTimeStep {
        /// The offending step.
        dt: f64,
    },
    /// A parameter outside its valid range.
    #[error("parameter {what} = {value} is out of range: {expected}")]
    InvalidParameter {
        /// Which parameter.
        what: &'static str,
        /// The value given.
        value: f64,
        /// What it must be.
        expected: &'static str,
    },
    /// A measurement's time is outside the history a filter keeps: older
    /// than its window, or later than its present.
    #[error("measurement time {time} s is outside the history window [{earliest}, {latest}] s")]
    OutOfWindow {
        /// The measurement's time.
        time: f64,
        /// The oldest time the history can still rewind to.
        earliest: f64,
        /// The filter's present time.
        latest: f64,
    },
    /// A gate built for one measurement dimension used on another.
    #[error("the gate was built for {gate} degrees of freedom but the measurement has {measurement}")]
    GateDimension {
        /// The gate's degrees of freedom.
        gate: usize,
        /// The measurement's dimension.
        measurement: usize,
    },
    /// Too few samples for a statistic (a variance needs two, an
    /// autocorrelation at lag `k` needs more than `k`).
    #[error("{what} needs at least {needed} samples, got {found}")]
    NotEnoughData {
        /// Which statistic.
        what: &'static str,
        /// The fewest samples it needs.
        needed: usize,
        /// The samples given.
        found: usize,
    },
    /// A model's Jacobian disagrees with central differences at a point
    /// ([`check_process_jacobian`](crate::jacobian::check_process_jacobian)).
    #[error("the {which} Jacobian's entry ({row}, {col}) is {value:e}, central differences give {numeric:e}")]
    JacobianMismatch {
        /// `"derived"` (by autodiff) or `"analytic"` (the model's own).
        which: &'static str,
        /// The output tangent index.
        row: usize,
        /// The input tangent index.
        col: usize,
        /// The entry of the Jacobian checked.
        value: f64,
        /// The entry by central differences.
        numeric: f64,
    },
    /// A block of a growing state that does not exist
    /// (`estim_core::growing::GrowingEkf`, feature `growing`).
    #[error("block {index} does not exist: the state has {len} blocks")]
    NoSuchBlock {
        /// The index asked for.
        index: usize,
        /// How many blocks there are.
        len: usize,
    },
    /// A finite input whose statistic overflows: an innovation so large
    /// that its NIS is infinite, taken by a sensor without a gate (a gated
    /// sensor rejects it as an outlier instead).
    #[error(
        "{what} overflowed: a finite but enormous innovation (an outlier; give the sensor a gate to reject such readings)"
    )]
    Overflow {
        /// What overflowed.
        what: &'static str,
    },
    /// A snapshot that could not be written, or read back: malformed JSON,
    /// a field missing or of the wrong type, or a check on read-back that
    /// refused it (its message says which).
    #[error("snapshot refused: {message}")]
    Snapshot {
        /// What was wrong (and where, for one read back).
        message: String,
        /// Where in the text (1-based; 0 when writing failed).
        line: usize,
        /// The column there (1-based; 0 when writing failed).
        column: usize,
    },
}
