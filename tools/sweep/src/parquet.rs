//! Parquet files: the summary of a sweep and a run's time series.

use crate::journal::Summary;
use crate::series::Series;
use anyhow::Result;
use std::path::Path;

/// A column for [`write_parquet`].
#[cfg_attr(windows, allow(dead_code))]
pub enum Column<'a> {
    Str(Vec<&'a str>),
    OptStr(Vec<Option<&'a str>>),
    F64(Vec<f64>),
    OptF64(Vec<Option<f64>>),
}

/// Windows: the Windows build is a test tool (run under Wine), without Parquet.
#[cfg(windows)]
pub fn write_parquet(path: &Path, _: &[(String, Column)]) -> Result<()> {
    anyhow::bail!("{}: this build has no Parquet writer (run sweeps with the Linux build)", path.display())
}

/// Writes one row group of plain columns (the parquet crate's column writers, no
/// Arrow), atomically: a temporary file renamed into place.
#[cfg(not(windows))]
pub fn write_parquet(path: &Path, cols: &[(String, Column)]) -> Result<()> {
    use anyhow::Context;
    use parquet::basic::{LogicalType, Repetition, Type as Physical};
    use parquet::data_type::{ByteArray, ByteArrayType, DoubleType};
    use parquet::file::{properties::WriterProperties, writer::SerializedFileWriter};
    use parquet::schema::types::Type;
    use std::sync::Arc;
    let mut fields = Vec::new();
    for (name, c) in cols {
        let (ty, rep) = match c {
            Column::Str(_) => (Physical::BYTE_ARRAY, Repetition::REQUIRED),
            Column::OptStr(_) => (Physical::BYTE_ARRAY, Repetition::OPTIONAL),
            Column::F64(_) => (Physical::DOUBLE, Repetition::REQUIRED),
            Column::OptF64(_) => (Physical::DOUBLE, Repetition::OPTIONAL),
        };
        let mut b = Type::primitive_type_builder(name, ty).with_repetition(rep);
        if ty == Physical::BYTE_ARRAY {
            b = b.with_logical_type(Some(LogicalType::String));
        }
        fields.push(Arc::new(b.build()?));
    }
    let schema = Arc::new(Type::group_type_builder("schema").with_fields(fields).build()?);
    let tmp = path.with_extension("parquet.tmp");
    let file = std::fs::File::create(&tmp).with_context(|| format!("writing {}", tmp.display()))?;
    let mut w = SerializedFileWriter::new(file, schema, Arc::new(WriterProperties::builder().build()))?;
    let mut rg = w.next_row_group()?;
    let mut i = 0;
    while let Some(mut col) = rg.next_column()? {
        let def = |present: Vec<bool>| present.into_iter().map(|p| p as i16).collect::<Vec<i16>>();
        match &cols[i].1 {
            Column::Str(v) => {
                let b: Vec<ByteArray> = v.iter().map(|s| ByteArray::from(*s)).collect();
                col.typed::<ByteArrayType>().write_batch(&b, None, None)?;
            }
            Column::OptStr(v) => {
                let b: Vec<ByteArray> = v.iter().flatten().map(|s| ByteArray::from(*s)).collect();
                col.typed::<ByteArrayType>().write_batch(
                    &b,
                    Some(&def(v.iter().map(Option::is_some).collect())),
                    None,
                )?;
            }
            Column::F64(v) => {
                col.typed::<DoubleType>().write_batch(v, None, None)?;
            }
            Column::OptF64(v) => {
                let b: Vec<f64> = v.iter().flatten().copied().collect();
                col.typed::<DoubleType>().write_batch(&b, Some(&def(v.iter().map(Option::is_some).collect())), None)?;
            }
        }
        col.close()?;
        i += 1;
    }
    rg.close()?;
    w.close()?;
    std::fs::rename(&tmp, path)?;
    Ok(())
}

/// The summary Parquet: run, status, error, wall_s, the outputs.
pub fn write_summary(path: &Path, columns: &[String], rows: &[&Summary]) -> Result<()> {
    let mut cols = vec![
        ("run".to_string(), Column::Str(rows.iter().map(|s| s.id.as_str()).collect())),
        ("status".to_string(), Column::Str(rows.iter().map(|s| if s.ok { "ok" } else { "error" }).collect())),
        ("error".to_string(), Column::OptStr(rows.iter().map(|s| s.error.as_deref()).collect())),
        ("wall_s".to_string(), Column::F64(rows.iter().map(|s| s.wall_s).collect())),
    ];
    for (k, c) in columns.iter().enumerate() {
        cols.push((c.clone(), Column::OptF64(rows.iter().map(|s| s.values[k]).collect())));
    }
    write_parquet(path, &cols)
}

/// One run's time series: `time`, then every output.
pub fn write_series(dir: &Path, id: &str, run: &Series) -> Result<()> {
    let mut cols = vec![("time".to_string(), Column::F64(run.times()))];
    for (k, c) in run.columns.iter().skip(1).enumerate() {
        cols.push((c.clone(), Column::F64(run.rows.iter().map(|(_, r)| r[k]).collect())));
    }
    write_parquet(&dir.join(format!("{id}.parquet")), &cols)
}
