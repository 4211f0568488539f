//! A study's result table in memory, and its Parquet and CSV files. Every
//! column is nullable; a run that failed has nulls in its metric columns.

use super::StudyError;
use crate::files::write_atomically;
use arrow_array::builder::{
    BooleanBuilder, Float64Builder, Int64Builder, StringBuilder, UInt64Builder,
};
use arrow_array::{Array, ArrayRef, RecordBatch};
use arrow_schema::{DataType, Field, Schema};
use std::path::Path;
use std::sync::Arc;

/// The type of a column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColumnKind {
    /// Unsigned 64-bit (run index, seed).
    UInt,
    /// Signed 64-bit.
    Int,
    /// 64-bit float.
    Float,
    /// Boolean.
    Bool,
    /// UTF-8 text.
    Text,
}

impl ColumnKind {
    fn arrow(self) -> DataType {
        match self {
            ColumnKind::UInt => DataType::UInt64,
            ColumnKind::Int => DataType::Int64,
            ColumnKind::Float => DataType::Float64,
            ColumnKind::Bool => DataType::Boolean,
            ColumnKind::Text => DataType::Utf8,
        }
    }

    fn from_arrow(t: &DataType) -> Option<Self> {
        Some(match t {
            DataType::UInt64 => ColumnKind::UInt,
            DataType::Int64 => ColumnKind::Int,
            DataType::Float64 => ColumnKind::Float,
            DataType::Boolean => ColumnKind::Bool,
            DataType::Utf8 => ColumnKind::Text,
            _ => return None,
        })
    }
}

/// One value of a table.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    /// No value.
    Null,
    /// See [`ColumnKind::UInt`].
    UInt(u64),
    /// See [`ColumnKind::Int`].
    Int(i64),
    /// See [`ColumnKind::Float`].
    Float(f64),
    /// See [`ColumnKind::Bool`].
    Bool(bool),
    /// See [`ColumnKind::Text`].
    Text(String),
}

impl Cell {
    /// Bitwise equality (NaN equals NaN with the same bits).
    pub fn same(&self, other: &Cell) -> bool {
        match (self, other) {
            (Cell::Float(a), Cell::Float(b)) => a.to_bits() == b.to_bits(),
            _ => self == other,
        }
    }
}

/// Columns and rows.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    /// Name and type of each column.
    pub columns: Vec<(String, ColumnKind)>,
    /// Rows, one cell per column.
    pub rows: Vec<Vec<Cell>>,
}

impl Table {
    /// The index of column `name`.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|(n, _)| n == name)
    }

    fn batch(&self) -> Result<RecordBatch, arrow_schema::ArrowError> {
        let schema = Arc::new(Schema::new(
            self.columns
                .iter()
                .map(|(n, k)| Field::new(n, k.arrow(), true))
                .collect::<Vec<_>>(),
        ));
        let n = self.rows.len();
        let arrays: Vec<ArrayRef> = self
            .columns
            .iter()
            .enumerate()
            .map(|(c, (_, kind))| -> ArrayRef {
                let cells = self.rows.iter().map(|r| &r[c]);
                match kind {
                    ColumnKind::UInt => {
                        let mut b = UInt64Builder::with_capacity(n);
                        cells.for_each(|x| {
                            b.append_option(if let Cell::UInt(v) = x {
                                Some(*v)
                            } else {
                                None
                            })
                        });
                        Arc::new(b.finish())
                    }
                    ColumnKind::Int => {
                        let mut b = Int64Builder::with_capacity(n);
                        cells.for_each(|x| {
                            b.append_option(if let Cell::Int(v) = x { Some(*v) } else { None })
                        });
                        Arc::new(b.finish())
                    }
                    ColumnKind::Float => {
                        let mut b = Float64Builder::with_capacity(n);
                        cells.for_each(|x| {
                            b.append_option(if let Cell::Float(v) = x {
                                Some(*v)
                            } else {
                                None
                            })
                        });
                        Arc::new(b.finish())
                    }
                    ColumnKind::Bool => {
                        let mut b = BooleanBuilder::with_capacity(n);
                        cells.for_each(|x| {
                            b.append_option(if let Cell::Bool(v) = x {
                                Some(*v)
                            } else {
                                None
                            })
                        });
                        Arc::new(b.finish())
                    }
                    ColumnKind::Text => {
                        let mut b = StringBuilder::with_capacity(n, 16 * n);
                        cells.for_each(|x| {
                            b.append_option(if let Cell::Text(v) = x {
                                Some(v.as_str())
                            } else {
                                None
                            })
                        });
                        Arc::new(b.finish())
                    }
                }
            })
            .collect();
        RecordBatch::try_new(schema, arrays)
    }

    /// Writes the table as one Parquet file (snappy), through a temporary
    /// name so that `path` is whole or absent.
    pub fn write_parquet(&self, path: &Path) -> Result<(), StudyError> {
        let batch = self.batch().map_err(|e| StudyError::io(path, e))?;
        let props = parquet::file::properties::WriterProperties::builder()
            .set_compression(parquet::basic::Compression::SNAPPY)
            .build();
        let parquet_error = |e: parquet::errors::ParquetError| std::io::Error::other(e.to_string());
        Ok(write_atomically(path, |file| {
            let mut w = parquet::arrow::ArrowWriter::try_new(file, batch.schema(), Some(props))
                .map_err(parquet_error)?;
            w.write(&batch).map_err(parquet_error)?;
            w.close().map_err(parquet_error)?;
            Ok(())
        })?)
    }

    /// Reads a Parquet file written by [`Table::write_parquet`].
    pub fn read_parquet(path: &Path) -> Result<Self, StudyError> {
        let file = std::fs::File::open(path).map_err(|e| StudyError::io(path, e))?;
        let builder = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(file)
            .map_err(|e| StudyError::io(path, format!("not a readable Parquet file: {e}")))?;
        // The columns from the file's schema: a table of no rows has no batch.
        let mut table = Table::default();
        for f in builder.schema().fields() {
            let kind = ColumnKind::from_arrow(f.data_type()).ok_or_else(|| {
                StudyError::io(
                    path,
                    format!(
                        "column '{}' has type {}, which a study table does not use",
                        f.name(),
                        f.data_type()
                    ),
                )
            })?;
            table.columns.push((f.name().clone(), kind));
        }
        let reader = builder.build().map_err(|e| StudyError::io(path, e))?;
        for batch in reader {
            let batch = batch.map_err(|e| StudyError::io(path, e))?;
            if batch.num_columns() != table.columns.len() {
                return Err(StudyError::io(
                    path,
                    "a row group's columns differ from the schema",
                ));
            }
            let start = table.rows.len();
            table
                .rows
                .extend((0..batch.num_rows()).map(|_| Vec::with_capacity(table.columns.len())));
            for (c, (_, kind)) in table.columns.iter().enumerate() {
                let a = batch.column(c);
                for r in 0..batch.num_rows() {
                    table.rows[start + r].push(cell(a.as_ref(), *kind, r));
                }
            }
        }
        Ok(table)
    }

    /// Writes the table as CSV (RFC 4180 quoting; floats in their shortest
    /// exact form, nulls empty), through a temporary name.
    pub fn write_csv(&self, path: &Path) -> Result<(), StudyError> {
        let mut out = String::new();
        let quote = |s: &str| {
            if s.contains([',', '"', '\n', '\r']) {
                format!("\"{}\"", s.replace('"', "\"\""))
            } else {
                s.to_string()
            }
        };
        let header: Vec<String> = self.columns.iter().map(|(n, _)| quote(n)).collect();
        out.push_str(&header.join(","));
        out.push('\n');
        for row in &self.rows {
            let cells: Vec<String> = row
                .iter()
                .map(|c| match c {
                    Cell::Null => String::new(),
                    Cell::UInt(v) => v.to_string(),
                    Cell::Int(v) => v.to_string(),
                    Cell::Float(v) => format!("{v:?}"),
                    Cell::Bool(v) => v.to_string(),
                    Cell::Text(s) => quote(s),
                })
                .collect();
            out.push_str(&cells.join(","));
            out.push('\n');
        }
        Ok(crate::files::write_text_atomically(path, &out)?)
    }
}

fn cell(a: &dyn Array, kind: ColumnKind, r: usize) -> Cell {
    use arrow_array::cast::AsArray;
    use arrow_array::types::{Float64Type, Int64Type, UInt64Type};
    if a.is_null(r) {
        return Cell::Null;
    }
    match kind {
        ColumnKind::UInt => Cell::UInt(a.as_primitive::<UInt64Type>().value(r)),
        ColumnKind::Int => Cell::Int(a.as_primitive::<Int64Type>().value(r)),
        ColumnKind::Float => Cell::Float(a.as_primitive::<Float64Type>().value(r)),
        ColumnKind::Bool => Cell::Bool(a.as_boolean().value(r)),
        ColumnKind::Text => Cell::Text(a.as_string::<i32>().value(r).to_string()),
    }
}
