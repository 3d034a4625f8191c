//! Tests of the Levenberg–Marquardt solver (`tscal-lm`) on problems with known answers.

use faer::MatMut;
use tscal_lm::{
    CovarianceError, EvalError, Loss, Options, Problem, Robust, Solution, SolveError, StepSolver,
    Termination, solve,
};

/// The step solver a property test draws.
fn step_solver(normal_equations: bool) -> StepSolver {
    if normal_equations {
        StepSolver::NormalEquations
    } else {
        StepSolver::Svd
    }
}

/// A curve `y = f(b, x)` fitted to (x, y) samples, with the model's analytic gradient in `b`.
struct CurveFit {
    x: Vec<f64>,
    y: Vec<f64>,
    names: &'static [&'static str],
    model: fn(&[f64], f64) -> f64,
    gradient: fn(&[f64], f64, &mut [f64]),
}

impl Problem for CurveFit {
    type Params = Vec<f64>;
    fn residual_count(&self) -> usize {
        self.x.len()
    }
    fn tangent_dim(&self) -> usize {
        self.names.len()
    }
    fn param_names(&self) -> Vec<String> {
        self.names.iter().map(|n| n.to_string()).collect()
    }
    fn evaluate(
        &self,
        b: &Vec<f64>,
        r: &mut [f64],
        jacobian: Option<MatMut<'_, f64>>,
    ) -> Result<(), EvalError> {
        for (i, (&x, &y)) in self.x.iter().zip(&self.y).enumerate() {
            r[i] = (self.model)(b, x) - y;
        }
        if let Some(mut jacobian) = jacobian {
            let mut g = vec![0.0; b.len()];
            for (i, &x) in self.x.iter().enumerate() {
                (self.gradient)(b, x, &mut g);
                for (j, g) in g.iter().enumerate() {
                    jacobian[(i, j)] = *g;
                }
            }
        }
        Ok(())
    }
    fn retract(&self, b: &Vec<f64>, delta: &[f64]) -> Vec<f64> {
        b.iter().zip(delta).map(|(b, d)| b + d).collect()
    }
    fn tangent_magnitudes(&self, b: &Vec<f64>, magnitudes: &mut [f64]) {
        for (m, b) in magnitudes.iter_mut().zip(b) {
            *m = b.abs();
        }
    }
}

fn assert_relative(label: &str, got: f64, want: f64, tolerance: f64) {
    let error = ((got - want) / want).abs();
    assert!(
        error <= tolerance,
        "{label}: got {got:.12e}, want {want:.12e} (relative error {error:.2e})"
    );
}

fn residual_sum_of_squares<P>(solution: &Solution<P>) -> f64 {
    solution.residuals.iter().map(|r| r * r).sum()
}

// ---------------------------------------------------------------------------------------------
// Rosenbrock: r = (10 (x₂ − x₁²), 1 − x₁), minimum 0 at (1, 1), the curved valley from (−1.2, 1).

struct Rosenbrock;

impl Problem for Rosenbrock {
    type Params = [f64; 2];
    fn residual_count(&self) -> usize {
        2
    }
    fn tangent_dim(&self) -> usize {
        2
    }
    fn param_names(&self) -> Vec<String> {
        vec!["x1".into(), "x2".into()]
    }
    fn evaluate(
        &self,
        p: &[f64; 2],
        r: &mut [f64],
        jacobian: Option<MatMut<'_, f64>>,
    ) -> Result<(), EvalError> {
        r[0] = 10.0 * (p[1] - p[0] * p[0]);
        r[1] = 1.0 - p[0];
        if let Some(mut jacobian) = jacobian {
            jacobian[(0, 0)] = -20.0 * p[0];
            jacobian[(0, 1)] = 10.0;
            jacobian[(1, 0)] = -1.0;
        }
        Ok(())
    }
    fn retract(&self, p: &[f64; 2], delta: &[f64]) -> [f64; 2] {
        [p[0] + delta[0], p[1] + delta[1]]
    }
}

#[test]
fn rosenbrock_reaches_the_minimum_from_the_classic_start() {
    let solution = solve(&Rosenbrock, [-1.2, 1.0], &Options::default()).unwrap();
    assert!(
        solution.termination.converged(),
        "{:?}",
        solution.termination
    );
    assert!(
        (solution.params[0] - 1.0).abs() < 1e-12 && (solution.params[1] - 1.0).abs() < 1e-12,
        "{:?}",
        solution.params
    );
    assert!(solution.cost < 1e-24);
    assert!(
        solution.iterations < 30,
        "{} iterations",
        solution.iterations
    );
}

// ---------------------------------------------------------------------------------------------
// NIST StRD nonlinear regression, certified values (https://www.itl.nist.gov/div898/strd/nls/).

/// Misra1a (lower difficulty): y = b1 (1 − exp(−b2 x)).
fn misra1a() -> CurveFit {
    CurveFit {
        x: vec![
            77.6, 114.9, 141.1, 190.8, 239.9, 289.0, 332.8, 378.4, 434.8, 477.3, 536.8, 593.1,
            689.1, 760.0,
        ],
        y: vec![
            10.07, 14.73, 17.94, 23.93, 29.61, 35.18, 40.02, 44.82, 50.76, 55.05, 61.01, 66.40,
            75.47, 81.78,
        ],
        names: &["b1", "b2"],
        model: |b, x| b[0] * (1.0 - (-b[1] * x).exp()),
        gradient: |b, x, g| {
            g[0] = 1.0 - (-b[1] * x).exp();
            g[1] = b[0] * x * (-b[1] * x).exp();
        },
    }
}

/// MGH09 (higher difficulty, Kowalik & Osborne): y = b1 (x² + x b2) / (x² + x b3 + b4).
fn mgh09() -> CurveFit {
    CurveFit {
        x: vec![
            4.0, 2.0, 1.0, 0.5, 0.25, 0.167, 0.125, 0.1, 0.0833, 0.0714, 0.0625,
        ],
        y: vec![
            0.1957, 0.1947, 0.1735, 0.1600, 0.0844, 0.0627, 0.0456, 0.0342, 0.0323, 0.0235, 0.0246,
        ],
        names: &["b1", "b2", "b3", "b4"],
        model: |b, x| b[0] * (x * x + x * b[1]) / (x * x + x * b[2] + b[3]),
        gradient: |b, x, g| {
            let numerator = x * x + x * b[1];
            let denominator = x * x + x * b[2] + b[3];
            g[0] = numerator / denominator;
            g[1] = b[0] * x / denominator;
            g[2] = -b[0] * numerator * x / (denominator * denominator);
            g[3] = -b[0] * numerator / (denominator * denominator);
        },
    }
}

/// BoxBOD (higher difficulty): y = b1 (1 − exp(−b2 x)).
fn box_bod() -> CurveFit {
    CurveFit {
        x: vec![1.0, 2.0, 3.0, 5.0, 7.0, 10.0],
        y: vec![109.0, 149.0, 149.0, 191.0, 213.0, 224.0],
        names: &["b1", "b2"],
        model: misra1a().model,
        gradient: misra1a().gradient,
    }
}

/// Certified results of one NIST problem.
struct Certified {
    params: &'static [f64],
    std_dev: &'static [f64],
    residual_sum_of_squares: f64,
}

const MISRA1A: Certified = Certified {
    params: &[2.3894212918e+02, 5.5015643181e-04],
    std_dev: &[2.7070075241e+00, 7.2668688436e-06],
    residual_sum_of_squares: 1.2455138894e-01,
};

const MGH09: Certified = Certified {
    params: &[
        1.9280693458e-01,
        1.9128232873e-01,
        1.2305650693e-01,
        1.3606233068e-01,
    ],
    std_dev: &[
        1.1435312227e-02,
        1.9633220911e-01,
        8.0842031232e-02,
        9.0025542308e-02,
    ],
    residual_sum_of_squares: 3.0750560385e-04,
};

const BOX_BOD: Certified = Certified {
    params: &[2.1380940889e+02, 5.4723748542e-01],
    std_dev: &[1.2354515176e+01, 1.0455993237e-01],
    residual_sum_of_squares: 1.1680088766e+03,
};

/// Solves with tolerances at the limit of double precision and checks the certified values to
/// 7 significant digits (LRE ≥ 7): the cost resolves a parameter only to about
/// `σ·√(ε·m/s²)·s`, which for MGH09's poorly determined b2 is ≈ 4e-8 relative.
fn check_certified(label: &str, problem: &CurveFit, start: &[f64], certified: &Certified) {
    let options = Options::default()
        .with_ftol(1e-15)
        .with_xtol(1e-15)
        .with_gtol(1e-15);
    let solution = solve(problem, start.to_vec(), &options).unwrap();
    assert!(
        solution.termination.converged(),
        "{label}: {:?}",
        solution.termination
    );
    for (j, (&got, &want)) in solution.params.iter().zip(certified.params).enumerate() {
        assert_relative(&format!("{label} b{}", j + 1), got, want, 1e-7);
    }
    assert_relative(
        &format!("{label} RSS"),
        residual_sum_of_squares(&solution),
        certified.residual_sum_of_squares,
        1e-9,
    );
    let covariance = solution.covariance.as_ref().unwrap();
    for (j, (&got, &want)) in covariance.std_dev.iter().zip(certified.std_dev).enumerate() {
        assert_relative(&format!("{label} σ(b{})", j + 1), got, want, 1e-6);
    }
    eprintln!(
        "{label}: {} iterations, {} evaluations, {:?}",
        solution.iterations, solution.evaluations, solution.termination
    );
}

#[test]
fn nist_misra1a_from_both_starts() {
    check_certified("Misra1a start 1", &misra1a(), &[500.0, 1e-4], &MISRA1A);
    check_certified("Misra1a start 2", &misra1a(), &[250.0, 5e-4], &MISRA1A);
}

#[test]
fn nist_mgh09_from_both_starts() {
    check_certified("MGH09 start 1", &mgh09(), &[25.0, 39.0, 41.5, 39.0], &MGH09);
    check_certified(
        "MGH09 start 2",
        &mgh09(),
        &[0.25, 0.39, 0.415, 0.39],
        &MGH09,
    );
}

#[test]
fn nist_box_bod_from_both_starts() {
    check_certified("BoxBOD start 1", &box_bod(), &[1.0, 1.0], &BOX_BOD);
    check_certified("BoxBOD start 2", &box_bod(), &[100.0, 0.75], &BOX_BOD);
}

// ---------------------------------------------------------------------------------------------
// Exponential decay on noise-free data: the truth is recovered to 1e-10.

fn exponential(truth: &[f64]) -> CurveFit {
    let model: fn(&[f64], f64) -> f64 = |b, x| b[0] * (-b[1] * x).exp() + b[2];
    let x: Vec<f64> = (0..40).map(|i| 0.1 * f64::from(i)).collect();
    let y = x.iter().map(|&x| model(truth, x)).collect();
    CurveFit {
        x,
        y,
        names: &["amplitude", "rate", "offset"],
        model,
        gradient: |b, x, g| {
            g[0] = (-b[1] * x).exp();
            g[1] = -b[0] * x * (-b[1] * x).exp();
            g[2] = 1.0;
        },
    }
}

#[test]
fn exponential_recovers_truth_on_noise_free_data() {
    let truth = [3.7, 1.3, -0.4];
    let solution = solve(
        &exponential(&truth),
        vec![1.0, 0.2, 0.0],
        &Options::default(),
    )
    .unwrap();
    assert!(
        solution.termination.converged(),
        "{:?}",
        solution.termination
    );
    for (got, want) in solution.params.iter().zip(&truth) {
        assert!((got - want).abs() <= 1e-10 * want.abs(), "{got} vs {want}");
    }
    eprintln!(
        "exponential: {} iterations, {:?}",
        solution.iterations, solution.termination
    );
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
    /// Any decaying exponential, from a start 30 % off in every parameter, with or without a
    /// robust loss (which must not bias a noise-free fit).
    #[test]
    fn exponential_recovers_any_truth_on_noise_free_data(
        amplitude in 0.5..5.0f64,
        rate in 0.3..2.0f64,
        offset in -1.0..1.0f64,
        factors in proptest::array::uniform3(0.7..1.3f64),
        robust in proptest::bool::ANY,
        normal_equations in proptest::bool::ANY,
    ) {
        let truth = [amplitude, rate, offset];
        let start: Vec<f64> = truth.iter().zip(factors).map(|(t, f)| t * f).collect();
        let robust = robust.then(|| Robust::new(Loss::Cauchy, 0.01));
        let options = Options::default()
            .with_robust(robust)
            .with_step_solver(step_solver(normal_equations));
        let solution = solve(&exponential(&truth), start, &options).unwrap();
        proptest::prop_assert!(solution.termination.converged(), "{:?}", solution.termination);
        for (got, want) in solution.params.iter().zip(&truth) {
            proptest::prop_assert!((got - want).abs() <= 1e-10 * (1.0 + want.abs()), "{got} vs {want}");
        }
    }
}

#[test]
fn rosenbrock_stops_at_the_iteration_cap_when_told() {
    let options = Options::default().with_max_iterations(2);
    let solution = solve(&Rosenbrock, [-1.2, 1.0], &options).unwrap();
    assert_eq!(solution.termination, Termination::IterationLimit);
    assert_eq!(solution.iterations, 2);
    assert!(solution.cost < solution.initial_cost);
}

// ---------------------------------------------------------------------------------------------
// Deterministic Gaussian noise (SplitMix64 + Box–Muller): seeded, no extra dependency.

struct Gaussian(u64);

impl Gaussian {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        // 53 random bits in (0, 1].
        ((z >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }

    fn sample(&mut self, sigma: f64) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        sigma * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

// ---------------------------------------------------------------------------------------------
// Rotation manifold: fit `a_i = scale · a_from_b · b_i` on SO(3) with the geodesic (left) retract
// `a_from_b ← exp(δθ) · a_from_b`; ∂r_i/∂δθ = −scale [a_from_b b_i]×, ∂r_i/∂scale = a_from_b b_i.

use nalgebra::{Rotation3, Vector3};

struct RotationFit {
    vectors_in_b: Vec<Vector3<f64>>,
    vectors_in_a: Vec<Vector3<f64>>,
}

#[derive(Debug, Clone)]
struct RotationState {
    a_from_b: Rotation3<f64>,
    scale: f64,
}

impl Problem for RotationFit {
    type Params = RotationState;
    fn residual_count(&self) -> usize {
        3 * self.vectors_in_b.len()
    }
    fn tangent_dim(&self) -> usize {
        4
    }
    fn param_names(&self) -> Vec<String> {
        ["a_from_b.rx", "a_from_b.ry", "a_from_b.rz", "scale"]
            .map(String::from)
            .to_vec()
    }
    fn evaluate(
        &self,
        p: &RotationState,
        r: &mut [f64],
        jacobian: Option<MatMut<'_, f64>>,
    ) -> Result<(), EvalError> {
        let mut jacobian = jacobian;
        for (i, (b, a)) in self.vectors_in_b.iter().zip(&self.vectors_in_a).enumerate() {
            let rotated = p.a_from_b * b;
            let residual = p.scale * rotated - a;
            r[3 * i..3 * i + 3].copy_from_slice(residual.as_slice());
            if let Some(jacobian) = jacobian.as_mut() {
                let d_rotation = -p.scale * rotated.cross_matrix();
                for row in 0..3 {
                    for col in 0..3 {
                        jacobian[(3 * i + row, col)] = d_rotation[(row, col)];
                    }
                    jacobian[(3 * i + row, 3)] = rotated[row];
                }
            }
        }
        Ok(())
    }
    fn retract(&self, p: &RotationState, delta: &[f64]) -> RotationState {
        let step = Rotation3::from_scaled_axis(Vector3::new(delta[0], delta[1], delta[2]));
        RotationState {
            a_from_b: step * p.a_from_b,
            scale: p.scale + delta[3],
        }
    }
    fn blocks(&self) -> tscal_lm::BlockLayout {
        tscal_lm::BlockLayout::Uniform(3)
    }
}

fn rotation_fit(
    truth: &RotationState,
    count: usize,
    noise: &mut Gaussian,
    sigma: f64,
) -> RotationFit {
    let vectors_in_b: Vec<Vector3<f64>> = (0..count)
        .map(|_| Vector3::new(noise.sample(1.0), noise.sample(1.0), noise.sample(1.0)))
        .collect();
    let vectors_in_a = vectors_in_b
        .iter()
        .map(|b| {
            truth.scale * (truth.a_from_b * b)
                + Vector3::new(
                    noise.sample(sigma),
                    noise.sample(sigma),
                    noise.sample(sigma),
                )
        })
        .collect();
    RotationFit {
        vectors_in_b,
        vectors_in_a,
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(200))]
    /// Noise-free vector pairs: from a start up to 2 rad away, the geodesic retract converges to
    /// the true rotation and scale. (Starts near π away can reach the fit's other stationary
    /// point, a half turn off with the scale absorbing the rest: a random-seed run found one at
    /// ‖ΔR‖ = 2.83, so the domain is stated, not left to chance.)
    #[test]
    fn rotation_fit_recovers_truth_on_noise_free_data(
        axis in proptest::array::uniform3(-1.0..1.0f64),
        start_axis in proptest::array::uniform3(-1.4..1.4f64),
        scale in 0.5..2.0f64,
        seed in 0u64..1000,
        normal_equations in proptest::bool::ANY,
    ) {
        proptest::prop_assume!(Vector3::from(start_axis).norm() <= 2.0);
        let truth = RotationState { a_from_b: Rotation3::from_scaled_axis(Vector3::from(axis) * 1.5), scale };
        let problem = rotation_fit(&truth, 6, &mut Gaussian(seed), 0.0);
        let start = RotationState {
            a_from_b: Rotation3::from_scaled_axis(Vector3::from(start_axis)) * truth.a_from_b,
            scale: 1.0,
        };
        let options = Options::default().with_step_solver(step_solver(normal_equations));
        let solution = solve(&problem, start, &options).unwrap();
        proptest::prop_assert!(solution.termination.converged(), "{:?}", solution.termination);
        // ‖ΔR‖_F ≈ √2·angle, without the √ε floor of an acos-based angle.
        let rotation_error = (solution.params.a_from_b.matrix() - truth.a_from_b.matrix()).norm();
        proptest::prop_assert!(rotation_error < 1e-10, "rotation off by ‖ΔR‖ = {rotation_error}");
        proptest::prop_assert!((solution.params.scale - scale).abs() < 1e-10 * scale);
    }
}

// ---------------------------------------------------------------------------------------------
// Rank deficiency: two parameters that enter only as their sum are named.

fn sum_only(x: Vec<f64>) -> CurveFit {
    let model: fn(&[f64], f64) -> f64 = |b, x| (b[0] + b[1]) * x + b[2] * x * x;
    let y = x.iter().map(|&x| model(&[0.7, 0.8, -0.2], x)).collect();
    CurveFit {
        x,
        y,
        names: &["slope_a", "slope_b", "curvature"],
        model,
        gradient: |_, x, g| {
            g[0] = x;
            g[1] = x;
            g[2] = x * x;
        },
    }
}

#[test]
fn parameters_entering_only_as_a_sum_are_named_undeterminable() {
    let problem = sum_only((1..=10).map(f64::from).collect());
    // The normal matrix is singular here: its Gauss–Newton step is the minimum-norm one too.
    for step_solver in [StepSolver::Svd, StepSolver::NormalEquations] {
        for conditioning in [true, false] {
            let options = Options::default()
                .with_step_solver(step_solver)
                .with_conditioning(conditioning);
            let solution = solve(&problem, vec![0.0, 0.0, 0.0], &options).unwrap();
            undeterminable_sum_is_named(&solution);
        }
    }
}

fn undeterminable_sum_is_named(solution: &Solution<Vec<f64>>) {
    // The fit itself still converges: the sum and the curvature are determined.
    assert!(
        solution.termination.converged(),
        "{:?}",
        solution.termination
    );
    assert!((solution.params[0] + solution.params[1] - 1.5).abs() < 1e-10);
    match &solution.covariance {
        Err(CovarianceError::Undeterminable {
            names,
            null_directions,
            ..
        }) => {
            assert_eq!(names, &["slope_a", "slope_b"]);
            assert_eq!(null_directions.len(), 1);
            let message = solution.covariance.as_ref().unwrap_err().to_string();
            assert!(
                message.starts_with(
                    "these parameters cannot be determined from these positions: slope_a, slope_b"
                ),
                "{message}"
            );
        }
        other => panic!("expected a rank deficiency, got {other:?}"),
    }
}

/// The control of the test above: the same three parameters, the second now multiplying x³.
fn well_posed() -> CurveFit {
    let x: Vec<f64> = (1..=10).map(f64::from).collect();
    let model: fn(&[f64], f64) -> f64 = |b, x| b[0] * x + b[1] * x * x * x + b[2] * x * x;
    let y = x
        .iter()
        .map(|&x| model(&[0.7, 0.8, -0.2], x) + 0.01 * (x * 7.3).sin())
        .collect();
    CurveFit {
        x,
        y,
        names: &["slope_a", "cubic", "curvature"],
        model,
        gradient: |_, x, g| {
            g[0] = x;
            g[1] = x * x * x;
            g[2] = x * x;
        },
    }
}

#[test]
fn a_well_posed_variant_of_the_same_fit_has_a_covariance() {
    let solution = solve(&well_posed(), vec![0.0, 0.0, 0.0], &Options::default()).unwrap();
    let covariance = solution.covariance.as_ref().unwrap();
    let (Some(condition), Some(scaled_condition)) =
        (covariance.condition, covariance.scaled_condition)
    else {
        panic!("the default options compute the condition numbers");
    };
    assert!(condition > scaled_condition, "column scaling helps");
    for j in 0..3 {
        assert!((covariance.correlation[(j, j)] - 1.0).abs() < 1e-12);
    }
}

#[test]
fn without_the_condition_numbers_the_covariance_is_the_same() {
    let problem = well_posed();
    let with = solve(&problem, vec![0.0, 0.0, 0.0], &Options::default()).unwrap();
    let options = Options::default().with_conditioning(false);
    let without = solve(&problem, vec![0.0, 0.0, 0.0], &options).unwrap();
    let (with, without) = (with.covariance.unwrap(), without.covariance.unwrap());
    assert_eq!(with.matrix, without.matrix);
    assert_eq!(with.std_dev, without.std_dev);
    assert_eq!((without.condition, without.scaled_condition), (None, None));
}

#[test]
fn the_existence_test_is_exact_where_the_bound_is_loose() {
    // Tolerances just either side of the fit's own 1/κ: the Frobenius bound cannot decide
    // either (it is at least κ), so the singular values do, with or without the condition
    // numbers.
    let problem = well_posed();
    let reference = solve(&problem, vec![0.0, 0.0, 0.0], &Options::default()).unwrap();
    let scaled_condition = reference.covariance.unwrap().scaled_condition.unwrap();
    for conditioning in [true, false] {
        let at = |factor: f64| {
            Options::default()
                .with_singular_tolerance(factor / scaled_condition)
                .with_conditioning(conditioning)
        };
        let regular = solve(&problem, vec![0.0, 0.0, 0.0], &at(0.99)).unwrap();
        assert!(regular.covariance.is_ok(), "{:?}", regular.covariance);
        let singular = solve(&problem, vec![0.0, 0.0, 0.0], &at(1.01)).unwrap();
        assert!(
            matches!(
                singular.covariance,
                Err(CovarianceError::Undeterminable { .. })
            ),
            "{:?}",
            singular.covariance
        );
    }
}

#[test]
fn no_covariance_when_none_is_asked_for() {
    let options = Options::default().with_covariance(false);
    let solution = solve(&well_posed(), vec![0.0, 0.0, 0.0], &options).unwrap();
    assert!(solution.termination.converged());
    assert_eq!(
        solution.covariance.unwrap_err(),
        CovarianceError::NotRequested
    );
}

// ---------------------------------------------------------------------------------------------
// Robust loss: gross outliers in 2-residual blocks are down-weighted and flagged.

/// A 2-D track `(x0 + vx t, y0 + vy t)` observed at times t, one 2-residual block per sample.
struct Track {
    t: Vec<f64>,
    observed: Vec<[f64; 2]>,
}

impl Problem for Track {
    type Params = [f64; 4];
    fn residual_count(&self) -> usize {
        2 * self.t.len()
    }
    fn tangent_dim(&self) -> usize {
        4
    }
    fn param_names(&self) -> Vec<String> {
        ["x0", "vx", "y0", "vy"].map(String::from).to_vec()
    }
    fn evaluate(
        &self,
        p: &[f64; 4],
        r: &mut [f64],
        jacobian: Option<MatMut<'_, f64>>,
    ) -> Result<(), EvalError> {
        let mut jacobian = jacobian;
        for (i, (&t, observed)) in self.t.iter().zip(&self.observed).enumerate() {
            r[2 * i] = p[0] + p[1] * t - observed[0];
            r[2 * i + 1] = p[2] + p[3] * t - observed[1];
            if let Some(jacobian) = jacobian.as_mut() {
                jacobian[(2 * i, 0)] = 1.0;
                jacobian[(2 * i, 1)] = t;
                jacobian[(2 * i + 1, 2)] = 1.0;
                jacobian[(2 * i + 1, 3)] = t;
            }
        }
        Ok(())
    }
    fn retract(&self, p: &[f64; 4], delta: &[f64]) -> [f64; 4] {
        [
            p[0] + delta[0],
            p[1] + delta[1],
            p[2] + delta[2],
            p[3] + delta[3],
        ]
    }
    fn blocks(&self) -> tscal_lm::BlockLayout {
        tscal_lm::BlockLayout::Uniform(2)
    }
}

const TRACK_TRUTH: [f64; 4] = [1.0, 0.5, -2.0, 0.25];

/// 200 samples with noise σ per axis, and every 20th (i ≡ 7 mod 20) shifted by (40σ, −20σ).
fn track_with_outliers(sigma: f64, seed: u64) -> (Track, Vec<usize>) {
    let mut noise = Gaussian(seed);
    let t: Vec<f64> = (0..200).map(|i| 0.05 * f64::from(i)).collect();
    let outliers: Vec<usize> = (7..200).step_by(20).collect();
    let observed = t
        .iter()
        .enumerate()
        .map(|(i, &t)| {
            let gross = if outliers.contains(&i) {
                40.0 * sigma
            } else {
                0.0
            };
            [
                TRACK_TRUTH[0] + TRACK_TRUTH[1] * t + noise.sample(sigma) + gross,
                TRACK_TRUTH[2] + TRACK_TRUTH[3] * t + noise.sample(sigma) - 0.5 * gross,
            ]
        })
        .collect();
    (Track { t, observed }, outliers)
}

#[test]
fn robust_loss_keeps_the_fit_near_truth_and_flags_the_outliers() {
    let sigma = 0.01;
    for loss in [Loss::Huber, Loss::Cauchy] {
        let (track, outliers) = track_with_outliers(sigma, 11);
        let plain = solve(&track, [0.0; 4], &Options::default()).unwrap();
        let options = Options::default().with_robust(Some(Robust::new(loss, 2.0 * sigma)));
        // Start the robust fit from the plain one, as a caller would.
        let robust = solve(&track, plain.params, &options).unwrap();
        assert!(
            robust.termination.converged(),
            "{loss:?}: {:?}",
            robust.termination
        );
        let std_dev = &robust.covariance.as_ref().unwrap().std_dev;
        let sigmas_off = |params: &[f64; 4]| {
            (0..4)
                .map(|j| (params[j] - TRACK_TRUTH[j]).abs() / std_dev[j])
                .fold(0.0, f64::max)
        };
        assert!(
            sigmas_off(&plain.params) > 4.0,
            "the outliers must matter to the plain fit"
        );
        assert!(
            sigmas_off(&robust.params) < 4.0,
            "{loss:?}: {} σ off",
            sigmas_off(&robust.params)
        );
        let report = robust.robust.as_ref().unwrap();
        let rejected: Vec<usize> = report.rejected().map(|b| b.block).collect();
        assert_eq!(rejected, outliers, "{loss:?}");
        assert!(report.down_weighted().count() >= outliers.len());
        for &block in &outliers {
            assert!(
                report.blocks[block].weight < 0.1,
                "{loss:?} block {block}: {:?}",
                report.blocks[block]
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The reported covariance is honest: it matches the empirical spread over noisy seeds.

#[test]
fn covariance_matches_the_empirical_spread_over_seeds() {
    let truth = [3.7, 1.3, -0.4];
    let clean = exponential(&truth);
    let sigma = 0.02;
    let seeds = 400;
    let mut sum = [0.0; 3];
    let mut sum_squares = [0.0; 3];
    let mut reported = [0.0; 3];
    let mut s2_sum = 0.0;
    for seed in 0..seeds {
        let mut noise = Gaussian(1000 + seed);
        let noisy = CurveFit {
            y: clean.y.iter().map(|y| y + noise.sample(sigma)).collect(),
            ..exponential(&truth)
        };
        let solution = solve(&noisy, truth.to_vec(), &Options::default()).unwrap();
        assert!(solution.termination.converged());
        let covariance = solution.covariance.as_ref().unwrap();
        s2_sum += covariance.s2;
        for j in 0..3 {
            let error = solution.params[j] - truth[j];
            sum[j] += error;
            sum_squares[j] += error * error;
            reported[j] += covariance.std_dev[j];
        }
    }
    let n = seeds as f64;
    // s² estimates σ²: its mean over seeds is within a few percent.
    assert!(
        (s2_sum / n / (sigma * sigma) - 1.0).abs() < 0.05,
        "mean s² / σ² = {}",
        s2_sum / n / (sigma * sigma)
    );
    for j in 0..3 {
        let mean = sum[j] / n;
        let empirical = (sum_squares[j] / n - mean * mean).sqrt();
        let reported = reported[j] / n;
        // 400 seeds estimate a standard deviation to ≈ 3.5 % (1/√(2·400)): 12 % is > 3 of those.
        assert!(
            (empirical / reported - 1.0).abs() < 0.12,
            "p{j}: empirical {empirical:.4e}, reported {reported:.4e}"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Input checks and failed evaluations.

/// `r = ln(p) − ln(target)`: only defined for p > 0, so a full Gauss–Newton step from far away
/// leaves the domain.
struct LogFit {
    target: f64,
}

impl Problem for LogFit {
    type Params = f64;
    fn residual_count(&self) -> usize {
        1
    }
    fn tangent_dim(&self) -> usize {
        1
    }
    fn param_names(&self) -> Vec<String> {
        vec!["p".into()]
    }
    fn evaluate(
        &self,
        p: &f64,
        r: &mut [f64],
        jacobian: Option<MatMut<'_, f64>>,
    ) -> Result<(), EvalError> {
        if *p <= 0.0 {
            return Err(EvalError::at_block(0, format!("p = {p} is not positive")));
        }
        r[0] = p.ln() - self.target.ln();
        if let Some(mut jacobian) = jacobian {
            jacobian[(0, 0)] = 1.0 / p;
        }
        Ok(())
    }
    fn retract(&self, p: &f64, delta: &[f64]) -> f64 {
        p + delta[0]
    }
}

#[test]
fn steps_outside_the_domain_shrink_the_trust_region_and_the_fit_still_converges() {
    let solution = solve(&LogFit { target: 1e-3 }, 100.0, &Options::default()).unwrap();
    assert!(
        solution.termination.converged(),
        "{:?}",
        solution.termination
    );
    assert!((solution.params - 1e-3).abs() < 1e-12);
}

#[test]
fn a_start_outside_the_domain_is_refused() {
    let error = solve(&LogFit { target: 1.0 }, -1.0, &Options::default()).unwrap_err();
    assert_eq!(
        error,
        SolveError::InitialEvaluation(EvalError::at_block(0, "p = -1 is not positive"))
    );
    assert_eq!(
        error.to_string(),
        "the residuals cannot be evaluated at the initial parameters: residual block 0: p = -1 is not positive"
    );
}

#[test]
fn malformed_problems_and_options_are_refused() {
    let too_few = CurveFit {
        x: vec![1.0],
        y: vec![2.0],
        ..misra1a()
    };
    assert_eq!(
        solve(&too_few, vec![1.0, 1.0], &Options::default()).unwrap_err(),
        SolveError::TooFewResiduals {
            residuals: 1,
            params: 2
        }
    );
    let odd = Track {
        t: vec![0.0, 1.0, 2.0],
        observed: vec![[0.0; 2]; 3],
    };
    let options = Options::default().with_ftol(-1.0);
    assert_eq!(
        solve(&odd, [0.0; 4], &options).unwrap_err(),
        SolveError::InvalidOption {
            name: "ftol",
            value: -1.0
        }
    );
    assert_eq!(tscal_lm::BlockLayout::Uniform(2).ends(5), None);
    assert_eq!(tscal_lm::BlockLayout::Ends(vec![2, 2, 5]).ends(5), None);
    assert_eq!(
        tscal_lm::BlockLayout::Ends(vec![2, 3, 5]).ends(5),
        Some(vec![2, 3, 5])
    );
}

// ---------------------------------------------------------------------------------------------
// A problem shaped like the sensor calibration ([G] Eqs. 11–14, simplified: no beam correction):
// 208 table positions (α, β) × 2 pixel residuals, 10 parameters (c_from_r on SO(3), φ, ax, ay,
// u0, v0, k1, k2): `beam_in_c = c_from_r · r_from_base(α, β) · [cos φ, sin φ, 0]`, with
// `r_from_base = Ry(−β) Rz(−α)`; raw condition ~1e5 because ax ~ 2000 px while k2 acts on ρ² ~ 1e-3.

#[derive(Debug, Clone)]
struct CameraState {
    c_from_r: Rotation3<f64>,
    /// φ (rad), ax, ay, u0, v0 (px), k1, k2.
    intrinsics: [f64; 7],
}

struct CameraFit {
    /// Table angles (α, β) per position (rad).
    angles: Vec<(f64, f64)>,
    spots_px: Vec<[f64; 2]>,
}

impl CameraFit {
    /// Modelled pixel of position `i` and, if asked, its 2 × 10 Jacobian rows.
    fn project(
        &self,
        p: &CameraState,
        (alpha, beta): (f64, f64),
        jacobian: Option<&mut [[f64; 10]; 2]>,
    ) -> [f64; 2] {
        let [phi, ax, ay, u0, v0, k1, k2] = p.intrinsics;
        let r_from_base = Rotation3::from_scaled_axis(Vector3::y() * -beta)
            * Rotation3::from_scaled_axis(Vector3::z() * -alpha);
        let c_from_base = p.c_from_r * r_from_base;
        let beam_in_c = c_from_base * Vector3::new(phi.cos(), phi.sin(), 0.0);
        let (x, y) = (beam_in_c.x / beam_in_c.z, beam_in_c.y / beam_in_c.z);
        let rho = x * x + y * y;
        let distortion = 1.0 + k1 * rho + k2 * rho * rho;
        if let Some(jacobian) = jacobian {
            let d_distortion = k1 + 2.0 * k2 * rho;
            // ∂(u, v)/∂(x, y).
            let du = [
                ax * (distortion + 2.0 * x * x * d_distortion),
                ax * 2.0 * x * y * d_distortion,
            ];
            let dv = [
                ay * 2.0 * x * y * d_distortion,
                ay * (distortion + 2.0 * y * y * d_distortion),
            ];
            // ∂(x, y)/∂c.
            let z = beam_in_c.z;
            let dx = Vector3::new(1.0 / z, 0.0, -x / z);
            let dy = Vector3::new(0.0, 1.0 / z, -y / z);
            let du_dc = du[0] * dx + du[1] * dy;
            let dv_dc = dv[0] * dx + dv[1] * dy;
            // ∂c/∂δθ = −[c]× (left retract), ∂c/∂φ = R ∂b/∂φ.
            let dc_dtheta = -beam_in_c.cross_matrix();
            let dc_dphi = c_from_base * Vector3::new(-phi.sin(), phi.cos(), 0.0);
            for (row, d_dc) in [du_dc, dv_dc].iter().enumerate() {
                let d_dtheta = d_dc.transpose() * dc_dtheta;
                jacobian[row][..3].copy_from_slice(d_dtheta.as_slice());
                jacobian[row][3] = d_dc.dot(&dc_dphi);
            }
            jacobian[0][4..].copy_from_slice(&[
                x * distortion,
                0.0,
                1.0,
                0.0,
                ax * x * rho,
                ax * x * rho * rho,
            ]);
            jacobian[1][4..].copy_from_slice(&[
                0.0,
                y * distortion,
                0.0,
                1.0,
                ay * y * rho,
                ay * y * rho * rho,
            ]);
        }
        [ax * x * distortion + u0, ay * y * distortion + v0]
    }

    fn new(truth: &CameraState, noise: &mut Gaussian, sigma_px: f64) -> Self {
        let angles: Vec<(f64, f64)> = (0..16)
            .flat_map(|i| {
                (0..13).map(move |j| {
                    (
                        (-10.0 + 20.0 * f64::from(i) / 15.0).to_radians(),
                        (-8.0 + 16.0 * f64::from(j) / 12.0).to_radians(),
                    )
                })
            })
            .collect();
        let mut fit = CameraFit {
            angles,
            spots_px: Vec::new(),
        };
        fit.spots_px = fit
            .angles
            .iter()
            .map(|&a| {
                let [u, v] = fit.project(truth, a, None);
                [u + noise.sample(sigma_px), v + noise.sample(sigma_px)]
            })
            .collect();
        fit
    }
}

impl Problem for CameraFit {
    type Params = CameraState;
    fn residual_count(&self) -> usize {
        2 * self.angles.len()
    }
    fn tangent_dim(&self) -> usize {
        10
    }
    fn param_names(&self) -> Vec<String> {
        [
            "c_from_r.rx",
            "c_from_r.ry",
            "c_from_r.rz",
            "phi",
            "ax",
            "ay",
            "u0",
            "v0",
            "k1",
            "k2",
        ]
        .map(String::from)
        .to_vec()
    }
    fn evaluate(
        &self,
        p: &CameraState,
        r: &mut [f64],
        jacobian: Option<MatMut<'_, f64>>,
    ) -> Result<(), EvalError> {
        let mut jacobian = jacobian;
        let mut rows = [[0.0; 10]; 2];
        for (i, (&angles, spot)) in self.angles.iter().zip(&self.spots_px).enumerate() {
            let want_jacobian = jacobian.is_some();
            let [u, v] = self.project(p, angles, want_jacobian.then_some(&mut rows));
            r[2 * i] = u - spot[0];
            r[2 * i + 1] = v - spot[1];
            if let Some(jacobian) = jacobian.as_mut() {
                for (k, row) in rows.iter().enumerate() {
                    for (j, &value) in row.iter().enumerate() {
                        jacobian[(2 * i + k, j)] = value;
                    }
                }
            }
        }
        Ok(())
    }
    fn retract(&self, p: &CameraState, delta: &[f64]) -> CameraState {
        let step = Rotation3::from_scaled_axis(Vector3::new(delta[0], delta[1], delta[2]));
        let mut intrinsics = p.intrinsics;
        for (value, d) in intrinsics.iter_mut().zip(&delta[3..]) {
            *value += d;
        }
        CameraState {
            c_from_r: step * p.c_from_r,
            intrinsics,
        }
    }
    fn blocks(&self) -> tscal_lm::BlockLayout {
        tscal_lm::BlockLayout::Uniform(2)
    }
    fn tangent_magnitudes(&self, p: &CameraState, magnitudes: &mut [f64]) {
        magnitudes[..3].fill(1.0);
        for (m, value) in magnitudes[3..].iter_mut().zip(&p.intrinsics) {
            *m = value.abs();
        }
    }
}

/// The camera looks along r's x axis: cam z = r x, cam x = r y, cam y = r z.
fn nominal_c_from_r() -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
        0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0,
    ))
}

fn camera_truth() -> CameraState {
    CameraState {
        c_from_r: Rotation3::from_scaled_axis(Vector3::new(0.01, -0.02, 0.015))
            * nominal_c_from_r(),
        intrinsics: [0.02, 2010.0, 1995.0, 652.0, 471.0, -0.12, 0.05],
    }
}

fn camera_start() -> CameraState {
    CameraState {
        c_from_r: nominal_c_from_r(),
        intrinsics: [0.0, 2000.0, 2000.0, 640.0, 480.0, 0.0, 0.0],
    }
}

#[test]
fn camera_jacobian_matches_central_differences() {
    let truth = camera_truth();
    let problem = CameraFit::new(&truth, &mut Gaussian(5), 0.16);
    let (m, n) = (problem.residual_count(), problem.tangent_dim());
    let mut jacobian = faer::Mat::<f64>::zeros(m, n);
    let mut r = vec![0.0; m];
    problem
        .evaluate(&truth, &mut r, Some(jacobian.as_mut()))
        .unwrap();
    let (mut plus, mut minus) = (vec![0.0; m], vec![0.0; m]);
    for j in 0..n {
        let h = 1e-6;
        let mut delta = vec![0.0; n];
        delta[j] = h;
        problem
            .evaluate(&problem.retract(&truth, &delta), &mut plus, None)
            .unwrap();
        delta[j] = -h;
        problem
            .evaluate(&problem.retract(&truth, &delta), &mut minus, None)
            .unwrap();
        for i in 0..m {
            let numeric = (plus[i] - minus[i]) / (2.0 * h);
            assert!(
                (numeric - jacobian[(i, j)]).abs() < 1e-4 * (1.0 + numeric.abs()),
                "({i}, {j}): {numeric} vs {}",
                jacobian[(i, j)]
            );
        }
    }
}

#[test]
fn camera_shaped_fit_recovers_truth_on_noise_free_data() {
    let truth = camera_truth();
    let problem = CameraFit::new(&truth, &mut Gaussian(5), 0.0);
    let solution = solve(&problem, camera_start(), &Options::default()).unwrap();
    assert!(
        solution.termination.converged(),
        "{:?}",
        solution.termination
    );
    let rotation_error = (solution.params.c_from_r.matrix() - truth.c_from_r.matrix()).norm();
    assert!(rotation_error < 1e-11, "‖ΔR‖ = {rotation_error}");
    for (j, (got, want)) in solution
        .params
        .intrinsics
        .iter()
        .zip(&truth.intrinsics)
        .enumerate()
    {
        assert!(
            (got - want).abs() <= 1e-9 * want.abs(),
            "intrinsic {j}: {got} vs {want}"
        );
    }
    eprintln!(
        "camera noise-free: {} iterations, {} evaluations, {:?}",
        solution.iterations, solution.evaluations, solution.termination
    );
}

/// Convergence and cost at the paper's spot noise (0.16 px per axis). Prints the time per solve
/// (meaningful in a release build: `cargo test --release -p tscal-lm --test lm camera -- --nocapture`).
#[test]
fn camera_shaped_fit_at_spot_noise_converges_in_few_iterations() {
    let truth = camera_truth();
    let problem = CameraFit::new(&truth, &mut Gaussian(8), 0.16);
    let solution = solve(&problem, camera_start(), &Options::default()).unwrap();
    assert!(
        solution.termination.converged(),
        "{:?}",
        solution.termination
    );
    assert!(
        solution.iterations <= 20,
        "{} iterations",
        solution.iterations
    );
    let covariance = solution.covariance.as_ref().unwrap();
    // 416 residuals, 10 parameters: s ≈ 0.16 px to within sampling error (≈ 3.5 %).
    assert!(
        (covariance.s2.sqrt() / 0.16 - 1.0).abs() < 0.12,
        "s = {}",
        covariance.s2.sqrt()
    );
    for (j, name) in solution.param_names.iter().enumerate().skip(3) {
        let error = solution.params.intrinsics[j - 3] - truth.intrinsics[j - 3];
        assert!(
            error.abs() < 4.0 * covariance.std_dev[j],
            "{name}: error {error:.3e}, σ {:.3e}",
            covariance.std_dev[j]
        );
    }
    // Debug builds instantiate faer's and nalgebra's generics unoptimised (≈ 0.4 s per solve):
    // time only optimised builds seriously.
    let repetitions = if cfg!(debug_assertions) { 1 } else { 1000 };
    let started = std::time::Instant::now();
    for _ in 0..repetitions {
        std::hint::black_box(solve(&problem, camera_start(), &Options::default()).unwrap());
    }
    eprintln!(
        "camera at 0.16 px: {} iterations, {} evaluations, {:?}; raw condition {:.2e}, scaled {:.2e}; {:.1} µs per solve",
        solution.iterations,
        solution.evaluations,
        solution.termination,
        covariance.condition.unwrap_or(f64::NAN),
        covariance.scaled_condition.unwrap_or(f64::NAN),
        started.elapsed().as_secs_f64() * 1e6 / f64::from(repetitions)
    );
}

/// `inner`, except that only the starting point can be evaluated: every trial step fails.
struct FailsAfterStart<P> {
    inner: P,
    calls: std::cell::Cell<usize>,
}

impl<P: Problem> Problem for FailsAfterStart<P> {
    type Params = P::Params;
    fn residual_count(&self) -> usize {
        self.inner.residual_count()
    }
    fn tangent_dim(&self) -> usize {
        self.inner.tangent_dim()
    }
    fn param_names(&self) -> Vec<String> {
        self.inner.param_names()
    }
    fn evaluate(
        &self,
        p: &P::Params,
        r: &mut [f64],
        jacobian: Option<MatMut<'_, f64>>,
    ) -> Result<(), EvalError> {
        self.calls.set(self.calls.get() + 1);
        if self.calls.get() > 1 {
            return Err(EvalError::new("the model diverges away from the start"));
        }
        self.inner.evaluate(p, r, jacobian)
    }
    fn retract(&self, p: &P::Params, delta: &[f64]) -> P::Params {
        self.inner.retract(p, delta)
    }
}

#[test]
fn repeated_failed_trials_end_with_the_last_error_and_the_start_kept() {
    let problem = FailsAfterStart {
        inner: LogFit { target: 1e-3 },
        calls: std::cell::Cell::new(0),
    };
    let options = Options::default().with_max_failed_evaluations(4);
    let solution = solve(&problem, 3.0, &options).unwrap();
    assert_eq!(
        solution.termination,
        Termination::EvaluationFailed(EvalError::new("the model diverges away from the start"))
    );
    assert_eq!(solution.evaluations, 5);
    assert!(
        (solution.params - 3.0).abs() < f64::EPSILON,
        "the start is kept"
    );
    assert!(!solution.termination.converged());
}
