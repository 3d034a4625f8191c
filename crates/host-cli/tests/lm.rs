//! Tests of the Levenberg–Marquardt solver (`tscal::lm`) on problems with known answers.

use faer::MatMut;
use tscal::lm::{EvalError, Options, Problem, Solution, Termination, solve};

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
    let options = Options {
        ftol: 1e-15,
        xtol: 1e-15,
        gtol: 1e-15,
        ..Options::default()
    };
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

#[test]
fn rosenbrock_stops_at_the_iteration_cap_when_told() {
    let options = Options {
        max_iterations: 2,
        ..Options::default()
    };
    let solution = solve(&Rosenbrock, [-1.2, 1.0], &options).unwrap();
    assert_eq!(solution.termination, Termination::IterationLimit);
    assert_eq!(solution.iterations, 2);
    assert!(solution.cost < solution.initial_cost);
}
