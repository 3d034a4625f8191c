//! The SVD of an m × n Jacobian (n ≤ m) through a Householder QR, in buffers allocated once per
//! solve.
//!
//! `A = Q R` by Householder reflections (Golub & Van Loan, *Matrix Computations*, 4th ed.,
//! Alg. 5.2.1), applied on the fly to a right-hand side so `Q` is never formed; then the n × n
//! `R = U Σ Vᵀ` by faer's SVD. Hence `A = (Q U) Σ Vᵀ` and `(Q U)ᵀ rhs = Uᵀ (Qᵀ rhs)[..n]`. For the
//! tall, narrow Jacobians here (416 × 10) this is ≈ 4× faster than faer's general QR/SVD of the
//! m × n matrix, whose blocking does not pay at n = 10.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::svd::{ComputeSvdVectors, SvdError, svd, svd_scratch};
use faer::{Col, Mat, Par};

/// Buffers for the factorisation: the caller fills [`Factor::a`] and [`Factor::rhs`], calls
/// [`Factor::factor`], and reads `sigma`, `v` and [`Factor::projected_rhs`].
pub(crate) struct Factor {
    /// The matrix to decompose (m × n); overwritten by the QR.
    pub a: Mat<f64>,
    /// A right-hand side (length m); overwritten by `Qᵀ rhs`.
    pub rhs: Vec<f64>,
    /// The triangle R (n × n), and scratch for a rescaled copy of it and its singular values.
    r: Mat<f64>,
    scaled_r: Mat<f64>,
    scaled_sigma: Col<f64>,
    /// Left singular vectors of R, n × n.
    u: Mat<f64>,
    /// Right singular vectors of `a`, n × n (V, not Vᵀ).
    pub v: Mat<f64>,
    /// Singular values of `a`, non-increasing.
    pub sigma: Col<f64>,
    /// One Householder vector (length m).
    reflector: Vec<f64>,
    memory: MemBuffer,
}

impl std::fmt::Debug for Factor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // The scratch memory has no meaningful contents to show.
        f.debug_struct("Factor")
            .field("r", &self.r)
            .field("sigma", &self.sigma)
            .finish_non_exhaustive()
    }
}

impl Factor {
    pub fn new(m: usize, n: usize) -> Self {
        let req =
            |vectors| svd_scratch::<f64>(n, n, vectors, vectors, Par::Seq, Default::default());
        let memory = MemBuffer::new(req(ComputeSvdVectors::Full).or(req(ComputeSvdVectors::No)));
        Self {
            a: Mat::zeros(m, n),
            rhs: vec![0.0; m],
            r: Mat::zeros(n, n),
            scaled_r: Mat::zeros(n, n),
            scaled_sigma: Col::zeros(n),
            u: Mat::zeros(n, n),
            v: Mat::zeros(n, n),
            sigma: Col::zeros(n),
            reflector: vec![0.0; m],
            memory,
        }
    }

    /// QR of `a` (applying `Qᵀ` to `rhs`), then the SVD of R into `sigma`, into `u` if `left`
    /// (which [`Factor::projected_rhs`] needs) and into `v` if `right`.
    pub fn factor(&mut self, left: bool, right: bool) -> Result<(), SvdError> {
        self.qr();
        self.svd_of_r(left, right)
    }

    /// The SVD of the R last computed, again (e.g. for the vectors a first pass did not need).
    pub fn svd_of_r(&mut self, left: bool, right: bool) -> Result<(), SvdError> {
        svd(
            self.r.as_ref(),
            self.sigma.as_diagonal_mut(),
            left.then_some(self.u.as_mut()),
            right.then_some(self.v.as_mut()),
            Par::Seq,
            MemStack::new(&mut self.memory),
            Default::default(),
        )
    }

    /// `R⁻¹` of the R last computed, column-major, by back substitution: upper triangular, with
    /// infinities or NaN where R is singular.
    pub fn r_inverse(&self) -> RInverse {
        let n = self.r.ncols();
        let mut x = vec![0.0; n * n];
        for j in 0..n {
            x[j * n + j] = 1.0 / self.r[(j, j)];
            for i in (0..j).rev() {
                let row = self.r.row(i);
                let s: f64 = (i + 1..=j).map(|k| row[k] * x[j * n + k]).sum();
                x[j * n + i] = -s / self.r[(i, i)];
            }
        }
        RInverse { n, x }
    }

    /// `‖R‖_F` of the R last computed.
    pub fn r_frobenius_norm(&self) -> f64 {
        self.r.norm_l2()
    }

    /// `b = (Q U)ᵀ rhs` for the `rhs` given before [`Factor::factor`] (length n).
    pub fn projected_rhs(&self, b: &mut [f64]) {
        let n = self.r.ncols();
        for (i, b) in b.iter_mut().enumerate() {
            *b = (0..n).map(|k| self.u[(k, i)] * self.rhs[k]).sum();
        }
    }

    /// Singular values of `a · diag(scale)` for the `a` last factored (from `R · diag(scale)`).
    pub fn rescaled_singular_values(
        &mut self,
        scale: &[f64],
        sigma: &mut [f64],
    ) -> Result<(), SvdError> {
        let n = self.r.ncols();
        for (j, &scale) in scale.iter().enumerate() {
            for i in 0..n {
                self.scaled_r[(i, j)] = self.r[(i, j)] * scale;
            }
        }
        svd(
            self.scaled_r.as_ref(),
            self.scaled_sigma.as_diagonal_mut(),
            None,
            None,
            Par::Seq,
            MemStack::new(&mut self.memory),
            Default::default(),
        )?;
        for (i, s) in sigma.iter_mut().enumerate() {
            *s = self.scaled_sigma[i];
        }
        Ok(())
    }

    /// Householder QR of `a` in place; `rhs ← Qᵀ rhs`; the triangle copied into `r`.
    pub fn qr(&mut self) {
        let (m, n) = self.a.shape();
        for k in 0..n {
            let column = &self.a.col_as_slice(k)[k..];
            let norm = column.iter().map(|x| x * x).sum::<f64>().sqrt();
            if norm <= 0.0 {
                // Zero column below the diagonal: nothing to eliminate (R_kk = 0).
                continue;
            }
            // R_kk = −sign(a_kk)·‖a_k‖ avoids cancellation in v = a_k − R_kk e_k.
            let diagonal = if column[0] > 0.0 { -norm } else { norm };
            let v = &mut self.reflector[k..m];
            v.copy_from_slice(column);
            v[0] -= diagonal;
            let v_norm2: f64 = v.iter().map(|x| x * x).sum();
            {
                let column = self.a.col_as_slice_mut(k);
                column[k] = diagonal;
                column[k + 1..].fill(0.0);
            }
            let reflect = |target: &mut [f64]| {
                let dot: f64 = v.iter().zip(target.iter()).map(|(v, t)| v * t).sum();
                let factor = 2.0 * dot / v_norm2;
                for (t, v) in target.iter_mut().zip(v.iter()) {
                    *t -= factor * v;
                }
            };
            for j in k + 1..n {
                reflect(&mut self.a.col_as_slice_mut(j)[k..]);
            }
            reflect(&mut self.rhs[k..]);
        }
        for j in 0..n {
            for i in 0..n {
                self.r[(i, j)] = if i <= j { self.a[(i, j)] } else { 0.0 };
            }
        }
    }
}

/// `X = R⁻¹` (n × n, upper triangular, column-major) of a [`Factor`]'s triangle.
pub(crate) struct RInverse {
    n: usize,
    x: Vec<f64>,
}

impl RInverse {
    /// `‖R⁻¹‖_F` (not finite where R is singular).
    pub fn frobenius_norm(&self) -> f64 {
        self.x.iter().map(|x| x * x).sum::<f64>().sqrt()
    }

    /// `(aᵀa)⁻¹ = R⁻¹ R⁻ᵀ = X Xᵀ` for the `a` whose R this inverts (MINPACK `covar`'s route,
    /// without the SVD's vectors), n × n. Valid when R is non-singular: the caller has checked.
    pub fn gram(&self) -> Mat<f64> {
        let n = self.n;
        let x = &self.x;
        // X Xᵀ: entry (i, l) = Σ_{k ≥ max(i, l)} X_ik X_lk.
        let mut gram = Mat::zeros(n, n);
        for k in 0..n {
            let column = &x[k * n..k * n + k + 1];
            for l in 0..=k {
                let xl = column[l];
                for i in 0..=k {
                    gram[(i, l)] += column[i] * xl;
                }
            }
        }
        gram
    }
}
