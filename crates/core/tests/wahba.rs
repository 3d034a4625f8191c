//! Properties of the Wahba solvers ([G] Eqs. 7–9, Markley 1988 / 2002) and the SVD they use.

// Bit-exact comparisons are what some of these tests assert.
#![allow(clippy::float_cmp)]

use nalgebra::{Matrix3, Vector3};
use proptest::prelude::*;
use tscal_core::so3;
use tscal_core::wahba::{VectorObservation, WahbaError, solve_svd, solve_two, solve_two_with_path};

fn rotation() -> impl Strategy<Value = Matrix3<f64>> {
    (
        -1.0..1.0f64,
        -1.0..1.0f64,
        -1.0..1.0f64,
        0.0..std::f64::consts::PI,
    )
        .prop_filter_map("axis too short", |(x, y, z, angle)| {
            Vector3::new(x, y, z)
                .try_normalize(1e-3)
                .map(|axis| so3::exp(&(axis * angle)))
        })
}

fn direction() -> impl Strategy<Value = Vector3<f64>> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64).prop_filter_map("too short", |(x, y, z)| {
        Vector3::new(x, y, z).try_normalize(1e-2)
    })
}

/// Two body directions at least ~3° apart.
fn two_directions() -> impl Strategy<Value = (Vector3<f64>, Vector3<f64>)> {
    (direction(), direction()).prop_filter("nearly parallel", |(a, b)| a.cross(b).norm() > 0.05)
}

/// The condition of the Wahba problem for the SVD path: s1 / (s2 + d·s3) of B. The SVD's
/// rotation error grows as ≈ ε·κ² (measured below); the sensor's beam and vertical are 60–120°
/// apart with weights within 1:20, so κ < 50 there.
fn condition(observations: &[VectorObservation]) -> f64 {
    let b = observations.iter().fold(Matrix3::zeros(), |b, o| {
        b + o.weight * o.in_ref.normalize() * o.in_body.normalize().transpose()
    });
    let svd = b.svd(true, true);
    let d = (svd.u.unwrap().determinant() * svd.v_t.unwrap().determinant()).signum();
    let mut s: Vec<f64> = svd.singular_values.iter().copied().collect();
    s.sort_by(|a, b| b.total_cmp(a));
    s[0] / (s[1] + d * s[2])
}

/// The largest condition at which the SVD path is promised to 1e-12 rad.
const WELL_CONDITIONED: f64 = 20.0;

fn obs(in_ref: Vector3<f64>, in_body: Vector3<f64>, weight: f64) -> VectorObservation {
    VectorObservation {
        in_ref,
        in_body,
        weight,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    #[test]
    fn both_recover_a_rotation_from_noise_free_pairs(
        truth in rotation(), (r1, r2) in two_directions(), w1 in 0.01..100.0f64, w2 in 0.01..100.0f64,
    ) {
        let o1 = obs(truth * r1, r1, w1);
        let o2 = obs(truth * r2, r2, w2);
        let two = solve_two(&o1, &o2).unwrap();
        prop_assert!(so3::angle_between(&two.ref_from_body, &truth) < 1e-12);
        let svd = solve_svd(&[o1, o2]).unwrap();
        prop_assert!(two.loss < 1e-20);
        if condition(&[o1, o2]) <= WELL_CONDITIONED {
            prop_assert!(so3::angle_between(&svd.ref_from_body, &truth) < 1e-12);
            prop_assert!(svd.loss < 1e-20);
        }
        for solution in [svd, two] {
            prop_assert!((solution.ref_from_body.determinant() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn closed_form_agrees_with_svd_on_noisy_weighted_pairs(
        truth in rotation(), (r1, r2) in two_directions(), (n1, n2) in (direction(), direction()),
        noise in 0.0..0.3f64, w1 in 0.01..100.0f64, w2 in 0.01..100.0f64,
    ) {
        let o1 = obs(truth * r1 + n1 * noise, r1, w1);
        let o2 = obs(truth * r2 + n2 * noise, r2, w2);
        prop_assume!((truth * r1 + n1 * noise).cross(&(truth * r2 + n2 * noise)).norm() > 1e-3);
        prop_assume!(condition(&[o1, o2]) <= WELL_CONDITIONED);
        let svd = solve_svd(&[o1, o2]).unwrap();
        let two = solve_two(&o1, &o2).unwrap();
        prop_assert!(so3::angle_between(&svd.ref_from_body, &two.ref_from_body) < 1e-12,
            "disagree by {}", so3::angle_between(&svd.ref_from_body, &two.ref_from_body));
        prop_assert!((svd.loss - two.loss).abs() <= 1e-12 * (1.0 + svd.loss));
        prop_assert!((two.ref_from_body.determinant() - 1.0).abs() < 1e-12);
        prop_assert!((svd.ref_from_body.determinant() - 1.0).abs() < 1e-12);
    }

    /// The closed form's loss is the optimum's analytic value (a1 + a2 − λmax without
    /// cancellation); it must equal the loss evaluated directly at the rotation it returns, for
    /// small and for large misfits (|θb − θr| past 90° takes the other branch of 1 − cos Δ).
    #[test]
    fn closed_form_loss_is_the_loss_at_its_rotation(
        truth in rotation(), (r1, r2) in two_directions(), (n1, n2) in (direction(), direction()),
        noise in prop_oneof![0.0..1e-4f64, 0.0..2.0f64], w1 in 0.01..100.0f64, w2 in 0.01..100.0f64,
        (l1, l2, l3, l4) in (0.01..100.0f64, 0.01..100.0f64, 0.01..100.0f64, 0.01..100.0f64),
    ) {
        let (b1, b2) = (truth * r1 + n1 * noise, truth * r2 + n2 * noise);
        prop_assume!(b1.cross(&b2).norm() > 1e-2 * b1.norm() * b2.norm());
        let o1 = obs(b1 * l1, r1 * l2, w1);
        let o2 = obs(b2 * l3, r2 * l4, w2);
        let two = solve_two(&o1, &o2).unwrap();
        let direct: f64 = [o1, o2].iter()
            .map(|o| 0.5 * o.weight * (o.in_ref.normalize() - two.ref_from_body * o.in_body.normalize()).norm_squared())
            .sum();
        // Each residual vector e carries a rounding error of a few ε, so ½ Σ a|e|² carries
        // ≈ Σ a|e|·ε ≤ ε √(2 loss Σ a): a bound absolute in √loss, not relative to the loss.
        let tolerance = 16.0 * f64::EPSILON * (2.0 * direct * (w1 + w2)).sqrt() + 1e-12 * direct;
        prop_assert!((two.loss - direct).abs() <= tolerance,
            "closed form {:e}, direct {:e}", two.loss, direct);
    }

    #[test]
    fn svd_invariants_hold_on_wahba_matrices(
        truth in rotation(), dirs in proptest::collection::vec(direction(), 2..6),
        noise in proptest::collection::vec(direction(), 6), weights in proptest::collection::vec(0.01..10.0f64, 6),
    ) {
        let mut b = Matrix3::zeros();
        for (i, r) in dirs.iter().enumerate() {
            b += weights[i] * (truth * r + 0.1 * noise[i]) * r.transpose();
        }
        let svd = b.svd(true, true);
        let (u, v_t) = (svd.u.unwrap(), svd.v_t.unwrap());
        let s = svd.singular_values;
        // Σ sᵢ² = ‖B‖²_F, U S Vᵀ = B, U and V orthogonal.
        prop_assert!((s.norm_squared() - b.norm_squared()).abs() <= 1e-13 * b.norm_squared());
        let recompose = (u * Matrix3::from_diagonal(&s) * v_t - b).norm() / b.norm();
        // nalgebra's 3 × 3 SVD recomposes to ~1e-15 typically, but to 7.3e-12 on the near
        // rank-one B of the recorded regression seed (one weight 650× the others).
        prop_assert!(recompose <= 1e-11, "recompose error {recompose:e}");
        prop_assert!((u.transpose() * u - Matrix3::identity()).norm() < 1e-13);
        prop_assert!((v_t * v_t.transpose() - Matrix3::identity()).norm() < 1e-13);
    }

    #[test]
    fn svd_is_optimal_against_perturbations(
        truth in rotation(), dirs in proptest::collection::vec(direction(), 3..6),
        noise in proptest::collection::vec(direction(), 6), kick in direction(),
    ) {
        let observations: Vec<_> = dirs.iter().enumerate()
            .map(|(i, r)| obs(truth * r + 0.2 * noise[i], *r, 1.0 + i as f64)).collect();
        let best = solve_svd(&observations).unwrap();
        let perturbed = so3::exp(&(kick * 1e-4)) * best.ref_from_body;
        let loss = |a: &Matrix3<f64>| observations.iter()
            .map(|o| 0.5 * o.weight * (o.in_ref.normalize() - a * o.in_body.normalize()).norm_squared()).sum::<f64>();
        prop_assert!(loss(&perturbed) >= best.loss - 1e-15);
    }
}

/// Documents how the SVD path degrades with the problem's condition while the closed form stays
/// exact on noise-free data: the reason the sensor runs the closed form.
#[test]
fn svd_error_grows_with_condition_closed_form_does_not() {
    let r1 = Vector3::new(1.0, 0.0, 0.0);
    let truth = so3::exp(&Vector3::new(0.2, -0.4, 0.3));
    for (angle, w2, kappa_max, svd_bound) in [
        (1.2f64, 1.0, 10.0, 1e-14),
        (0.5, 0.1, 200.0, 1e-11),
        (0.14, 1e-4, 1e6, 1e-4),
    ] {
        let r2 = Vector3::new(angle.cos(), angle.sin(), 0.0);
        let (o1, o2) = (obs(truth * r1, r1, 1.0), obs(truth * r2, r2, w2));
        let kappa = condition(&[o1, o2]);
        assert!(kappa < kappa_max, "κ {kappa}");
        let svd_err = so3::angle_between(&solve_svd(&[o1, o2]).unwrap().ref_from_body, &truth);
        let two_err = so3::angle_between(&solve_two(&o1, &o2).unwrap().ref_from_body, &truth);
        assert!(svd_err < svd_bound, "κ {kappa}: svd error {svd_err}");
        assert!(two_err < 1e-14, "κ {kappa}: closed-form error {two_err}");
    }
}

/// Cases near a 180° rotation about an axis perpendicular to r3, where c = 1 + b3·r3 → 0.
#[test]
fn closed_form_is_exact_near_its_singularity() {
    let r1 = Vector3::new(1.0, 0.0, 0.0);
    let r2 = Vector3::new(0.0, 1.0, 0.0);
    // r3 = z; a 180° rotation about x (⊥ z), then tiny tilts away from it.
    for tilt in [0.0, 1e-12, 1e-9, 1e-6, 1e-3] {
        let truth = so3::exp(&Vector3::new(std::f64::consts::PI - tilt, tilt, 0.0));
        let o1 = obs(truth * r1, r1, 2.0);
        let o2 = obs(truth * r2, r2, 0.5);
        let (two, path) = solve_two_with_path(&o1, &o2).unwrap();
        assert!(
            path.rereferenced_about.is_some(),
            "tilt {tilt}: expected re-referencing"
        );
        assert!(
            so3::angle_between(&two.ref_from_body, &truth) < 1e-12,
            "tilt {tilt}"
        );
        let svd = solve_svd(&[o1, o2]).unwrap();
        assert!(so3::angle_between(&two.ref_from_body, &svd.ref_from_body) < 1e-12);
    }
}

/// Both sign branches of Markley's formula (α ≥ 0 and α < 0) are taken and both are right.
#[test]
fn both_sign_branches_are_exercised_and_agree_with_svd() {
    let mut seen = [0usize; 2];
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    for _ in 0..20_000 {
        let truth = so3::exp(&(Vector3::new(next(), next(), next()) * 3.0));
        let r1 = Vector3::new(next(), next(), next());
        let r2 = Vector3::new(next(), next(), next());
        let (n1, n2) = (
            Vector3::new(next(), next(), next()),
            Vector3::new(next(), next(), next()),
        );
        let b1 = truth * r1 + 0.8 * n1 * r1.norm();
        let b2 = truth * r2 + 0.8 * n2 * r2.norm();
        if r1.cross(&r2).norm() < 1e-2 * r1.norm() * r2.norm()
            || b1.cross(&b2).norm() < 1e-2 * b1.norm() * b2.norm()
        {
            continue;
        }
        let (o1, o2) = (
            obs(b1, r1, 1.0 + next().abs()),
            obs(b2, r2, 1.0 + next().abs()),
        );
        if condition(&[o1, o2]) > WELL_CONDITIONED {
            continue;
        }
        let (two, path) = solve_two_with_path(&o1, &o2).unwrap();
        let svd = solve_svd(&[o1, o2]).unwrap();
        assert!(
            so3::angle_between(&two.ref_from_body, &svd.ref_from_body) < 1e-12,
            "branch α≥0 = {}: {}",
            path.alpha_non_negative,
            so3::angle_between(&two.ref_from_body, &svd.ref_from_body)
        );
        seen[usize::from(path.alpha_non_negative)] += 1;
    }
    assert!(seen[0] > 100 && seen[1] > 100, "branch counts {seen:?}");
}

#[test]
fn degenerate_input_is_an_error() {
    let x = Vector3::new(1.0, 0.0, 0.0);
    let y = Vector3::new(0.0, 1.0, 0.0);
    let o = |a, b| obs(a, b, 1.0);
    assert_eq!(
        solve_svd(&[o(x, x)]),
        Err(WahbaError::TooFewObservations { count: 1 })
    );
    assert_eq!(
        solve_two(&o(x, x), &o(-x, -x)),
        Err(WahbaError::ParallelObservations)
    );
    assert_eq!(
        solve_svd(&[o(x, x), o(x * 2.0, x)]),
        Err(WahbaError::ParallelObservations)
    );
    assert_eq!(
        solve_two(&o(x, x), &o(Vector3::zeros(), y)),
        Err(WahbaError::DegenerateVector { index: 1 })
    );
    assert_eq!(
        solve_svd(&[o(x, x), o(y, Vector3::new(f64::NAN, 0.0, 0.0))]),
        Err(WahbaError::DegenerateVector { index: 1 })
    );
    assert_eq!(
        solve_two(&obs(x, x, 0.0), &o(y, y)),
        Err(WahbaError::InvalidWeight { index: 0 })
    );
    assert_eq!(
        solve_svd(&[o(x, x), obs(y, y, f64::INFINITY)]),
        Err(WahbaError::InvalidWeight { index: 1 })
    );
}

#[test]
fn vector_length_is_not_a_weight() {
    let truth = so3::exp(&Vector3::new(0.3, -0.2, 0.1));
    let r1 = Vector3::new(1.0, 0.1, 0.0);
    let r2 = Vector3::new(0.0, 0.3, 1.0);
    let b1 = truth * r1 + Vector3::new(0.0, 0.01, 0.0);
    let b2 = truth * r2;
    let unit = solve_two(&obs(b1, r1, 1.0), &obs(b2, r2, 3.0)).unwrap();
    let scaled = solve_two(
        &obs(b1 * 7.0, r1 * 0.1, 1.0),
        &obs(b2 * 0.01, r2 * 30.0, 3.0),
    )
    .unwrap();
    assert!(so3::angle_between(&unit.ref_from_body, &scaled.ref_from_body) < 1e-14);
    // Lengths far outside the range the closed form uses as given (they are normalised first):
    // the same attitude and loss, no overflow or underflow.
    let extreme = solve_two(
        &obs(b1 * 1e100, r1 * 1e-100, 1.0),
        &obs(b2 * 1e-120, r2 * 1e140, 3.0),
    )
    .unwrap();
    assert!(so3::angle_between(&unit.ref_from_body, &extreme.ref_from_body) < 1e-14);
    assert!((unit.loss - extreme.loss).abs() <= 1e-12 * unit.loss);
    assert!((unit.loss - scaled.loss).abs() <= 1e-12 * unit.loss);
}
