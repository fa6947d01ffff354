//! The error type of the tracking crate: every failure named, with the line
//! of the file when it comes from one.

/// What went wrong in tracking, reading or scoring.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrackingError {
    /// A box with a non-finite coordinate, or a negative or zero size.
    #[error("invalid box: {reason}")]
    InvalidBox {
        /// What is wrong with it.
        reason: &'static str,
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
    /// A cost matrix whose size does not match its data.
    #[error("cost matrix of {rows} x {cols} given {len} values")]
    CostShape {
        /// Rows declared.
        rows: usize,
        /// Columns declared.
        cols: usize,
        /// Values given.
        len: usize,
    },
    /// A cost that is NaN or minus infinity (plus infinity means "forbidden").
    #[error("cost at ({row}, {col}) is {value}: costs must be finite or +inf")]
    InvalidCost {
        /// Row of the cost.
        row: usize,
        /// Column of the cost.
        col: usize,
        /// The value.
        value: f64,
    },
    /// A frame a tracker refused in [`run`](crate::tracker::run): which
    /// frame, and why (the tracker is as it was before that frame).
    #[error("frame {frame}: {source}")]
    Frame {
        /// The frame, 1-based.
        frame: u32,
        /// What was wrong with it.
        source: Box<TrackingError>,
    },
    /// Ground truth with no objects: MOTA, IDF1 and HOTA divide by its
    /// size and mean nothing.
    #[error("the ground truth has no objects to score against")]
    EmptyGroundTruth,
    /// The per-object Kalman filter refused a step.
    #[error("track filter: {0}")]
    Filter(#[from] estim_core::Error),
    /// A line of a MOTChallenge file that cannot be read.
    #[error("line {line}: {reason}")]
    Malformed {
        /// 1-based line number.
        line: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// A box on a line of a MOTChallenge file that is not a box.
    #[error("line {line}: {reason}")]
    BadBox {
        /// 1-based line number.
        line: usize,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// Frames that go backwards in a file that must be sorted by frame.
    #[error("line {line}: frame {frame} after frame {previous} (frames must not decrease)")]
    FrameOrder {
        /// 1-based line number.
        line: usize,
        /// The frame on this line.
        frame: u32,
        /// The frame on the line before.
        previous: u32,
    },
    /// A row of ground truth or results without an id (`-1`, a
    /// detection's): it cannot be matched to an object.
    #[error("{what}: a row of frame {frame} has no id (-1); every object scored needs one")]
    MissingId {
        /// Which input ("ground truth" or "results").
        what: &'static str,
        /// The frame.
        frame: u32,
    },
    /// An id that appears twice in one frame of ground truth or results.
    #[error("{what}: id {id} appears twice in frame {frame}")]
    DuplicateId {
        /// Which input ("ground truth" or "results").
        what: &'static str,
        /// The id.
        id: u64,
        /// The frame.
        frame: u32,
    },
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The operating system's error.
        source: std::io::Error,
    },
}
