//! The thin SVD of an m × n Jacobian (n ≤ m) in buffers allocated once per solve.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::svd::{ComputeSvdVectors, SvdError, svd, svd_scratch};
use faer::{Col, Mat, Par};

/// Buffers for `A = U Σ Vᵀ`: the caller fills [`Factor::a`], then calls [`Factor::factor`] (or
/// [`Factor::singular_values`]) and reads `sigma`, `u`, `v`. `faer` computes it by a QR of the
/// tall `A` followed by the SVD of the n × n triangle.
pub(crate) struct Factor {
    /// The matrix to decompose (m × n), left intact.
    pub a: Mat<f64>,
    /// Left singular vectors, m × n.
    pub u: Mat<f64>,
    /// Right singular vectors, n × n (V, not Vᵀ).
    pub v: Mat<f64>,
    /// Singular values, non-increasing.
    pub sigma: Col<f64>,
    memory: MemBuffer,
}

impl std::fmt::Debug for Factor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // The scratch memory has no meaningful contents to show.
        f.debug_struct("Factor")
            .field("a", &self.a)
            .field("sigma", &self.sigma)
            .finish_non_exhaustive()
    }
}

impl Factor {
    pub fn new(m: usize, n: usize) -> Self {
        let req =
            |vectors| svd_scratch::<f64>(m, n, vectors, vectors, Par::Seq, Default::default());
        let memory = MemBuffer::new(req(ComputeSvdVectors::Thin).or(req(ComputeSvdVectors::No)));
        Self {
            a: Mat::zeros(m, n),
            u: Mat::zeros(m, n),
            v: Mat::zeros(n, n),
            sigma: Col::zeros(n),
            memory,
        }
    }

    /// Full thin SVD of `a` into `sigma`, `u`, `v`.
    pub fn factor(&mut self) -> Result<(), SvdError> {
        svd(
            self.a.as_ref(),
            self.sigma.as_diagonal_mut(),
            Some(self.u.as_mut()),
            Some(self.v.as_mut()),
            Par::Seq,
            MemStack::new(&mut self.memory),
            Default::default(),
        )
    }

    /// Singular values of `a` only, into `sigma`.
    pub fn singular_values(&mut self) -> Result<(), SvdError> {
        svd(
            self.a.as_ref(),
            self.sigma.as_diagonal_mut(),
            None,
            None,
            Par::Seq,
            MemStack::new(&mut self.memory),
            Default::default(),
        )
    }
}
