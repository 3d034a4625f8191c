//! The orthogonal Procrustes problem by SVD, with the determinant guard ([G] Eq. 20, and the
//! correction Eq. 20 omits).
//!
//! Find the rotation `a_from_b` maximising `Σ wᵢ aᵢ · (a_from_b bᵢ)`, i.e. minimising
//! `Σ wᵢ |aᵢ − a_from_b bᵢ|²`, from the correlation matrix `B = Σ wᵢ aᵢ bᵢᵀ`:
//! `a_from_b = U diag(1, 1, det U det V) Vᵀ` for `B = U S Vᵀ`. Used for the inclinometer's
//! `i_from_r` ([G] Eqs. 19–20) and for the closed-form start of the imaging calibration, where
//! the same SVD also tells whether an *improper* matrix (a mirror) would fit better.

use nalgebra::{Matrix3, Vector3};

/// A Procrustes fit: the best rotation and what the SVD says about the data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProcrustesFit {
    /// The best proper rotation `a_from_b`.
    pub a_from_b: Matrix3<f64>,
    /// Singular values of `B`, largest first.
    pub singular_values: [f64; 3],
    /// `det U · det V`: −1 when the best orthogonal matrix is a reflection.
    pub det_sign: f64,
    /// The best orthogonal matrix of either determinant, `U Vᵀ`.
    pub orthogonal: Matrix3<f64>,
}

impl ProcrustesFit {
    /// `Σ wᵢ aᵢ · (a_from_b bᵢ) = s1 + s2 + d·s3` for the proper rotation.
    pub fn proper_score(&self) -> f64 {
        let [s1, s2, s3] = self.singular_values;
        s1 + s2 + self.det_sign * s3
    }

    /// The same score for the best orthogonal matrix of either determinant, `s1 + s2 + s3`.
    pub fn orthogonal_score(&self) -> f64 {
        self.singular_values.iter().sum()
    }
}

/// Why a Procrustes fit has no answer.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ProcrustesError {
    /// The correlation matrix has a NaN or infinite entry (a non-finite observation).
    #[error("the observations have a non-finite component")]
    NotFinite,
    /// Fewer than two independent directions: the observed vectors are all parallel (or there
    /// are none), so the rotation about them is not determined.
    #[error(
        "the observed directions are all parallel (second singular value {s2:e} of {s1:e}): the rotation is not determined"
    )]
    Degenerate {
        /// Largest singular value of B.
        s1: f64,
        /// Second singular value of B.
        s2: f64,
    },
    /// The 3 × 3 SVD did not converge (not seen on finite input; reported, not assumed away).
    #[error("the 3 × 3 SVD did not converge")]
    SvdFailed,
}

/// Relative size of the second singular value below which the directions count as parallel.
const DEGENERATE_RATIO: f64 = 1e-12;

/// The correlation matrix `B = Σ wᵢ aᵢ bᵢᵀ` of weighted pairs `(aᵢ, bᵢ, wᵢ)`.
pub fn correlation<'a>(
    pairs: impl IntoIterator<Item = (&'a Vector3<f64>, &'a Vector3<f64>, f64)>,
) -> Matrix3<f64> {
    pairs
        .into_iter()
        .fold(Matrix3::zeros(), |b, (a, v, w)| b + a * v.transpose() * w)
}

/// Solves the Procrustes problem for the correlation matrix `b` (see [`correlation`]).
pub fn fit_rotation(b: &Matrix3<f64>) -> Result<ProcrustesFit, ProcrustesError> {
    if !b.iter().all(|x| x.is_finite()) {
        return Err(ProcrustesError::NotFinite);
    }
    let svd = b.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(ProcrustesError::SvdFailed);
    };
    // nalgebra does not promise an order of the singular values: sort, and put the
    // determinant's sign on the smallest.
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| svd.singular_values[j].total_cmp(&svd.singular_values[i]));
    let singular_values = order.map(|i| svd.singular_values[i]);
    let [s1, s2, _] = singular_values;
    if s1 <= 0.0 || s2 <= DEGENERATE_RATIO * s1 {
        return Err(ProcrustesError::Degenerate { s1, s2 });
    }
    let det_sign = if u.determinant() * v_t.determinant() < 0.0 {
        -1.0
    } else {
        1.0
    };
    let mut diag = Vector3::new(1.0, 1.0, 1.0);
    diag[order[2]] = det_sign;
    Ok(ProcrustesFit {
        a_from_b: u * Matrix3::from_diagonal(&diag) * v_t,
        singular_values,
        det_sign,
        orthogonal: u * v_t,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use tscal_core::so3;

    fn unit(v: [f64; 3]) -> Option<Vector3<f64>> {
        Vector3::from(v).try_normalize(1e-3)
    }

    proptest! {
        /// Noise-free pairs `aᵢ = R bᵢ` give back R to rounding, proper, with s1+s2+s3 = Σw.
        #[test]
        fn recovers_the_rotation_from_exact_pairs(
            rot in proptest::array::uniform3(-3.0f64..3.0),
            raw in proptest::collection::vec(proptest::array::uniform3(-1.0f64..1.0), 3..30),
        ) {
            let truth = so3::exp(&Vector3::from(rot));
            let bs: Vec<Vector3<f64>> = raw.into_iter().filter_map(unit).collect();
            prop_assume!(bs.len() >= 3);
            let as_: Vec<Vector3<f64>> = bs.iter().map(|b| truth * b).collect();
            let b = correlation(as_.iter().zip(&bs).map(|(a, v)| (a, v, 1.0)));
            match fit_rotation(&b) {
                Ok(fit) => {
                    prop_assert!(so3::angle_between(&fit.a_from_b, &truth) < 1e-9);
                    prop_assert!((fit.a_from_b.determinant() - 1.0).abs() < 1e-12);
                    prop_assert!((fit.proper_score() - bs.len() as f64).abs() < 1e-9);
                    // The SVD invariant Σ sᵢ² = ‖B‖²_F.
                    let s2: f64 = fit.singular_values.iter().map(|s| s * s).sum();
                    prop_assert!((s2 - b.norm_squared()).abs() < 1e-9 * b.norm_squared());
                }
                // Nearly coplanar-through-one-line random draws can be degenerate; never wrong.
                Err(e) => {
                    let degenerate = matches!(e, ProcrustesError::Degenerate { .. });
                    prop_assert!(degenerate, "unexpected error {}", e);
                }
            }
        }

        /// Mirrored pairs `aᵢ = M R bᵢ` (M a reflection) make the best orthogonal matrix
        /// improper: det_sign = −1 and the orthogonal score beats the proper one.
        #[test]
        fn a_mirror_is_seen_in_the_determinant(
            rot in proptest::array::uniform3(-3.0f64..3.0),
        ) {
            let truth = so3::exp(&Vector3::from(rot));
            let mirror = Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, 1.0));
            let bs = [[1.0, 0.1, 0.2], [0.2, 1.0, -0.3], [-0.1, 0.3, 1.0], [0.5, 0.5, 0.5]]
                .map(|v| Vector3::from(v).normalize());
            let as_ = bs.map(|b| mirror * truth * b);
            let fit = fit_rotation(&correlation(as_.iter().zip(&bs).map(|(a, v)| (a, v, 1.0)))).unwrap();
            prop_assert!(fit.det_sign < 0.0);
            prop_assert!(fit.orthogonal_score() - fit.proper_score() > 0.1);
        }
    }

    #[test]
    fn parallel_directions_are_degenerate() {
        let a = Vector3::new(0.0, 0.0, 1.0);
        let b = correlation([(&a, &a, 1.0), (&a, &a, 2.0)]);
        assert!(matches!(
            fit_rotation(&b),
            Err(ProcrustesError::Degenerate { .. })
        ));
    }

    #[test]
    fn non_finite_input_is_refused() {
        let mut b = Matrix3::identity();
        b[(1, 2)] = f64::NAN;
        assert_eq!(fit_rotation(&b), Err(ProcrustesError::NotFinite));
    }
}
