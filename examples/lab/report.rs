//! What an example's run hands back: its full text, a one-line headline for
//! the tour, and the plots it wrote. Plus the aligned tables they print.
#![allow(dead_code)] // each example uses the part it needs

use std::fmt;
use std::path::PathBuf;

/// The outcome of one example's run.
pub struct Report {
    /// The example's name (`cargo run --example NAME`).
    pub name: &'static str,
    /// The result in one line, for the tour's table.
    pub headline: String,
    /// Everything the example prints: tables and notes.
    pub body: String,
    /// The SVG files written.
    pub plots: Vec<PathBuf>,
}

impl Report {
    /// An empty report for example `name`.
    pub fn new(name: &'static str) -> Self {
        Self { name, headline: String::new(), body: String::new(), plots: Vec::new() }
    }

    /// Appends a line of text to the body.
    pub fn line(&mut self, text: impl AsRef<str>) {
        self.body.push_str(text.as_ref());
        self.body.push('\n');
    }

    /// Appends a table to the body, followed by a blank line.
    pub fn table(&mut self, table: &Table) {
        self.body.push_str(&table.to_string());
        self.body.push('\n');
    }

    /// Prints the body and where each plot went: what `examples/NAME.rs`
    /// shows.
    pub fn print(&self) {
        print!("{}", self.body);
        for p in &self.plots {
            println!("plot: {}", p.display());
        }
    }
}

/// A table printed with aligned columns: columns of numbers right-aligned,
/// the others left-aligned.
pub struct Table {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    /// A table with these column headers.
    pub fn new(header: &[&str]) -> Self {
        Self { header: header.iter().map(|h| h.to_string()).collect(), rows: Vec::new() }
    }

    /// Adds a row (cells beyond the header are dropped, missing ones blank).
    pub fn row<S: ToString>(&mut self, cells: impl IntoIterator<Item = S>) {
        let mut cells: Vec<String> = cells.into_iter().map(|c| c.to_string()).collect();
        cells.resize(self.header.len(), String::new());
        self.rows.push(cells);
    }
}

impl fmt::Display for Table {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let widths: Vec<usize> = (0..self.header.len())
            .map(|j| {
                self.rows
                    .iter()
                    .map(|r| r[j].chars().count())
                    .chain(std::iter::once(self.header[j].chars().count()))
                    .max()
                    .unwrap_or(0)
            })
            .collect();
        // a column of numbers is right-aligned, a column of words left-aligned
        let numeric: Vec<bool> = (0..self.header.len())
            .map(|j| {
                j > 0
                    && self
                        .rows
                        .iter()
                        .all(|r| r[j].is_empty() || r[j].starts_with(|c: char| c.is_ascii_digit() || "-+.".contains(c)))
            })
            .collect();
        let write_row = |f: &mut fmt::Formatter<'_>, cells: &[String]| -> fmt::Result {
            let mut line = String::new();
            for (j, (cell, w)) in cells.iter().zip(&widths).enumerate() {
                let pad = " ".repeat(w.saturating_sub(cell.chars().count()));
                if numeric[j] {
                    line.push_str(&format!("  {pad}{cell}"));
                } else {
                    line.push_str(&format!("  {cell}{pad}"));
                }
            }
            writeln!(f, "{}", line.trim_end())
        };
        write_row(f, &self.header)?;
        let rule: Vec<String> = widths.iter().map(|w| "-".repeat(*w)).collect();
        write_row(f, &rule)?;
        for r in &self.rows {
            write_row(f, r)?;
        }
        Ok(())
    }
}

/// Root mean square of a sequence.
pub fn rms(values: impl IntoIterator<Item = f64>) -> f64 {
    let (sum, n) = values.into_iter().fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    if n == 0 { f64::NAN } else { (sum / n as f64).sqrt() }
}

/// Arithmetic mean of a sequence.
pub fn mean(values: impl IntoIterator<Item = f64>) -> f64 {
    let (sum, n) = values.into_iter().fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if n == 0 { f64::NAN } else { sum / n as f64 }
}
