//! `results.csv` and `timings.csv`, written and flushed row by row so that
//! a run that stops keeps every row so far.
//!
//! Floats are written with Rust's shortest round-trip formatting (`{}`), so
//! the same run gives the same bytes; wall-clock figures go to
//! `timings.csv` only.

use std::fs::File;
use std::path::{Path, PathBuf};

use super::OutputError;

/// A CSV file written row by row, flushed after each.
#[derive(Debug)]
pub struct CsvLog {
    path: PathBuf,
    writer: csv::Writer<File>,
    columns: usize,
}

impl CsvLog {
    /// Creates `path` (truncating it) and writes the header.
    pub fn create(path: &Path, header: &[String]) -> Result<CsvLog, OutputError> {
        let writer = csv::Writer::from_path(path).map_err(|e| OutputError::csv(path, e))?;
        let mut log = CsvLog {
            path: path.to_owned(),
            writer,
            columns: header.len(),
        };
        log.write_fields(header.iter().map(String::as_str))?;
        Ok(log)
    }

    /// Writes one row of numbers; `None` leaves a cell empty. The row is
    /// padded with empty cells to the header's width.
    pub fn write_row(&mut self, cells: &[Option<f64>]) -> Result<(), OutputError> {
        let mut fields: Vec<String> = cells
            .iter()
            .map(|c| c.map_or_else(String::new, |v| v.to_string()))
            .collect();
        fields.resize(self.columns.max(fields.len()), String::new());
        self.write_fields(fields.iter().map(String::as_str))
    }

    fn write_fields<'a>(
        &mut self,
        fields: impl Iterator<Item = &'a str>,
    ) -> Result<(), OutputError> {
        self.writer
            .write_record(fields)
            .map_err(|e| OutputError::csv(&self.path, e))?;
        self.writer.flush().map_err(|source| OutputError::Io {
            path: self.path.clone(),
            source,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_use_shortest_round_trip_floats_and_empty_cells() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("r.csv");
        let mut log =
            CsvLog::create(&path, &["time".into(), "x".into(), "der(x)".into()]).expect("create");
        log.write_row(&[Some(0.0), Some(0.1), Some(1.0e-7)])
            .expect("row");
        log.write_row(&[Some(900.0), None]).expect("row");
        let text = std::fs::read_to_string(&path).expect("read");
        assert_eq!(text, "time,x,der(x)\n0,0.1,0.0000001\n900,,\n");
    }
}
