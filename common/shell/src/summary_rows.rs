//! The rows a run's summary is computed from. A lockstep side writes, beside its CSV log,
//! `<role>.rows`: the same rows as little-endian `f64`s after the CSV's header line
//! ([`RowsFile`], a [`RowTap`] on the log writer's thread). [`metrics`] reads those when
//! both sides finished theirs, and removes them: the summary then parses no CSV (about
//! 14 ms of the 100 ms of `teleop up --clock sim` on paper-free went into parsing the two
//! logs). Otherwise (realtime, a side that ended early, `teleop collect`) it reads the CSVs.
//! Both give the same metrics, bit for bit: the CSV's numbers are the shortest text that
//! reads back as the same `f64`.

use crate::rundir::{csv_name, partial_name, RowTap, MASTER_CSV, SLAVE_CSV};
use crate::ShellError;
use std::io::Write;
use std::path::{Path, PathBuf};
use teleop_common::log::RowReader;
use teleop_common::metrics::{Columns, Metrics, MetricsAcc, MetricsSpec};
use teleop_common::who::Role;

/// `<role>.rows`, in the side's output directory.
pub fn rows_name(role: Role) -> &'static str {
    match role {
        Role::Master => "master.rows",
        Role::Slave => "slave.rows",
    }
}

/// Writes a side's rows as `<role>.rows`: under its partial name while the run goes, renamed
/// into place by the last row ([`RowTap::finish`]). A write that fails removes the file
/// and says so once: the summary then reads the CSV.
#[derive(Debug)]
pub struct RowsFile {
    w: Option<std::io::BufWriter<std::fs::File>>,
    tmp: PathBuf,
    path: PathBuf,
}

impl RowsFile {
    /// Starts `path` with the log's header line `columns`.
    pub fn create(path: &Path, columns: &[String]) -> std::io::Result<Self> {
        let tmp = partial_name(path);
        let mut w = std::io::BufWriter::with_capacity(1 << 16, std::fs::File::create(&tmp)?);
        w.write_all(columns.join(",").as_bytes())?;
        w.write_all(b"\n")?;
        Ok(Self {
            w: Some(w),
            tmp,
            path: path.to_path_buf(),
        })
    }

    fn fail(&mut self, e: &std::io::Error) {
        tracing::warn!(error = %e, path = %self.tmp.display(), "the summary's copy of the rows is not written: the summary reads the CSV log");
        self.w = None;
        let _ = std::fs::remove_file(&self.tmp);
    }
}

impl RowTap for RowsFile {
    fn row(&mut self, row: &[f64]) {
        let Some(w) = self.w.as_mut() else { return };
        let mut bytes = [0u8; 8 * 64];
        let mut r = Ok(());
        for part in row.chunks(64) {
            for (b, v) in bytes.chunks_exact_mut(8).zip(part) {
                b.copy_from_slice(&v.to_le_bytes());
            }
            r = r.and_then(|()| w.write_all(&bytes[..8 * part.len()]));
        }
        if let Err(e) = r {
            self.fail(&e);
        }
    }

    fn idle(&mut self) {}

    fn finish(&mut self) {
        let Some(mut w) = self.w.take() else { return };
        let r = w
            .flush()
            .and_then(|()| crate::rundir::replace(&self.tmp, &self.path));
        if let Err(e) = r {
            self.fail(&e);
        }
    }
}

/// The metrics of the first `until_rows` row pairs of the run in `dir`, and how many rows
/// they took: from both `<role>.rows` when both are there (which are then removed), from
/// the CSV logs otherwise.
pub fn metrics(
    dir: &Path,
    theta: Vec<f64>,
    until_rows: u64,
    spec: MetricsSpec,
) -> Result<(Metrics, u64), ShellError> {
    let paths = [Role::Master, Role::Slave].map(|r| dir.join(rows_name(r)));
    if !paths.iter().all(|p| p.is_file()) {
        return from_csv(dir, theta, until_rows, spec);
    }
    let got = from_rows(&paths, theta.clone(), until_rows, spec.clone());
    for p in &paths {
        let _ = std::fs::remove_file(p);
    }
    got.or_else(|e| {
        tracing::warn!(error = %e, "the summary's copies of the rows are unreadable: reading the CSV logs");
        from_csv(dir, theta, until_rows, spec)
    })
}

/// The metrics of every row pair of a lockstep run, computed on a thread of their own as
/// soon as both `<role>.rows` are in place (each side renames its copy into place at its
/// last row), while the processes are still closing their sessions and ending: off the
/// path from the last exit to the summary. [`crate::combine::combine_with`] takes them.
#[derive(Debug)]
pub struct EarlyMetrics {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    handle: std::thread::JoinHandle<Option<(Metrics, u64)>>,
}

impl EarlyMetrics {
    /// Looks for both copies in `dir` every millisecond until they are there (then
    /// computes) or [`EarlyMetrics::take`] is called.
    pub fn start(dir: &Path, theta: Vec<f64>, spec: MetricsSpec) -> std::io::Result<Self> {
        use std::sync::atomic::Ordering;
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let paths = [Role::Master, Role::Slave].map(|r| dir.join(rows_name(r)));
        let (dir, flag) = (dir.to_path_buf(), stop.clone());
        let handle = std::thread::Builder::new()
            .name("early-metrics".into())
            .spawn(move || {
                while !flag.load(Ordering::Relaxed) {
                    if paths.iter().all(|p| p.is_file()) {
                        return metrics(&dir, theta, u64::MAX, spec).ok();
                    }
                    std::thread::sleep(std::time::Duration::from_millis(1));
                }
                None
            })?;
        Ok(Self { stop, handle })
    }

    /// The metrics, if both copies were there before this call (waiting for a computation
    /// under way); None otherwise, and the copies are left to [`metrics`].
    pub fn take(self) -> Option<(Metrics, u64)> {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        self.handle.join().ok().flatten()
    }
}

/// The metrics from both `<role>.rows` files, read row by row through small buffers: read
/// whole, the two copies' fresh pages cost more than the metrics (measured: 45 % of
/// `teleop up`'s own CPU samples were in reading them).
fn from_rows(
    paths: &[PathBuf; 2],
    theta: Vec<f64>,
    until_rows: u64,
    spec: MetricsSpec,
) -> Result<(Metrics, u64), ShellError> {
    let (mut m, mut s) = (RowsReader::open(&paths[0])?, RowsReader::open(&paths[1])?);
    let mut acc = MetricsAcc::new(theta, m.columns()?, s.columns()?, spec);
    let (mut mr, mut sr) = (Vec::new(), Vec::new());
    let n = m.rows.min(s.rows).min(until_rows);
    for _ in 0..n {
        m.next_row(&mut mr)?;
        s.next_row(&mut sr)?;
        acc.push(&mr, &sr);
    }
    Ok((acc.finish(), acc.rows()))
}

/// A `<role>.rows` file, read one row at a time.
struct RowsReader {
    r: std::io::BufReader<std::fs::File>,
    header: Vec<String>,
    path: PathBuf,
    rows: u64,
    bytes: Vec<u8>,
}

impl RowsReader {
    fn open(path: &Path) -> Result<Self, ShellError> {
        use std::io::BufRead;
        let io = |source| ShellError::Io {
            path: path.to_path_buf(),
            source,
        };
        let bad = |m: &str| ShellError::Internal(format!("{}: {m}", path.display()));
        let f = std::fs::File::open(path).map_err(io)?;
        let len = f.metadata().map_err(io)?.len();
        let mut r = std::io::BufReader::with_capacity(1 << 16, f);
        let mut line = Vec::new();
        r.read_until(b'\n', &mut line).map_err(io)?;
        if line.pop() != Some(b'\n') {
            return Err(bad("no header line"));
        }
        let header = std::str::from_utf8(&line)
            .map_err(|_| bad("the header line is not text"))?
            .split(',')
            .map(str::to_string)
            .collect::<Vec<_>>();
        let row_bytes = 8 * header.len() as u64;
        let body = len.saturating_sub(line.len() as u64 + 1);
        if header.is_empty() || !body.is_multiple_of(row_bytes) {
            return Err(bad("not a whole number of rows"));
        }
        Ok(Self {
            r,
            rows: body / row_bytes,
            bytes: vec![0; 8 * header.len()],
            header,
            path: path.to_path_buf(),
        })
    }

    fn columns(&self) -> Result<Columns, ShellError> {
        Ok(Columns::of(&self.header, &self.path.display().to_string())?)
    }

    fn next_row(&mut self, out: &mut Vec<f64>) -> Result<(), ShellError> {
        use std::io::Read;
        self.r
            .read_exact(&mut self.bytes)
            .map_err(|source| ShellError::Io {
                path: self.path.clone(),
                source,
            })?;
        out.clear();
        out.extend(self.bytes.chunks_exact(8).map(|b| {
            let mut a = [0u8; 8];
            a.copy_from_slice(b);
            f64::from_le_bytes(a)
        }));
        Ok(())
    }
}

/// Reads the CSV log pair row by row into the metrics, stopping at `until_rows` rows.
fn from_csv(
    dir: &Path,
    theta: Vec<f64>,
    until_rows: u64,
    spec: teleop_common::metrics::MetricsSpec,
) -> Result<(Metrics, u64), ShellError> {
    let open = |role: Role| -> Result<_, ShellError> {
        let p = dir.join(csv_name(role));
        let f = std::fs::File::open(&p).map_err(|source| ShellError::Io {
            path: p.clone(),
            source,
        })?;
        Ok(RowReader::new(
            std::io::BufReader::with_capacity(1 << 16, f),
            &p.display().to_string(),
        )?)
    };
    let (mut m, mut s) = (open(Role::Master)?, open(Role::Slave)?);
    let (mc, sc) = (
        Columns::of(m.header(), MASTER_CSV)?,
        Columns::of(s.header(), SLAVE_CSV)?,
    );
    // Only the columns the metrics read are parsed, the slave's log on a thread of its
    // own (in chunks, so memory does not grow with the run).
    let (mw, sw) = (mc.used(m.header().len()), sc.used(s.header().len()));
    let width = s.header().len();
    let mut acc = MetricsAcc::new(theta, mc, sc, spec);
    const CHUNK: usize = 2048;
    let (tx, rx) = std::sync::mpsc::sync_channel::<Result<Vec<f64>, ShellError>>(2);
    std::thread::scope(|scope| {
        scope.spawn(move || {
            let mut row = Vec::new();
            loop {
                let mut chunk = Vec::with_capacity(CHUNK * width);
                let mut n = 0;
                while n < CHUNK {
                    match s.next_row_of(&mut row, Some(&sw)) {
                        Ok(true) => {
                            chunk.extend_from_slice(&row);
                            n += 1;
                        }
                        Ok(false) => break,
                        Err(e) => {
                            let _ = tx.send(Err(e.into()));
                            return;
                        }
                    }
                }
                let last = n < CHUNK;
                if (n > 0 && tx.send(Ok(chunk)).is_err()) || last {
                    return;
                }
            }
        });
        let mut mr = Vec::new();
        'rows: while acc.rows() < until_rows {
            let Ok(chunk) = rx.recv() else { break };
            for sr in chunk?.chunks_exact(width.max(1)) {
                if acc.rows() >= until_rows || !m.next_row_of(&mut mr, Some(&mw))? {
                    break 'rows;
                }
                acc.push(&mr, sr);
            }
        }
        // Dropping the receiver ends the reader thread.
        drop(rx);
        Ok::<(), ShellError>(())
    })?;
    Ok((acc.finish(), acc.rows()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_common::scenario::Scenario;

    #[test]
    fn early_metrics_equal_the_summarys_and_wait_for_both_copies() {
        let d = std::env::temp_dir().join(format!("teleop-early-metrics-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("dir");
        let scn = Scenario::load(None, &["duration_s=1".into()]).expect("scenario");
        let run = teleop_common::sim::run(&scn).expect("run");
        let (theta, spec) = (scn.arm().expect("arm").theta(), MetricsSpec::of(&scn));
        assert_eq!(run.master.log.rows(), 1000);
        let write = |role: Role, log: &teleop_common::log::Log| {
            let mut f = RowsFile::create(&d.join(rows_name(role)), log.header()).expect("rows");
            (0..log.rows()).for_each(|i| f.row(log.row(i)));
            f.finish();
        };
        // Taken before both copies are there: none, and the copies stay for the summary.
        let early = EarlyMetrics::start(&d, theta.clone(), spec.clone()).expect("thread");
        write(Role::Master, &run.master.log);
        assert_eq!(early.take().map(|m| m.1), None);
        assert!(d.join(rows_name(Role::Master)).is_file());
        // Both there: the metrics of every row pair, as the summary computes them.
        let early = EarlyMetrics::start(&d, theta.clone(), spec.clone()).expect("thread");
        write(Role::Slave, &run.slave.log);
        let json = |m: &Metrics| serde_json::to_string(m).expect("json");
        // Once the thread has read (and removed) the copies; bounded, a failure says so.
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
        while d.join(rows_name(Role::Slave)).is_file() {
            assert!(std::time::Instant::now() < deadline, "never computed");
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        let (m, rows) = early.take().expect("computed");
        assert_eq!(rows, 1000);
        assert_eq!(json(&m), json(&run.summary.metrics));
        assert!(
            !d.join(rows_name(Role::Master)).exists(),
            "read and removed"
        );
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn the_rows_files_give_the_metrics_of_the_csv_logs_bit_for_bit() {
        let d = std::env::temp_dir().join(format!("teleop-summary-rows-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        let scn = Scenario::load(None, &["duration_s=1".into()]).expect("scenario");
        crate::rundir::run_and_write(&scn, &d).expect("the CSV logs");
        let run = teleop_common::sim::run(&scn).expect("the same run, logs kept");
        let theta = scn.arm().expect("arm").theta();
        let spec = MetricsSpec::of(&scn);
        for until in [u64::MAX, 300] {
            for (role, log) in [
                (Role::Master, &run.master.log),
                (Role::Slave, &run.slave.log),
            ] {
                let mut f =
                    RowsFile::create(&d.join(rows_name(role)), log.header()).expect("a rows file");
                (0..log.rows()).for_each(|i| f.row(log.row(i)));
                f.finish();
            }
            let from_rows = metrics(&d, theta.clone(), until, spec.clone()).expect("metrics");
            assert!(
                !d.join(rows_name(Role::Master)).exists(),
                "read and removed"
            );
            let from_csv = metrics(&d, theta.clone(), until, spec.clone()).expect("metrics");
            assert_eq!(from_rows.1, from_csv.1);
            assert_eq!(from_rows.1, until.min(1000));
            let json = |m: &Metrics| serde_json::to_string(m).expect("json");
            assert_eq!(json(&from_rows.0), json(&from_csv.0));
        }
        // A torn copy is not trusted: the CSVs are read instead.
        std::fs::write(d.join(rows_name(Role::Master)), b"t,q1\n\x01\x02").expect("write");
        std::fs::write(d.join(rows_name(Role::Slave)), b"t,q1\n").expect("write");
        let got = metrics(&d, theta, u64::MAX, spec).expect("from the CSVs");
        assert_eq!(got.1, 1000);
        let _ = std::fs::remove_dir_all(&d);
    }
}
