//! The sweep engine: many runs of anything from a scenario table, on all cores,
//! resumable, with one Parquet summary.
//!
//! - [`table`]: the scenario table (CSV, one row per run) and full-factorial grids;
//! - [`engine`]: the [`Runner`] a caller implements (check a row, run it), and
//!   [`sweep`], which runs the rows not done yet and writes the summary;
//! - [`journal`]: `DIR/runs.tsv`, one line per finished run, appended and flushed, so
//!   that a sweep started again on the same folder skips the runs it has (same id,
//!   same cells);
//! - [`pool`]: the worker threads with a progress bar;
//! - [`series`]: a run's time series and the statistics of a summary column;
//! - [`parquet`]: `DIR/summary.parquet` (run, status, error, wall_s, then the
//!   outputs, in table order) and `DIR/series/<run>.parquet`.
//!
//! What it may not hold: anything about a particular model or system. What the
//! columns mean and how a row runs is the runner's.

pub mod engine;
pub mod journal;
pub mod parquet;
pub mod pool;
pub mod series;
pub mod table;

pub use engine::{check_rows, run_row, sweep, Options, Report, Runner};
pub use journal::Summary;
pub use series::Series;
pub use table::{Col, Row};
