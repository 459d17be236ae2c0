//! The base parameters of a chain: which combinations of the inertial parameters θ its
//! dynamics reveal, from a stacked regressor ([`crate::robot::regressor`] stacks it and
//! says how). The reduction is plain linear algebra on that matrix; the chain stores it.

use nalgebra::{DMatrix, DVector};

/// Relative tolerance on `|R_kk| / |R_00|` for the rank of the stacked regressor.
pub const BASE_RTOL: f64 = 1e-8;

/// The base-parameter reduction of a chain (how it is computed: [`crate::robot::regressor`]).
#[derive(Debug, Clone, PartialEq)]
pub struct BaseParameters {
    columns: Vec<usize>,
    map: DMatrix<f64>,
    diag: Vec<f64>,
}

impl BaseParameters {
    pub(crate) fn empty() -> Self {
        Self {
            columns: Vec::new(),
            map: DMatrix::zeros(0, 0),
            diag: Vec::new(),
        }
    }

    /// The reduction of a stacked regressor `w` (rows: states × joints, columns: θ).
    pub(crate) fn from_stacked(mut w: DMatrix<f64>) -> Self {
        let (rows, p) = w.shape();
        let mut perm: Vec<usize> = (0..p).collect();
        let mut diag = Vec::new();
        for k in 0..rows.min(p) {
            let norm2 = |w: &DMatrix<f64>, c: usize| w.view((k, c), (rows - k, 1)).norm_squared();
            let piv = (k..p)
                .max_by(|&x, &y| norm2(&w, x).total_cmp(&norm2(&w, y)))
                .unwrap_or(k);
            w.swap_columns(k, piv);
            perm.swap(k, piv);
            let x = w.view((k, k), (rows - k, 1)).into_owned();
            let xn = x.norm();
            if xn == 0.0 {
                diag.push(0.0);
                continue;
            }
            let alpha = if x[0] > 0.0 { -xn } else { xn };
            let mut hv = x;
            hv[0] -= alpha;
            let hn2 = hv.norm_squared();
            let mut sub = w.view_mut((k, k), (rows - k, p - k));
            let proj = hv.transpose() * &sub;
            sub -= &hv * proj * (2.0 / hn2);
            diag.push(alpha.abs());
        }
        let r0 = diag.first().copied().unwrap_or(0.0);
        let rank = diag.iter().take_while(|&&d| d > BASE_RTOL * r0).count();
        let r1 = w.view((0, 0), (rank, rank)).upper_triangle();
        let r2 = w.view((0, rank), (rank, p - rank)).into_owned();
        let beta = r1
            .solve_upper_triangular(&r2)
            .unwrap_or_else(|| DMatrix::zeros(rank, p - rank));
        let mut map = DMatrix::zeros(rank, p);
        for c in 0..rank {
            map[(c, perm[c])] = 1.0;
        }
        for c in rank..p {
            for row in 0..rank {
                map[(row, perm[c])] = beta[(row, c - rank)];
            }
        }
        Self {
            columns: perm[..rank].to_vec(),
            map,
            diag,
        }
    }

    /// The number of base parameters.
    pub fn rank(&self) -> usize {
        self.columns.len()
    }

    /// The indices in θ of the parameters kept (θ_b's order).
    pub fn columns(&self) -> &[usize] {
        &self.columns
    }

    /// The `rank × 10N` matrix `K` with `θ_b = K θ`.
    pub fn map(&self) -> &DMatrix<f64> {
        &self.map
    }

    /// `|R_kk|` of the pivoted QR, in pivot order (the rank's evidence).
    pub fn r_diagonal(&self) -> &[f64] {
        &self.diag
    }

    /// `θ_b = K θ`.
    pub fn theta_base(&self, theta: &DVector<f64>) -> DVector<f64> {
        &self.map * theta
    }

    /// `Y_b`: the columns of `y` that are kept.
    pub fn reduce(&self, y: &DMatrix<f64>) -> DMatrix<f64> {
        y.select_columns(&self.columns)
    }
}
