//! Run logs: one row per control step, SI units, CSV with a header row.
//!
//! Columns (docs/scenarios.md, "Logs and metrics"): `t,q1,q2,dq1,dq2,ddq1,ddq2,tau1,tau2,tau_ext1,tau_ext2,tr,qr1,qr2,
//! dqr1,dqr2,theta1,theta2,theta3`, then `x,y,fx,fy`: the end effector (m) and the
//! external force on it (N): the wall's on the slave, the hand's on the master; then
//! `e_pc`: the energy this side's passivity controller has dissipated so far (J; TDPA
//! only, 0 for the other controllers); and for `mmt` only, `wall_d,wall_k,wall_b`: the
//! environment model the side holds ([`MODEL_COLUMNS`]).
//! Floats are written in shortest round-trip form, so equal runs give equal bytes.

/// Column names, in order.
pub const COLUMNS: [&str; 24] = [
    "t", "q1", "q2", "dq1", "dq2", "ddq1", "ddq2", "tau1", "tau2", "tau_ext1", "tau_ext2", "tr",
    "qr1", "qr2", "dqr1", "dqr2", "theta1", "theta2", "theta3", "x", "y", "fx", "fy", "e_pc",
];

/// The columns a model-mediated run's logs add after `e_pc`: the slave's estimate of the
/// plane it touches, the master's rendered plane (offset along the normal, m; stiffness,
/// N/m, 0 while there is no model; damping, N·s/m).
pub const MODEL_COLUMNS: [&str; 3] = ["wall_d", "wall_k", "wall_b"];

/// Whether a log with these column names ends with [`MODEL_COLUMNS`] (an `mmt` run's).
pub fn has_model_columns<S: AsRef<str>>(header: &[S]) -> bool {
    header.len() >= MODEL_COLUMNS.len()
        && header[header.len() - MODEL_COLUMNS.len()..]
            .iter()
            .map(AsRef::as_ref)
            .eq(MODEL_COLUMNS)
}

/// Errors reading a log back.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// I/O.
    #[error("reading {path}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// Malformed content.
    #[error("{path}:{line}: {message}")]
    Parse {
        /// File.
        path: String,
        /// 1-based line.
        line: usize,
        /// What was wrong.
        message: String,
    },
    /// A required column is absent.
    #[error("{path}: no column `{column}`")]
    MissingColumn {
        /// File.
        path: String,
        /// Column.
        column: String,
    },
}

/// A column-named table of f64 rows, stored row-major.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Log {
    header: Vec<String>,
    data: Vec<f64>,
}

/// The columns of an arm of `n` joints and `p` parameters: [`COLUMNS`] for the paper's
/// arm (n = 2, p = 3, planar); in general `t`, `q1..qn`, `dq1..`, `ddq1..`, `tau1..`,
/// `tau_ext1..`, `tr`, `qr1..`, `dqr1..`, `theta1..thetap`, the tip `x,y` (and `z` for an
/// arm in space), the force `fx,fy` (and `fz`), `e_pc`.
pub fn arm_columns(n: usize, p: usize, planar: bool) -> Vec<String> {
    let mut h = vec!["t".to_string()];
    let joints = |h: &mut Vec<String>, name: &str| h.extend((1..=n).map(|i| format!("{name}{i}")));
    for name in ["q", "dq", "ddq", "tau", "tau_ext"] {
        joints(&mut h, name);
    }
    h.push("tr".into());
    joints(&mut h, "qr");
    joints(&mut h, "dqr");
    h.extend((1..=p).map(|i| format!("theta{i}")));
    let axes: &[&str] = if planar {
        &["x", "y"]
    } else {
        &["x", "y", "z"]
    };
    h.extend(axes.iter().map(|a| a.to_string()));
    h.extend(axes.iter().map(|a| format!("f{a}")));
    h.push("e_pc".into());
    h
}

/// Where each quantity sits in a row of [`arm_columns`]`(n, p, planar)`: every reader of a
/// log row (the live view, the export, the figures) takes its indices from here.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Columns {
    /// Joints.
    pub n: usize,
    /// Parameters (θ's length).
    pub p: usize,
    /// Whether the tip and the force have two coordinates (x, y) rather than three.
    pub planar: bool,
    /// Whether [`MODEL_COLUMNS`] follow `e_pc` (an `mmt` run).
    pub model: bool,
}

impl Columns {
    /// The paper's arm: [`COLUMNS`].
    pub const PAPER: Columns = Columns {
        n: 2,
        p: 3,
        planar: true,
        model: false,
    };

    /// Its column names, in order.
    pub fn names(&self) -> Vec<String> {
        let mut h = arm_columns(self.n, self.p, self.planar);
        if self.model {
            h.extend(MODEL_COLUMNS.iter().map(|s| s.to_string()));
        }
        h
    }

    /// The layout whose names are `header` exactly, if it is one.
    pub fn of_header<S: AsRef<str>>(header: &[S]) -> Option<Self> {
        let count = |prefix: &str| {
            header
                .iter()
                .filter(|h| {
                    h.as_ref()
                        .strip_prefix(prefix)
                        .is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
                })
                .count()
        };
        let planar = !header.iter().any(|h| h.as_ref() == "z");
        let model = has_model_columns(header);
        let c = Self {
            n: count("q"),
            p: count("theta"),
            planar,
            model,
        };
        (c.n > 0
            && c.names()
                .iter()
                .map(String::as_str)
                .eq(header.iter().map(AsRef::as_ref)))
        .then_some(c)
    }

    /// Tip and force coordinates: 2 or 3.
    pub fn dims(&self) -> usize {
        if self.planar {
            2
        } else {
            3
        }
    }

    /// Values per row.
    pub fn width(&self) -> usize {
        3 + 7 * self.n + self.p + 2 * self.dims() + if self.model { MODEL_COLUMNS.len() } else { 0 }
    }

    /// `t`.
    pub const T: usize = 0;

    /// `q1`.
    pub fn q(&self) -> usize {
        1
    }

    /// `dq1`.
    pub fn dq(&self) -> usize {
        1 + self.n
    }

    /// `ddq1`.
    pub fn ddq(&self) -> usize {
        1 + 2 * self.n
    }

    /// `tau1`.
    pub fn tau(&self) -> usize {
        1 + 3 * self.n
    }

    /// `tau_ext1`.
    pub fn tau_ext(&self) -> usize {
        1 + 4 * self.n
    }

    /// `tr`.
    pub fn tr(&self) -> usize {
        1 + 5 * self.n
    }

    /// `qr1`.
    pub fn qr(&self) -> usize {
        2 + 5 * self.n
    }

    /// `dqr1`.
    pub fn dqr(&self) -> usize {
        2 + 6 * self.n
    }

    /// `theta1`.
    pub fn theta(&self) -> usize {
        2 + 7 * self.n
    }

    /// `x` (then `y`, and `z` in space).
    pub fn x(&self) -> usize {
        2 + 7 * self.n + self.p
    }

    /// `fx` (then `fy`, and `fz` in space).
    pub fn f(&self) -> usize {
        self.x() + self.dims()
    }

    /// `e_pc`, the last but for the model's.
    pub fn e_pc(&self) -> usize {
        self.f() + self.dims()
    }

    /// `wall_d` (then `wall_k`, `wall_b`), if the log has them.
    pub fn model(&self) -> Option<usize> {
        self.model.then(|| self.e_pc() + 1)
    }
}

impl Log {
    /// An empty log with the standard columns, room for `rows` rows.
    pub fn standard(rows: usize) -> Self {
        Self {
            header: COLUMNS.iter().map(|s| s.to_string()).collect(),
            data: Vec::with_capacity(rows * COLUMNS.len()),
        }
    }

    /// An empty log with the columns `c` ([`Columns::names`]), room for `rows` rows.
    pub fn arm(c: Columns, rows: usize) -> Self {
        let header = c.names();
        let data = Vec::with_capacity(rows * header.len());
        Self { header, data }
    }

    /// Column names.
    pub fn header(&self) -> &[String] {
        &self.header
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.data.len() / self.header.len().max(1)
    }

    /// Appends a row; it must have one value per column.
    pub fn push(&mut self, row: &[f64]) {
        debug_assert_eq!(row.len(), self.header.len());
        self.data.extend_from_slice(row);
    }

    /// Drops every row, keeping the room (a streaming writer empties the log it has
    /// written out).
    pub fn clear(&mut self) {
        self.data.clear();
    }

    /// The last row, if any.
    pub fn last_row(&self) -> Option<&[f64]> {
        let w = self.header.len();
        (self.data.len() >= w && w > 0).then(|| &self.data[self.data.len() - w..])
    }

    /// Row `i`.
    pub fn row(&self, i: usize) -> &[f64] {
        let w = self.header.len();
        &self.data[i * w..(i + 1) * w]
    }

    /// Index of a column.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// A whole column by name.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let j = self.index(name)?;
        let w = self.header.len();
        Some(self.data.iter().skip(j).step_by(w).copied().collect())
    }

    /// The CSV text.
    pub fn to_csv(&self) -> Vec<u8> {
        // Shortest round-trip floats here average under 20 bytes with their comma.
        let mut out = Vec::with_capacity(self.data.len() * 20 + 256);
        self.format_header(&mut out);
        format_rows(&self.data, self.header.len(), &mut out);
        out
    }

    /// Appends the header line.
    pub fn format_header(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(self.header.join(",").as_bytes());
        out.push(b'\n');
    }

    /// The raw row-major values of rows `from..` (for streaming them to a formatter).
    pub fn values_from(&self, from: usize) -> &[f64] {
        let w = self.header.len();
        &self.data[(from * w).min(self.data.len())..]
    }

    /// Parses CSV text written by [`Log::to_csv`] (or any numeric CSV with a header).
    pub fn parse_csv(text: &str, path: &str) -> Result<Self, LogError> {
        let mut lines = text.lines();
        let header: Vec<String> = lines
            .next()
            .ok_or_else(|| LogError::Parse {
                path: path.into(),
                line: 1,
                message: "empty file".into(),
            })?
            .split(',')
            .map(|s| s.trim().to_string())
            .collect();
        let mut data = Vec::new();
        for (i, line) in lines.enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let before = data.len();
            for field in line.split(',') {
                let v: f64 = field.trim().parse().map_err(|_| LogError::Parse {
                    path: path.into(),
                    line: i + 2,
                    message: format!("`{field}` is not a number"),
                })?;
                data.push(v);
            }
            if data.len() - before != header.len() {
                return Err(LogError::Parse {
                    path: path.into(),
                    line: i + 2,
                    message: format!(
                        "expected {} fields, got {}",
                        header.len(),
                        data.len() - before
                    ),
                });
            }
        }
        Ok(Self { header, data })
    }

    /// Reads a CSV file.
    pub fn read(path: &std::path::Path) -> Result<Self, LogError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| LogError::Io {
            path: p.clone(),
            source,
        })?;
        Self::parse_csv(&text, &p)
    }
}

/// The first `,` in `b`, eight bytes at a time: a word has one where its bytes XOR `,`
/// have a zero byte, and the lowest such byte of `(x − 0x01…) & !x & 0x80…` is exactly
/// the first (a borrow only ever marks bytes above a real zero).
fn find_comma(b: &[u8]) -> Option<usize> {
    const ONES: u64 = u64::from_ne_bytes([0x01; 8]);
    const HIGH: u64 = u64::from_ne_bytes([0x80; 8]);
    const COMMAS: u64 = u64::from_ne_bytes([b','; 8]);
    let mut words = b.chunks_exact(8);
    let mut at = 0;
    for w in &mut words {
        let Ok(w) = <[u8; 8]>::try_from(w) else { break };
        let x = u64::from_le_bytes(w) ^ COMMAS;
        let hit = x.wrapping_sub(ONES) & !x & HIGH;
        if hit != 0 {
            return Some(at + (hit.trailing_zeros() / 8) as usize);
        }
        at += 8;
    }
    words
        .remainder()
        .iter()
        .position(|&c| c == b',')
        .map(|p| at + p)
}

/// `s` without its leading and trailing whitespace ([`str::trim`]), at the cost of two
/// byte tests when there is none (every field teleop writes).
fn trim(s: &str) -> &str {
    match (s.as_bytes().first(), s.as_bytes().last()) {
        (Some(a), Some(b)) if is_plain(*a) && is_plain(*b) => s,
        _ => s.trim(),
    }
}

/// A visible ASCII character: nothing [`str::trim`] would take off.
fn is_plain(b: u8) -> bool {
    b.is_ascii_graphic()
}

/// Reads a numeric CSV with a header row by row, in constant memory.
#[derive(Debug)]
pub struct RowReader<R> {
    input: R,
    path: String,
    header: Vec<String>,
    line: usize,
    buf: String,
}

impl<R: std::io::BufRead> RowReader<R> {
    /// Reads the header of `input` (`path` names it in errors).
    pub fn new(mut input: R, path: &str) -> Result<Self, LogError> {
        let mut buf = String::new();
        let io = |source| LogError::Io {
            path: path.into(),
            source,
        };
        if input.read_line(&mut buf).map_err(io)? == 0 {
            return Err(LogError::Parse {
                path: path.into(),
                line: 1,
                message: "empty file".into(),
            });
        }
        let header = buf
            .trim_end()
            .split(',')
            .map(|s| s.trim().to_string())
            .collect();
        Ok(Self {
            input,
            path: path.into(),
            header,
            line: 1,
            buf,
        })
    }

    /// Column names.
    pub fn header(&self) -> &[String] {
        &self.header
    }

    /// Reads the next row into `row`; `false` at the end. A last line without its newline
    /// (a log cut off mid-write) is the end too, not an error.
    pub fn next_row(&mut self, row: &mut Vec<f64>) -> Result<bool, LogError> {
        self.next_row_of(row, None)
    }

    /// [`RowReader::next_row`] that parses only the columns `wanted` marks (the others are
    /// NaN, and only counted): a reader that needs a third of the columns spends a third
    /// of the time.
    pub fn next_row_of(
        &mut self,
        row: &mut Vec<f64>,
        wanted: Option<&[bool]>,
    ) -> Result<bool, LogError> {
        loop {
            self.buf.clear();
            let n = self
                .input
                .read_line(&mut self.buf)
                .map_err(|source| LogError::Io {
                    path: self.path.clone(),
                    source,
                })?;
            self.line += 1;
            if n == 0 || !self.buf.ends_with('\n') {
                return Ok(false);
            }
            let line = trim(&self.buf);
            if line.is_empty() {
                continue;
            }
            row.clear();
            // Fields found by `find_comma` (`,` is ASCII, so every cut is a char boundary):
            // `str::split` cost more than the parsing.
            let bytes = line.as_bytes();
            let mut start = 0;
            loop {
                let end = find_comma(&bytes[start..]).map_or(bytes.len(), |p| start + p);
                let field = &line[start..end];
                if wanted.is_some_and(|w| !w.get(row.len()).copied().unwrap_or(false)) {
                    row.push(f64::NAN);
                } else {
                    let v: f64 = trim(field).parse().map_err(|_| LogError::Parse {
                        path: self.path.clone(),
                        line: self.line,
                        message: format!("`{field}` is not a number"),
                    })?;
                    row.push(v);
                }
                if end == bytes.len() {
                    break;
                }
                start = end + 1;
            }
            if row.len() != self.header.len() {
                return Err(LogError::Parse {
                    path: self.path.clone(),
                    line: self.line,
                    message: format!("expected {} fields, got {}", self.header.len(), row.len()),
                });
            }
            return Ok(true);
        }
    }
}

/// Appends CSV lines for row-major `data` of `width` columns. [`Log::to_csv`] is the
/// header plus this, so a log formatted in chunks is byte-identical to one formatted whole.
pub fn format_rows(data: &[f64], width: usize, out: &mut Vec<u8>) {
    let mut buf = zmij::Buffer::new();
    for row in data.chunks_exact(width.max(1)) {
        for (j, v) in row.iter().enumerate() {
            if j > 0 {
                out.push(b',');
            }
            // +0.0 (a force out of contact, a port at rest) is the commonest value of a
            // log: its text, as zmij writes it, without the general algorithm.
            if v.to_bits() == 0 {
                out.extend_from_slice(b"0.0");
            } else if v.is_finite() {
                out.extend_from_slice(buf.format_finite(*v).as_bytes());
            } else if v.is_nan() {
                out.extend_from_slice(b"NaN");
            } else if *v > 0.0 {
                out.extend_from_slice(b"inf");
            } else {
                out.extend_from_slice(b"-inf");
            }
        }
        out.push(b'\n');
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_columns_layout_names_every_column_of_every_arm() {
        for (n, p, planar) in [(2, 3, true), (7, 40, false), (1, 1, false), (8, 2, true)] {
            let h = arm_columns(n, p, planar);
            let c = Columns::of_header(&h).expect("a layout");
            let model = false;
            assert_eq!(
                c,
                Columns {
                    n,
                    p,
                    planar,
                    model
                }
            );
            assert_eq!(c.width(), h.len());
            assert_eq!(h[c.q()], "q1");
            assert_eq!(h[c.dq()], "dq1");
            assert_eq!(h[c.ddq() + n - 1], format!("ddq{n}"));
            assert_eq!(h[c.tau()], "tau1");
            assert_eq!(h[c.tau_ext()], "tau_ext1");
            assert_eq!(h[c.tr()], "tr");
            assert_eq!(h[c.qr()], "qr1");
            assert_eq!(h[c.dqr()], "dqr1");
            assert_eq!(h[c.theta() + p - 1], format!("theta{p}"));
            assert_eq!(h[c.x()], "x");
            assert_eq!(h[c.f()], "fx");
            assert_eq!(h[c.e_pc()], "e_pc");
            assert_eq!(c.e_pc() + 1, h.len());
        }
        assert_eq!(Columns::of_header(&COLUMNS), Some(Columns::PAPER));
        let mmt = Columns {
            model: true,
            ..Columns::PAPER
        };
        let h = mmt.names();
        assert_eq!(h.len(), 27);
        assert_eq!(mmt.width(), 27);
        assert_eq!(Columns::of_header(&h), Some(mmt));
        assert_eq!(h[mmt.model().expect("model columns")], "wall_d");
        assert_eq!(Columns::PAPER.model(), None);
        assert_eq!(Columns::of_header(&h[..26]), None);
        assert_eq!(Columns::of_header(&COLUMNS[..23]), None);
        assert_eq!(Columns::of_header(&["t", "q1", "x"]), None);
        let empty: [&str; 0] = [];
        assert_eq!(Columns::of_header(&empty), None);
    }

    use super::*;

    #[test]
    fn csv_round_trips_exactly() {
        let mut log = Log::standard(2);
        let row: Vec<f64> = (0..COLUMNS.len())
            .map(|i| (i as f64).sin() * 1e-3 + 1.0 / 3.0)
            .collect();
        log.push(&row);
        let mut r2 = row.clone();
        r2[11] = f64::NAN;
        log.push(&r2);
        let text = String::from_utf8(log.to_csv()).expect("utf8");
        assert!(text.starts_with("t,q1,q2,dq1,dq2,ddq1,ddq2,tau1,tau2,tau_ext1,tau_ext2,tr,qr1,qr2,dqr1,dqr2,theta1,theta2,theta3"));
        let back = Log::parse_csv(&text, "mem").expect("parse");
        assert_eq!(back.rows(), 2);
        assert_eq!(back.row(0), &row[..]);
        assert!(back.row(1)[11].is_nan());
        assert!(Log::parse_csv("a,b\n1,x\n", "mem").is_err());
        assert!(Log::parse_csv("a,b\n1\n", "mem").is_err());
    }

    #[test]
    fn the_formatter_writes_what_appending_each_text_writes() {
        // The text of every value appended as it is, with no shortcut for +0.0: the
        // formatter's own shortcut must write zmij's text, whole or in chunks.
        fn reference(data: &[f64], width: usize) -> Vec<u8> {
            let mut out = Vec::new();
            for row in data.chunks_exact(width.max(1)) {
                for (j, v) in row.iter().enumerate() {
                    if j > 0 {
                        out.push(b',');
                    }
                    let text = if v.is_nan() {
                        "NaN".to_string()
                    } else if v.is_finite() {
                        zmij::Buffer::new().format_finite(*v).to_string()
                    } else if *v > 0.0 {
                        "inf".to_string()
                    } else {
                        "-inf".to_string()
                    };
                    out.extend_from_slice(text.as_bytes());
                }
                out.push(b'\n');
            }
            out
        }
        let mut rng = crate::rng::Rng::new(11);
        let mut values = vec![
            0.0,
            -0.0,
            1.5,
            -1.5,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MIN,
            f64::MAX,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            5e-324,
            -2.2250738585072014e-308,
            123456789012345680.0,
            1e21,
            1e-7,
            0.1,
            1.0 / 3.0,
        ];
        // Texts of every length zmij writes, 3 to 24 bytes.
        for k in 0..53 {
            values.push(1.0 + 0.5f64.powi(k));
            values.push(-(0.5f64.powi(k)));
        }
        for e in (-1074..1024).step_by(7) {
            values.push(2f64.powi(e));
        }
        values.extend([
            1.0, 12.0, 123.0, 1234.0, 12345.0, 1e5, 1e6, 1e16, 1e17, -1.0,
        ]);
        let lengths: std::collections::BTreeSet<usize> = values
            .iter()
            .filter(|v| v.is_finite())
            .map(|v| zmij::Buffer::new().format_finite(*v).len())
            .collect();
        assert_eq!(lengths, (3..=24).collect(), "every text length is tried");
        for _ in 0..20_000 {
            let e = (rng.uniform() * 80.0 - 40.0).round();
            let sign = if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
            values.push(sign * rng.uniform() * 10f64.powf(e));
            values.push(f64::from_bits(rng.next_u64()));
        }
        for width in [1, 2, 3, 24, 97] {
            let n = values.len() / width * width;
            let mut got = b"header\n".to_vec();
            format_rows(&values[..n], width, &mut got);
            let mut want = b"header\n".to_vec();
            want.extend(reference(&values[..n], width));
            assert!(got == want, "width {width}: the texts differ");
            // Row by row into one buffer: the same bytes.
            let mut chunked = b"header\n".to_vec();
            for chunk in values[..n].chunks(width * 7) {
                format_rows(chunk, width, &mut chunked);
            }
            assert!(chunked == want, "width {width}: in chunks");
        }
    }

    #[test]
    fn the_comma_search_finds_what_a_byte_scan_finds() {
        let mut rng = crate::rng::Rng::new(7);
        for _ in 0..20_000 {
            let n = (rng.uniform() * 40.0) as usize;
            let b: Vec<u8> = (0..n)
                .map(|_| match (rng.uniform() * 6.0) as u32 {
                    0 => b',',
                    1 => 0xAC, // ',' with the high bit set
                    2 => b',' - 1,
                    3 => b',' + 1,
                    4 => 0,
                    _ => b'0' + (rng.uniform() * 10.0) as u8,
                })
                .collect();
            assert_eq!(
                super::find_comma(&b),
                b.iter().position(|&c| c == b','),
                "{b:?}"
            );
        }
    }

    #[test]
    fn a_row_reader_reads_fields_as_the_text_parser_does() {
        let text = "t,a,b\n0.0, 1.5 ,\u{b}2\n\n1e-3,-0.0,\u{a0}3\t\n";
        let want = Log::parse_csv(text, "mem").expect("parses");
        let mut r = RowReader::new(text.as_bytes(), "mem").expect("a header");
        let mut row = Vec::new();
        for i in 0..want.rows() {
            assert!(r.next_row(&mut row).expect("a row"));
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&row), bits(want.row(i)));
        }
        assert!(!r.next_row(&mut row).expect("the end"));
        for bad in ["t,a\n1,\n", "t,a\n1,,\n", "t,a\n,1\n", "t,a\n1,x\n"] {
            let mut r = RowReader::new(bad.as_bytes(), "mem").expect("a header");
            assert!(r.next_row(&mut row).is_err(), "{bad:?}");
        }
    }
}
