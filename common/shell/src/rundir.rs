//! A run directory: the names of its files (one place), and writing them so that a crash
//! or an error never leaves a half-written or mixed directory.
//!
//! Every writer puts its files in a staging directory inside the run directory
//! (`.partial-<pid>-<n>/`) and [`Staging::commit`] renames them into place when the run is
//! complete, then removes the run files the new run did not produce (so an old
//! `channel.json` cannot sit beside a new in-process run). A run that fails before it
//! commits leaves the previous run's files untouched; its staging directory is removed on
//! drop (or, after a SIGKILL, left behind under its dotted name, never mixed in).
//!
//! A process started by hand writes each of its files under a temporary name beside the
//! final one and renames it when complete ([`write_atomic`], [`CsvWriter`]).

use crossbeam_queue::ArrayQueue;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;
use teleop_common::log::format_rows;
#[cfg(test)]
use teleop_common::log::{Log, COLUMNS};
use teleop_common::scenario::Scenario;
use teleop_common::sim::{self, RunOutput, SimError};
use teleop_common::who::Role;

/// The master's log.
pub const MASTER_CSV: &str = "master.csv";
/// The slave's log.
pub const SLAVE_CSV: &str = "slave.csv";
/// The master's report.
pub const MASTER_JSON: &str = "master.json";
/// The slave's report.
pub const SLAVE_JSON: &str = "slave.json";
/// The emulator's report.
pub const CHANNEL_JSON: &str = "channel.json";
/// The run's summary.
pub const SUMMARY_JSON: &str = "summary.json";
/// The scenario as run (normalised, overrides applied).
pub const SCENARIO_TOML: &str = "scenario.toml";
/// What the live view (`teleop view`, `teleop up --view`) received and showed.
pub const VIEW_JSON: &str = "view.json";
/// The live view's URL with its token (mode 0600, written by `teleop up --view` while the
/// view serves; a secret, so not one of [`RUN_FILES`]).
pub const VIEW_URL: &str = "view.url";
/// Every file a run writes.
pub const RUN_FILES: [&str; 8] = [
    MASTER_CSV,
    SLAVE_CSV,
    MASTER_JSON,
    SLAVE_JSON,
    CHANNEL_JSON,
    SUMMARY_JSON,
    SCENARIO_TOML,
    VIEW_JSON,
];

/// File name of a side's log.
pub fn csv_name(role: Role) -> &'static str {
    match role {
        Role::Master => MASTER_CSV,
        Role::Slave => SLAVE_CSV,
    }
}

/// File name of a side's report.
pub fn json_name(role: Role) -> &'static str {
    match role {
        Role::Master => MASTER_JSON,
        Role::Slave => SLAVE_JSON,
    }
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> SimError + '_ {
    move |source| SimError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// The temporary name `path` is written under before [`write_atomic`] renames it.
pub fn partial_name(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.partial-{}", std::process::id()))
}

/// Writes `bytes` to `path` through a temporary file and a rename: readers see the old
/// file or the new one, never a part.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = partial_name(path);
    std::fs::write(&tmp, bytes)?;
    replace(&tmp, path)
}

/// A staging directory for a run's files.
#[derive(Debug)]
pub struct Staging {
    target: PathBuf,
    stage: PathBuf,
    committed: bool,
}

static STAGING_SEQ: AtomicU64 = AtomicU64::new(0);

impl Staging {
    /// Creates `dir` (if needed) and a fresh staging directory in it.
    pub fn new(dir: &Path) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        let n = STAGING_SEQ.fetch_add(1, Ordering::Relaxed);
        let stage = dir.join(format!(".partial-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&stage);
        std::fs::create_dir(&stage)?;
        Ok(Self {
            target: dir.to_path_buf(),
            stage,
            committed: false,
        })
    }

    /// Where to write file `name` now.
    pub fn path(&self, name: &str) -> PathBuf {
        self.stage.join(name)
    }

    /// The staging directory (what the processes of `teleop up` get as `--out`).
    pub fn dir(&self) -> &Path {
        &self.stage
    }

    /// The run directory the files go to.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Leaves the staging directory in place (a failed run's partial files, for
    /// inspection; never mixed into the run directory) and returns it.
    pub fn keep(mut self) -> PathBuf {
        self.committed = true;
        self.stage.clone()
    }

    /// Moves every staged file into the run directory and removes the run files it did
    /// not stage.
    pub fn commit(mut self) -> std::io::Result<()> {
        let names = std::fs::read_dir(&self.stage)?
            .map(|e| e.map(|e| e.file_name()))
            .collect::<std::io::Result<Vec<_>>>()?;
        let mut staged = Vec::new();
        // The earlier run's files swapped into the staging directory: removed once every
        // new file is in place, two at a time (freeing a log's blocks takes about a
        // millisecond, on tmpfs and on ext4 alike).
        let mut old = Vec::new();
        for name in names {
            let new = self.stage.join(&name);
            if exchange(&new, &self.target.join(&name))? {
                old.push(new);
            }
            staged.push(name.to_string_lossy().into_owned());
        }
        for f in RUN_FILES {
            if !staged.iter().any(|s| s == f) {
                match std::fs::remove_file(self.target.join(f)) {
                    Ok(()) => {}
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                    Err(e) => return Err(e),
                }
            }
        }
        self.committed = true;
        remove_files(old)?;
        std::fs::remove_dir_all(&self.stage)
    }
}

/// Removes `files`, over two threads when there are two or more: the largest first,
/// taken in turn, so the two logs go to different threads.
fn remove_files(mut files: Vec<PathBuf>) -> std::io::Result<()> {
    files.sort_by_cached_key(|f| std::cmp::Reverse(std::fs::metadata(f).map_or(0, |m| m.len())));
    let remove = |skip: usize| {
        files
            .iter()
            .skip(skip)
            .step_by(2)
            .try_for_each(std::fs::remove_file)
    };
    if files.len() < 2 {
        return remove(0);
    }
    std::thread::scope(|sc| {
        let other = sc.spawn(|| remove(1));
        let here = remove(0);
        other
            .join()
            .unwrap_or_else(|_| Err(std::io::Error::other("a removing thread panicked")))
            .and(here)
    })
}

/// Puts `new` in place of `to` atomically, as rename(2) does; an old `to` is swapped
/// into `new`'s place (renameat2's `RENAME_EXCHANGE`) and removed there. Renaming over
/// it makes ext4 (by default, `auto_da_alloc`) allocate the new file's blocks and start
/// writing it out inside the call: measured about 3 ms for one 1.2 MB log here, 12 ms
/// of a lockstep `teleop up` over an earlier run's directory. Where `to` is no file
/// (none, or a directory, which rename(2) refuses as before) or the file system cannot
/// exchange, rename(2).
pub fn replace(new: &Path, to: &Path) -> std::io::Result<()> {
    if exchange(new, to)? {
        std::fs::remove_file(new)?;
    }
    Ok(())
}

/// [`replace`] but for the removal: true when an old `to` was swapped into `new`'s place
/// (left for the caller to remove), false when `new` was renamed to `to`.
fn exchange(new: &Path, to: &Path) -> std::io::Result<bool> {
    use rustix::fs::{renameat_with, RenameFlags, CWD};
    let old_file = std::fs::symlink_metadata(to).is_ok_and(|m| !m.is_dir());
    if old_file && renameat_with(CWD, new, CWD, to, RenameFlags::EXCHANGE).is_ok() {
        return Ok(true);
    }
    std::fs::rename(new, to).map(|()| false)
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.stage);
        }
    }
}

fn write_summary(
    st: &Staging,
    scn: &Scenario,
    summary: &teleop_common::summary::Summary,
) -> Result<(), SimError> {
    let p = st.path(SUMMARY_JSON);
    let json = serde_json::to_vec_pretty(summary).map_err(|e| SimError::Io {
        path: p.clone(),
        source: std::io::Error::other(e),
    })?;
    std::fs::write(&p, json).map_err(io_err(&p))?;
    let p = st.path(SCENARIO_TOML);
    std::fs::write(&p, scn.to_toml()).map_err(io_err(&p))
}

/// Runs the scenario in this process and writes `master.csv`, `slave.csv`,
/// `summary.json` and `scenario.toml` into `dir`, streaming: rows are formatted on two
/// threads while the simulation runs and memory does not grow with `duration_s`. The
/// scenario and channel are checked before `dir` is touched; nothing in `dir` changes
/// unless the run completes.
pub fn run_and_write(scn: &Scenario, dir: &Path) -> Result<RunOutput, SimError> {
    scn.validate()?;
    // Builds (and so checks) the channel, delay trace included, before any file exists.
    teleop_common::channel::Network::new(scn)?;
    let arm = scn.arm()?;
    let columns = arm.log_layout(scn.has_model_columns()).names();
    let st = Staging::new(dir).map_err(io_err(dir))?;
    let width = columns.len();
    let (m_path, s_path) = (st.path(MASTER_CSV), st.path(SLAVE_CSV));
    let header = columns.join(",");
    let formatter = |rx: std::sync::mpsc::Receiver<Vec<f64>>, path: PathBuf| {
        let header = header.clone();
        move || -> Result<(), SimError> {
            let f = std::fs::File::create(&path).map_err(io_err(&path))?;
            let mut w = std::io::BufWriter::with_capacity(1 << 16, f);
            let mut out = Vec::with_capacity(1 << 16);
            out.extend_from_slice(header.as_bytes());
            out.push(b'\n');
            for chunk in rx {
                format_rows(&chunk, width, &mut out);
                w.write_all(&out).map_err(io_err(&path))?;
                out.clear();
            }
            w.write_all(&out).map_err(io_err(&path))?;
            w.flush().map_err(io_err(&path))
        }
    };
    let (m_tx, m_rx) = std::sync::mpsc::sync_channel::<Vec<f64>>(8);
    let (s_tx, s_rx) = std::sync::mpsc::sync_channel::<Vec<f64>>(8);
    let (result, m_written, s_written) = std::thread::scope(|sc| {
        let m = sc.spawn(formatter(m_rx, m_path.clone()));
        let s = sc.spawn(formatter(s_rx, s_path.clone()));
        let result = sim::run_with_arm(scn, arm, false, |mr, sr| {
            // A formatter that stopped (an I/O error) drops its receiver: say so now.
            let gone = |p: &Path| SimError::Io {
                path: p.to_path_buf(),
                source: std::io::Error::other("the log writer stopped"),
            };
            m_tx.send(mr.to_vec()).map_err(|_| gone(&m_path))?;
            s_tx.send(sr.to_vec()).map_err(|_| gone(&s_path))
        });
        drop((m_tx, s_tx));
        let lost = |p: &Path| {
            let path = p.to_path_buf();
            move |_| {
                Err(SimError::Io {
                    path,
                    source: std::io::Error::other("the log formatter thread panicked"),
                })
            }
        };
        let mw = m.join().unwrap_or_else(lost(&m_path));
        let sw = s.join().unwrap_or_else(lost(&s_path));
        (result, mw, sw)
    });
    // A writer's own error says more than the run's "writer stopped".
    m_written?;
    s_written?;
    let run = result?;
    write_summary(&st, scn, &run.summary)?;
    st.commit().map_err(io_err(dir))?;
    Ok(run)
}

/// Writes a finished in-process run (logs kept in memory) into `dir`, staged.
pub fn write_run(dir: &Path, scn: &Scenario, out: &RunOutput) -> Result<(), SimError> {
    let st = Staging::new(dir).map_err(io_err(dir))?;
    // The two CSVs are independent: format them on two threads.
    let (m, s) = std::thread::scope(|sc| {
        let h = sc.spawn(|| out.master.log.to_csv());
        let s = out.slave.log.to_csv();
        (h.join(), s)
    });
    let m = m.map_err(|_| SimError::Io {
        path: st.path(MASTER_CSV),
        source: std::io::Error::other("the log formatter thread panicked"),
    })?;
    for (name, bytes) in [(MASTER_CSV, &m), (SLAVE_CSV, &s)] {
        let p = st.path(name);
        std::fs::write(&p, bytes).map_err(io_err(&p))?;
    }
    write_summary(&st, scn, &out.summary)?;
    st.commit().map_err(io_err(dir))
}

/// Rows a [`CsvWriter`] holds between the loop and its writer thread (16 s at 1 kHz).
pub const ROW_QUEUE: usize = 16_384;

/// What else the writer thread does with each row it writes (the side's [`crate::side`]
/// publishes them for observers): called on the writer thread, never on the loop's.
pub trait RowTap: Send {
    /// A row, in order, as written.
    fn row(&mut self, row: &[f64]);
    /// The queue is empty for now (the loop is ahead by nothing): hand on what waits,
    /// if it has waited long enough.
    fn idle(&mut self);
    /// The last row was written.
    fn finish(&mut self);
}

/// Several taps, each given every row in turn.
impl RowTap for Vec<Box<dyn RowTap>> {
    fn row(&mut self, row: &[f64]) {
        self.iter_mut().for_each(|t| t.row(row));
    }
    fn idle(&mut self) {
        self.iter_mut().for_each(|t| t.idle());
    }
    fn finish(&mut self) {
        self.iter_mut().for_each(|t| t.finish());
    }
}

/// Lowers the calling thread's scheduling weight (nice 10; on Linux a thread's own): a
/// log writer only has to keep up over the run, and on a machine with fewer cores than
/// busy threads it should not take a core from a step loop or its Zenoh threads. Best
/// effort: a system that refuses leaves the thread as it was.
fn background_priority() {
    #[cfg(target_os = "linux")]
    {
        let _ = rustix::process::setpriority_process(None, 10);
    }
}

/// A side's log written while the run goes: the loop hands each row to a lock-free queue
/// of at most [`ROW_QUEUE`] rows; a writer thread formats and writes it to a temporary
/// file, renamed to the final name by [`CsvWriter::finish`], and hands the row's buffer
/// back for the loop to fill again (after the first [`ROW_QUEUE`] rows no row allocates).
/// Memory does not grow with the run.
#[derive(Debug)]
pub struct CsvWriter {
    queue: Arc<ArrayQueue<Box<[f64]>>>,
    free: Arc<ArrayQueue<Box<[f64]>>>,
    width: usize,
    done: Arc<AtomicBool>,
    lost: u64,
    path: PathBuf,
    tmp: PathBuf,
    thread: Option<std::thread::JoinHandle<std::io::Result<u64>>>,
}

impl CsvWriter {
    /// Starts writing `path` (under its partial name until finished) with the header
    /// `columns`.
    pub fn create(path: &Path, columns: &[String]) -> std::io::Result<Self> {
        Self::create_with_tap(path, columns, None)
    }

    /// [`CsvWriter::create`] that also hands every row to `tap`, on the writer thread.
    pub fn create_with_tap(
        path: &Path,
        columns: &[String],
        mut tap: Option<Box<dyn RowTap>>,
    ) -> std::io::Result<Self> {
        let tmp = partial_name(path);
        let f = std::fs::File::create(&tmp)?;
        let queue = Arc::new(ArrayQueue::<Box<[f64]>>::new(ROW_QUEUE));
        let free = Arc::new(ArrayQueue::<Box<[f64]>>::new(ROW_QUEUE));
        let done = Arc::new(AtomicBool::new(false));
        let (q, back, d) = (queue.clone(), free.clone(), done.clone());
        let header = columns.join(",");
        let thread = std::thread::Builder::new()
            .name("log-writer".into())
            .spawn(move || -> std::io::Result<u64> {
                background_priority();
                // `out` already gathers 32 KiB per write: no second buffer to copy through.
                let mut w = f;
                let mut out = Vec::with_capacity(1 << 16);
                out.extend_from_slice(header.as_bytes());
                out.push(b'\n');
                let mut rows = 0u64;
                loop {
                    let finished = d.load(Ordering::Acquire);
                    while let Some(r) = q.pop() {
                        format_rows(&r, r.len(), &mut out);
                        if let Some(t) = tap.as_mut() {
                            t.row(&r);
                        }
                        rows += 1;
                        // The loop fills it again (a full free list drops it).
                        let _ = back.push(r);
                        if out.len() >= 1 << 15 {
                            w.write_all(&out)?;
                            out.clear();
                        }
                    }
                    if finished {
                        break;
                    }
                    if let Some(t) = tap.as_mut() {
                        t.idle();
                    }
                    // Woken at once by `finish` (a lockstep side's last rows wait for it).
                    std::thread::park_timeout(Duration::from_millis(5));
                }
                if let Some(t) = tap.as_mut() {
                    t.finish();
                }
                w.write_all(&out)?;
                w.flush()?;
                Ok(rows)
            })?;
        Ok(Self {
            queue,
            free,
            width: columns.len(),
            done,
            lost: 0,
            path: path.to_path_buf(),
            tmp,
            thread: Some(thread),
        })
    }

    /// Hands one row on without blocking; a full queue (the disk stalled for
    /// [`ROW_QUEUE`] steps) drops the row and counts it.
    pub fn push(&mut self, row: &[f64]) -> bool {
        let r = self.fill(row);
        if let Err(r) = self.queue.push(r) {
            let _ = self.free.push(r);
            self.lost += 1;
            return false;
        }
        true
    }

    /// A buffer of the log's width holding `row` (cut or padded with NaN to the width).
    fn fill(&self, row: &[f64]) -> Box<[f64]> {
        let mut r = self
            .free
            .pop()
            .unwrap_or_else(|| vec![f64::NAN; self.width].into_boxed_slice());
        let n = row.len().min(r.len());
        r[..n].copy_from_slice(&row[..n]);
        r[n..].fill(f64::NAN);
        r
    }

    /// Hands one row on, waiting for room (lockstep: no deadline, no row may be lost).
    pub fn push_waiting(&mut self, row: &[f64]) {
        let mut r = self.fill(row);
        while let Err(back) = self.queue.push(r) {
            r = back;
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Rows dropped because the queue was full.
    pub fn lost(&self) -> u64 {
        self.lost
    }

    /// Writes the rest, renames the file into place; returns the rows written.
    pub fn finish(mut self) -> std::io::Result<u64> {
        self.done.store(true, Ordering::Release);
        let rows = match self.thread.take().map(|t| {
            t.thread().unpark();
            t.join()
        }) {
            Some(Ok(r)) => r?,
            Some(Err(_)) => return Err(std::io::Error::other("the log writer thread panicked")),
            None => 0,
        };
        replace(&self.tmp, &self.path)?;
        Ok(rows)
    }
}

impl Drop for CsvWriter {
    fn drop(&mut self) {
        if let Some(t) = self.thread.take() {
            self.done.store(true, Ordering::Release);
            let _ = t.join();
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmpdir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("teleop-rundir-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_bad_channel_setting_touches_nothing_in_the_run_directory() {
        let d = tmpdir("bad");
        let good = Scenario::load(None, &["duration_s=0.05".into()]).expect("scenario");
        run_and_write(&good, &d).expect("first run");
        let before: Vec<Vec<u8>> = [MASTER_CSV, SUMMARY_JSON, SCENARIO_TOML]
            .iter()
            .map(|f| std::fs::read(d.join(f)).expect("file"))
            .collect();
        let err = Scenario::load(
            None,
            &["duration_s=0.05".into(), "channel.to_slave.loss.p=2".into()],
        )
        .expect_err("loss.p = 2 is rejected");
        assert!(err.to_string().contains("channel.to_slave.loss.p"), "{err}");
        // Even a scenario built around the check is refused before any file is made.
        let mut bad = good.clone();
        bad.channel.to_slave.loss.p = 2.0;
        assert!(run_and_write(&bad, &d).is_err());
        let after: Vec<Vec<u8>> = [MASTER_CSV, SUMMARY_JSON, SCENARIO_TOML]
            .iter()
            .map(|f| std::fs::read(d.join(f)).expect("file"))
            .collect();
        assert_eq!(before, after);
        let leftovers: Vec<_> = std::fs::read_dir(&d)
            .expect("dir")
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
            .collect();
        assert!(leftovers.is_empty(), "{leftovers:?}");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_commit_over_an_earlier_run_swaps_the_files_in_and_leaves_no_old_one() {
        let d = tmpdir("swap");
        std::fs::create_dir_all(&d).expect("dir");
        // An earlier run's files (one this run does not write), and a file of the user's.
        for (f, body) in [
            (MASTER_CSV, "old m"),
            (VIEW_JSON, "old view"),
            ("mine", "m"),
        ] {
            std::fs::write(d.join(f), body).expect("old file");
        }
        let st = Staging::new(&d).expect("staging");
        std::fs::write(st.path(MASTER_CSV), "new m").expect("staged");
        std::fs::write(st.path(SLAVE_CSV), "new s").expect("staged");
        let stage = st.dir().to_path_buf();
        st.commit().expect("commit");
        let read = |f: &str| std::fs::read_to_string(d.join(f)).ok();
        assert_eq!(read(MASTER_CSV).as_deref(), Some("new m"));
        assert_eq!(read(SLAVE_CSV).as_deref(), Some("new s"));
        assert_eq!(read(VIEW_JSON), None, "a run file this run did not write");
        assert_eq!(read("mine").as_deref(), Some("m"));
        assert!(
            !stage.exists(),
            "the staging directory, the old files in it, gone"
        );
        // A directory where a run file goes is refused, as rename(2) refuses it, and kept.
        std::fs::remove_file(d.join(SLAVE_CSV)).expect("rm");
        std::fs::create_dir(d.join(SLAVE_CSV)).expect("a directory");
        std::fs::write(d.join(SLAVE_CSV).join("keep"), "k").expect("in it");
        let st = Staging::new(&d).expect("staging");
        std::fs::write(st.path(SLAVE_CSV), "new s").expect("staged");
        assert!(st.commit().is_err());
        assert!(d.join(SLAVE_CSV).join("keep").is_file());
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn streamed_logs_equal_the_logs_kept_in_memory() {
        let d = tmpdir("stream");
        let scn = Scenario::load(None, &["duration_s=1.3".into()]).expect("scenario");
        let whole = sim::run(&scn).expect("run");
        let streamed = run_and_write(&scn, &d).expect("run");
        assert_eq!(
            std::fs::read(d.join(MASTER_CSV)).expect("csv"),
            whole.master.log.to_csv()
        );
        assert_eq!(
            std::fs::read(d.join(SLAVE_CSV)).expect("csv"),
            whole.slave.log.to_csv()
        );
        assert_eq!(streamed.summary, whole.summary);
        assert_eq!(streamed.master.log.rows(), 0);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_csv_writer_writes_every_row_and_renames_at_the_end() {
        let d = tmpdir("writer");
        std::fs::create_dir_all(&d).expect("dir");
        let p = d.join(MASTER_CSV);
        let columns: Vec<String> = COLUMNS.iter().map(|c| c.to_string()).collect();
        let mut w = CsvWriter::create(&p, &columns).expect("writer");
        for k in 0..40_000 {
            let mut row = [0.0; COLUMNS.len()];
            row[0] = k as f64 * 1e-3;
            w.push_waiting(&row);
        }
        assert!(!p.exists(), "only the partial file exists while writing");
        assert_eq!(w.finish().expect("finish"), 40_000);
        let log = Log::read(&p).expect("read");
        assert_eq!(log.rows(), 40_000);
        // Over an earlier log (swapped in, the old one removed): the new rows, nothing left.
        let mut w = CsvWriter::create(&p, &columns).expect("writer");
        w.push_waiting(&[1.0; COLUMNS.len()]);
        assert_eq!(Log::read(&p).expect("the old log meanwhile").rows(), 40_000);
        assert_eq!(w.finish().expect("finish"), 1);
        assert_eq!(Log::read(&p).expect("read").rows(), 1);
        let names: Vec<_> = std::fs::read_dir(&d).expect("dir").flatten().collect();
        assert_eq!(names.len(), 1, "{names:?}");
        let _ = std::fs::remove_dir_all(&d);
    }
}
