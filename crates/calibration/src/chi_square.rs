//! The two-sided χ² test of a least-squares fit against its stated noise.
//!
//! When the model describes the data and the stated σ are right, the weighted residual sum of
//! squares `T = Σ rᵢ²/σᵢ²` of a linear(ised) fit with ν degrees of freedom follows χ²(ν). A fit
//! whose `T` lies above the distribution's upper `α/2` quantile has residuals the stated noise
//! does not explain (a wrong model, a wrong convention, or a σ stated too small); below the
//! lower `α/2` quantile the residuals are smaller than the stated noise allows (a σ stated too
//! large). The quantiles are exact: the χ² distribution function is the regularised lower
//! incomplete gamma function `P(ν/2, x/2)`, inverted by bisection.

use serde::Serialize;

/// Where the statistic fell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ChiSquareOutcome {
    /// Between the two quantiles: consistent with the stated noise.
    Consistent,
    /// Above the upper quantile: the residuals exceed what the stated noise explains.
    AboveNoise,
    /// Below the lower quantile: the residuals are too small for the stated noise.
    BelowNoise,
}

/// A two-sided χ² test (see the module's doc).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ChiSquareTest {
    /// Degrees of freedom ν (residuals − parameters).
    pub dof: usize,
    /// `T = Σ rᵢ²/σᵢ²` with the stated σ.
    pub statistic: f64,
    /// `T/ν`: 1 on average when the model and the stated σ are right.
    pub variance_ratio: f64,
    /// `(T/ν − 1) / √(2/ν)`: how many standard deviations of its distribution the ratio lies
    /// from 1 (negative below).
    pub sigmas_from_noise: f64,
    /// The ratio below which the test fails (the lower `level/2` quantile over ν); 0 when the
    /// stated noise is zero and only the upper side is tested.
    pub lower_bound: f64,
    /// The ratio above which the test fails (the upper `level/2` quantile over ν, or the
    /// `level` quantile when only the upper side is tested).
    pub upper_bound: f64,
    /// The test's false-alarm probability when the model and the stated σ are right.
    pub level: f64,
    /// Where `T` fell.
    pub outcome: ChiSquareOutcome,
}

impl ChiSquareTest {
    /// The test of the statistic `statistic` over `dof` degrees of freedom at `level`; with
    /// `two_sided` false only the upper side is tested (the stated noise is zero: noise-free
    /// data, whose residuals may be as small as rounding).
    pub fn new(statistic: f64, dof: usize, level: f64, two_sided: bool) -> Self {
        let nu = dof.max(1) as f64;
        let (lower, upper) = if two_sided {
            (
                chi_square_quantile(nu, 0.5 * level),
                chi_square_quantile(nu, 1.0 - 0.5 * level),
            )
        } else {
            (0.0, chi_square_quantile(nu, 1.0 - level))
        };
        // A NaN statistic explains nothing: it counts as above.
        let outcome = if statistic > upper || statistic.is_nan() {
            ChiSquareOutcome::AboveNoise
        } else if statistic < lower {
            ChiSquareOutcome::BelowNoise
        } else {
            ChiSquareOutcome::Consistent
        };
        let variance_ratio = statistic / nu;
        Self {
            dof,
            statistic,
            variance_ratio,
            sigmas_from_noise: (variance_ratio - 1.0) / libm::sqrt(2.0 / nu),
            lower_bound: lower / nu,
            upper_bound: upper / nu,
            level,
            outcome,
        }
    }

    /// Whether the test failed on either side.
    pub fn failed(&self) -> bool {
        self.outcome != ChiSquareOutcome::Consistent
    }

    /// By how much the stated σ exceeds the one the residuals show, `1/√(T/ν)`.
    pub fn stated_sigma_factor(&self) -> f64 {
        1.0 / libm::sqrt(self.variance_ratio.max(f64::MIN_POSITIVE))
    }
}

/// Iterations of the series and the continued fraction (they converge in well under 100 terms
/// for the ν of a calibration; the bound only stops a runaway on absurd input).
const GAMMA_ITERATIONS: usize = 10_000;
/// Relative accuracy of the series and the continued fraction.
const GAMMA_EPSILON: f64 = 1e-15;

/// The regularised lower incomplete gamma function `P(a, x)` for `a > 0`, `x ≥ 0`: the series
/// below `a + 1`, the (modified Lentz) continued fraction of `Q = 1 − P` above it.
fn regularized_gamma_p(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let log_prefactor = -x + a * libm::log(x) - libm::lgamma(a);
    if x < a + 1.0 {
        let (mut term, mut sum, mut n) = (1.0 / a, 1.0 / a, a);
        for _ in 0..GAMMA_ITERATIONS {
            n += 1.0;
            term *= x / n;
            sum += term;
            if term.abs() < sum.abs() * GAMMA_EPSILON {
                break;
            }
        }
        (sum * libm::exp(log_prefactor)).min(1.0)
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..GAMMA_ITERATIONS {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let step = d * c;
            h *= step;
            if (step - 1.0).abs() < GAMMA_EPSILON {
                break;
            }
        }
        (1.0 - libm::exp(log_prefactor) * h).max(0.0)
    }
}

/// The χ²(ν) distribution function at `x`.
pub fn chi_square_cdf(nu: f64, x: f64) -> f64 {
    regularized_gamma_p(0.5 * nu, 0.5 * x)
}

/// Bisection steps of the quantile (the bracket shrinks 2⁻²⁰⁰: to the last bit).
const QUANTILE_ITERATIONS: usize = 200;

/// The χ²(ν) quantile at probability `p` in (0, 1), by bisection of [`chi_square_cdf`].
pub fn chi_square_quantile(nu: f64, p: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, nu + 100.0 * libm::sqrt(2.0 * nu) + 1000.0);
    for _ in 0..QUANTILE_ITERATIONS {
        let mid = 0.5 * (lo + hi);
        if chi_square_cdf(nu, mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Tabulated quantiles (Abramowitz & Stegun Table 26.8; ν = 2 in closed form).
    #[test]
    fn quantiles_match_the_tables() {
        for (nu, p, want) in [
            (1.0, 0.95, 3.841_458_820_694_124),
            (2.0, 0.999, -2.0 * libm::log(0.001)),
            (10.0, 0.001, 1.478_743),
            (10.0, 0.999, 29.588_298),
            (100.0, 0.05, 77.929_5),
            (100.0, 0.5, 99.334_1),
            (100.0, 0.95, 124.342_1),
        ] {
            let got = chi_square_quantile(nu, p);
            assert!(
                (got - want).abs() < 2e-4 * want,
                "ν {nu} p {p}: {got} vs {want}"
            );
        }
    }

    /// The two sides: a ratio of 1 passes; far above or below fails on its side; only the
    /// upper side is tested for noise-free data.
    #[test]
    fn the_test_has_two_sides() {
        let nu = 400;
        let at =
            |ratio: f64, two_sided| ChiSquareTest::new(ratio * nu as f64, nu, 0.001, two_sided);
        assert_eq!(at(1.0, true).outcome, ChiSquareOutcome::Consistent);
        assert_eq!(at(1.5, true).outcome, ChiSquareOutcome::AboveNoise);
        assert_eq!(at(0.6, true).outcome, ChiSquareOutcome::BelowNoise);
        assert_eq!(at(1e-12, false).outcome, ChiSquareOutcome::Consistent);
        assert!((at(1.0 / 36.0, true).stated_sigma_factor() - 6.0).abs() < 1e-9);
        assert_eq!(at(f64::NAN, true).outcome, ChiSquareOutcome::AboveNoise);
    }
}
