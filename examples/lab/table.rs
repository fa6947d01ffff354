//! The real-data examples' tables (Plaza, KITTI, PX4 logs): CSV read with
//! the `csv` crate into serde rows, one row type per file, each row with
//! its line number; every failure names the file and the line.
//!
//! Column names are matched trimmed and in lower case (the files disagree
//! on case), in any order, extra columns ignored. A file whose header has
//! no comma is split on runs of whitespace (KITTI's text files). Numbers
//! are [`Finite`]: NaN and infinities are refused where they are read.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Deserializer};
use std::fmt;
use std::path::{Path, PathBuf};

/// A row of type `T` and the line it was read from (1-based).
#[derive(Clone, Debug)]
pub struct Row<T> {
    /// The file's line number.
    pub line: usize,
    /// The row.
    pub value: T,
}

/// What went wrong reading a table.
#[derive(Debug)]
pub enum TableError {
    /// The file could not be read.
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// No header, or no data lines under it.
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The header lacks a column the row type needs.
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The column.
        column: String,
    },
    /// A line the reader or the row type refused: too few cells, or a cell
    /// that is not a finite number.
    Line {
        /// The file.
        path: PathBuf,
        /// The line (1-based).
        line: usize,
        /// What was wrong, as the csv reader says it.
        message: String,
    },
}

impl fmt::Display for TableError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TableError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            TableError::Empty { path } => write!(f, "{}: no data lines", path.display()),
            TableError::MissingColumn { path, column } => write!(f, "{}: no column {column:?}", path.display()),
            TableError::Line { path, line, message } => write!(f, "{}:{line}: {message}", path.display()),
        }
    }
}

impl std::error::Error for TableError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            TableError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

impl TableError {
    /// The line the error is on, when it is on one.
    pub fn line(&self) -> Option<usize> {
        match self {
            TableError::Line { line, .. } => Some(*line),
            _ => None,
        }
    }
}

/// A finite `f64` cell: NaN, infinities and text are refused.
#[derive(Clone, Copy, Debug, PartialEq, PartialOrd)]
pub struct Finite(pub f64);

impl<'de> Deserialize<'de> for Finite {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = f64::deserialize(d)?;
        if v.is_finite() { Ok(Finite(v)) } else { Err(serde::de::Error::custom(format!("{v} is not a finite number"))) }
    }
}

/// Reads the table at `path` into rows of `T`, whose field names (or serde
/// renames) are the columns it needs, in lower case.
///
/// # Errors
///
/// [`TableError`], naming the file and, for a bad line, its number.
pub fn read<T: DeserializeOwned>(path: &Path) -> Result<Vec<Row<T>>, TableError> {
    let text = std::fs::read_to_string(path).map_err(|source| TableError::Io { path: path.into(), source })?;
    // the reader skips blank lines and counts only the rest, so the file's
    // line numbers come from here: record k is non-blank line k + 1 (the
    // files hold no quoted line breaks)
    let lines: Vec<usize> =
        text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()).map(|(k, _)| k + 1).collect();
    let header = text.lines().find(|l| !l.trim().is_empty()).ok_or(TableError::Empty { path: path.into() })?;
    // whitespace-separated files become comma-separated line for line
    let text = if header.contains(',') {
        text
    } else {
        text.lines().map(|l| l.split_whitespace().collect::<Vec<_>>().join(",")).collect::<Vec<_>>().join("\n")
    };
    let line_of = |record: u64| lines.get(record as usize).copied().unwrap_or(0);
    let mut reader = csv::ReaderBuilder::new().trim(csv::Trim::All).flexible(true).from_reader(text.as_bytes());
    let headers = reader
        .headers()
        .map_err(|e| line_error(path, &e, &line_of))?
        .iter()
        .map(|h| h.to_ascii_lowercase())
        .collect::<csv::StringRecord>();
    reader.set_headers(headers.clone());
    let mut rows = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| line_error(path, &e, &line_of))?;
        let line = line_of(record.position().map_or(0, |p| p.record()));
        let value = record.deserialize::<T>(Some(&headers)).map_err(|e| {
            let message = e.to_string();
            // a column the header lacks is the file's fault, not the line's
            match message.split("missing field `").nth(1).and_then(|m| m.split('`').next()) {
                Some(column) if !headers.iter().any(|h| h == column) => {
                    TableError::MissingColumn { path: path.into(), column: column.to_string() }
                }
                _ => TableError::Line { path: path.into(), line, message: cell_message(&e, &headers, &record) },
            }
        })?;
        rows.push(Row { line, value });
    }
    if rows.is_empty() {
        return Err(TableError::Empty { path: path.into() });
    }
    Ok(rows)
}

/// The first row whose time (`time` of it) goes back from the previous
/// row's (or, `strictly`, does not move forward): its line, its time and
/// the previous one.
pub fn time_out_of_order<T>(rows: &[Row<T>], time: impl Fn(&T) -> f64, strictly: bool) -> Option<(usize, f64, f64)> {
    rows.windows(2).find_map(|w| {
        let (previous, t) = (time(&w[0].value), time(&w[1].value));
        (t < previous || (strictly && t == previous)).then_some((w[1].line, t, previous))
    })
}

fn line_error(path: &Path, e: &csv::Error, line_of: &impl Fn(u64) -> usize) -> TableError {
    let line = line_of(e.position().map_or(0, |p| p.record()));
    TableError::Line { path: path.into(), line, message: e.to_string() }
}

/// The deserialiser's complaint without the position (the error carries
/// the line already), naming the column by its header; a [`Finite`]
/// refusal does not say its column, which is then the first cell holding a
/// number that is not finite.
fn cell_message(e: &csv::Error, headers: &csv::StringRecord, record: &csv::StringRecord) -> String {
    let csv::ErrorKind::Deserialize { err, .. } = e.kind() else { return e.to_string() };
    if matches!(err.kind(), csv::DeserializeErrorKind::UnexpectedEndOfRow) {
        return format!("{} cells, the header has {}", record.len(), headers.len());
    }
    let column = err.field().and_then(|k| headers.get(k as usize)).or_else(|| {
        record.iter().position(|c| c.parse::<f64>().is_ok_and(|v| !v.is_finite())).and_then(|k| headers.get(k))
    });
    match column {
        Some(column) => format!("column `{column}`: {}", err.kind()),
        None => err.kind().to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Deserialize, Debug)]
    struct Fix {
        t: Finite,
        x: Finite,
        #[serde(default)]
        note: Option<Finite>,
    }

    fn write(name: &str, text: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("estim_lab_table_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    /// Columns by name in any case and order, extra ones ignored, blank
    /// lines skipped, whitespace-separated files too; the line numbers are
    /// the file's.
    #[test]
    fn rows_with_their_lines() {
        let path = write("a.csv", "X, extra ,T\n1.5, 9, 0.1\n\n2.5,9,0.2\n");
        let rows: Vec<Row<Fix>> = read(&path).unwrap();
        assert_eq!(
            rows.iter().map(|r| (r.line, r.value.x.0, r.value.t.0)).collect::<Vec<_>>(),
            [(2, 1.5, 0.1), (4, 2.5, 0.2)]
        );
        let path = write("b.txt", "t   x\n0.1  1.5\n0.2\t2.5\n");
        let rows: Vec<Row<Fix>> = read(&path).unwrap();
        assert_eq!(rows[1].line, 3);
        assert!(rows[1].value.note.is_none());
    }

    /// Each failure names the file and the line: a NaN, text, a short line,
    /// a missing column, an empty file.
    #[test]
    fn bad_lines_by_number() {
        for (text, line, says) in [
            ("t,x\n0.1,1\n0.2,NaN\n", 3, "column `x`"),
            ("t,x\n0.1,one\n", 2, "column `x`"),
            ("t,x\n0.1,1\n0.2\n", 3, "1 cells, the header has 2"),
        ] {
            let e = read::<Fix>(&write("c.csv", text)).unwrap_err();
            assert_eq!(e.line(), Some(line), "{text:?}: {e}");
            assert!(e.to_string().contains(&format!("c.csv:{line}:")) && e.to_string().contains(says), "{e}");
        }
        let e = read::<Fix>(&write("d.csv", "t,y\n0.1,1\n")).unwrap_err();
        assert!(matches!(&e, TableError::MissingColumn { column, .. } if column == "x"), "{e}");
        assert!(matches!(read::<Fix>(&write("e.csv", "t,x\n")), Err(TableError::Empty { .. })));
        assert!(matches!(read::<Fix>(&write("f.csv", "")), Err(TableError::Empty { .. })));
    }
}
