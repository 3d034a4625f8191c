//! One N-theodolite: its three axes (the 18 intrinsic parameters of [W] §III A) and its kinetic
//! model ([W] §III B, Eqs. 1–4), with the inverse (the angles that aim the beam at a point).

use nalgebra::{Matrix3, Quaternion, Rotation3, SMatrix, Unit, Vector3};

use super::line::{Line, LineError};

/// The two rotary-table angles of a station. A positive angle turns the table right-handedly
/// about its axis's direction; both are zero at the pose in which the CMM measured the sight
/// axis (the calibration pose of [W] §III C).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Angles {
    /// θ, the horizontal rotation: about the vertical axis, rad.
    pub theta_rad: f64,
    /// φ, the pitching rotation: about the horizontal axis, rad.
    pub phi_rad: f64,
}

/// An N-theodolite's intrinsic parameters: three lines in the station's own frame (the CMM's
/// frame, [W]'s WCS), mm. Nothing is assumed about their orthogonality or intersection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Station {
    /// The vertical axis (the first table's rotation axis; carries everything else).
    pub vertical: Line,
    /// The horizontal axis at θ = 0 (the second table's rotation axis; carries the laser).
    pub horizontal: Line,
    /// The sight axis (the laser beam, propagation direction) at θ = φ = 0.
    pub sight: Line,
}

/// The first derivatives of a sight line's point and direction with respect to θ and φ
/// (the point's derivative is that of the point the model carries, `Station::sight.point_mm`
/// moved rigidly with the tables).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SightRates {
    /// ∂point/∂θ, mm/rad.
    pub point_dtheta_mm: Vector3<f64>,
    /// ∂direction/∂θ, 1/rad.
    pub direction_dtheta: Vector3<f64>,
    /// ∂point/∂φ, mm/rad.
    pub point_dphi_mm: Vector3<f64>,
    /// ∂direction/∂φ, 1/rad.
    pub direction_dphi: Vector3<f64>,
}

impl SightRates {
    /// The 6×2 Jacobian of (point, direction) with respect to (θ, φ).
    pub fn to_matrix(&self) -> SMatrix<f64, 6, 2> {
        let mut m = SMatrix::<f64, 6, 2>::zeros();
        m.fixed_view_mut::<3, 1>(0, 0)
            .copy_from(&self.point_dtheta_mm);
        m.fixed_view_mut::<3, 1>(3, 0)
            .copy_from(&self.direction_dtheta);
        m.fixed_view_mut::<3, 1>(0, 1)
            .copy_from(&self.point_dphi_mm);
        m.fixed_view_mut::<3, 1>(3, 1)
            .copy_from(&self.direction_dphi);
        m
    }
}

/// No table angles aim the beam at the requested point.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AimError {
    /// The point is out of the beam's reach: no pitch puts the beam at the point's distance from
    /// the vertical axis at the point's height (e.g. a point on the vertical axis itself, which
    /// an offset beam never reaches), or every such pose has the point behind the laser.
    #[error("no table angles put the beam through the point")]
    Unreachable,
}

/// The number of intrinsic parameters of a station ([W] §III A).
pub const INTRINSIC_COUNT: usize = 18;

impl Station {
    /// The sight line at `angles`, as a product of exponentials: rotate the calibration-pose beam
    /// about the horizontal axis by φ, then everything about the vertical axis by θ, each about
    /// its line ([W] Eqs. 1–4, rotation-matrix form). Valid for any angles.
    pub fn sight_line(&self, angles: Angles) -> Line {
        self.sight
            .rotated_about(&self.horizontal, angles.phi_rad)
            .rotated_about(&self.vertical, angles.theta_rad)
    }

    /// The sight line at `angles` exactly as [W] writes it: first the horizontal rotation
    /// `R_hori` about the vertical line carries the horizontal axis (Eqs. 1–2) and the beam, then
    /// the quaternion `q = cos(φ/2) + h sin(φ/2)` about the *moved* horizontal axis turns the beam
    /// (Eqs. 3–4). It equals [`Station::sight_line`] because
    /// `Rot(R h, φ) R = R Rot(h, φ)`; it is kept to test the model against the paper.
    pub fn sight_line_quaternion(&self, angles: Angles) -> Line {
        let v = &self.vertical;
        let r_hori = Rotation3::from_axis_angle(&v.direction, angles.theta_rad);
        let about_vertical = |x: Vector3<f64>| v.point_mm + r_hori * (x - v.point_mm);
        let h_dynamic = r_hori * self.horizontal.direction.into_inner();
        let c_dynamic = about_vertical(self.horizontal.point_mm);
        let (s, c) = (0.5 * angles.phi_rad).sin_cos();
        let q = Quaternion::from_parts(c, h_dynamic * s);
        let turn = |x: Vector3<f64>| (q * Quaternion::from_imag(x) * q.conjugate()).imag();
        let v_dynamic = turn(r_hori * self.sight.direction.into_inner());
        let p_dynamic = turn(about_vertical(self.sight.point_mm) - c_dynamic) + c_dynamic;
        Line::new(p_dynamic, Unit::new_normalize(v_dynamic))
    }

    /// The sight line at `angles` with its derivatives with respect to θ and φ (exact: a
    /// rotation's rate about a line is the cross product with the line's direction).
    pub fn sight_line_with_rates(&self, angles: Angles) -> (Line, SightRates) {
        let line = self.sight_line(angles);
        let horizontal = self
            .horizontal
            .rotated_about(&self.vertical, angles.theta_rad);
        let v = self.vertical.direction.into_inner();
        let h = horizontal.direction.into_inner();
        let d = line.direction.into_inner();
        let rates = SightRates {
            point_dtheta_mm: v.cross(&(line.point_mm - self.vertical.point_mm)),
            direction_dtheta: v.cross(&d),
            point_dphi_mm: h.cross(&(line.point_mm - horizontal.point_mm)),
            direction_dphi: h.cross(&d),
        };
        (line, rates)
    }

    /// The derivative of the sight line at `angles` (point, direction; station frame) with
    /// respect to the 18 intrinsics in the order of [`Station::to_params`], exact. A direction
    /// read from a file is renormalised ([`Station::from_params`]), so its derivative is taken
    /// along the unit sphere (`I − a aᵀ`). With `p' = c_h + R_h (p_s − c_h)`, `d' = R_h d_s`,
    /// `p = c_v + R_v (p' − c_v)`, `d = R_v d'` ([W] Eqs. 1–4): `∂p/∂c_v = I − R_v`,
    /// `∂p/∂c_h = R_v (I − R_h)`, `∂p/∂p_s = R_v R_h`, `∂d/∂d_s = R_v R_h (I − d_s d_sᵀ)`, and
    /// the axis directions through [`rotation_axis_derivative`].
    pub fn sight_line_intrinsics_jacobian(
        &self,
        angles: Angles,
    ) -> SMatrix<f64, 6, INTRINSIC_COUNT> {
        let (v, h) = (&self.vertical, &self.horizontal);
        let r_h = Rotation3::from_axis_angle(&h.direction, angles.phi_rad).into_inner();
        let r_v = Rotation3::from_axis_angle(&v.direction, angles.theta_rad).into_inner();
        let p_s = self.sight.point_mm;
        let d_s = self.sight.direction.into_inner();
        let p_mid = h.point_mm + r_h * (p_s - h.point_mm);
        let d_mid = r_h * d_s;
        let eye = Matrix3::identity();
        let mut out = SMatrix::<f64, 6, INTRINSIC_COUNT>::zeros();
        let mut put = |row: usize, column: usize, block: Matrix3<f64>| {
            out.fixed_view_mut::<3, 3>(row, column).copy_from(&block);
        };
        put(0, 0, eye - r_v);
        put(
            0,
            3,
            rotation_axis_derivative(v, angles.theta_rad, &(p_mid - v.point_mm)),
        );
        put(3, 3, rotation_axis_derivative(v, angles.theta_rad, &d_mid));
        put(0, 6, r_v * (eye - r_h));
        put(
            0,
            9,
            r_v * rotation_axis_derivative(h, angles.phi_rad, &(p_s - h.point_mm)),
        );
        put(
            3,
            9,
            r_v * rotation_axis_derivative(h, angles.phi_rad, &d_s),
        );
        put(0, 12, r_v * r_h);
        put(3, 15, r_v * r_h * (eye - d_s * d_s.transpose()));
        out
    }

    /// The angles that put the beam through `target_mm` (station frame) with the target ahead of
    /// the laser; of several such poses, the one with the smallest |φ|, then the smallest |θ|.
    ///
    /// Rotation about the vertical axis keeps a point's height along the axis and its distance
    /// from it, so φ is a root of a scalar function (the beam's distance from the axis at the
    /// target's height, minus the target's) found by scanning and bisection — or, where the
    /// beam's sweep is tangent to the target's cylinder and the function touches zero without
    /// changing sign within a scan step, at its extremum — and θ then follows in closed form. Valid for any station; a beam perpendicular to the vertical axis at the
    /// root (height constant along it) is handled by the sign-free form below.
    pub fn aim(&self, target_mm: &Vector3<f64>) -> Result<Angles, AimError> {
        const SCAN_STEPS: usize = 1440;
        let centre = self.vertical.point_mm;
        let v = self.vertical.direction.into_inner();
        let perp = |x: Vector3<f64>| x - v * v.dot(&x);
        let target_rel = target_mm - centre;
        let target_perp = perp(target_rel);
        let target_height = v.dot(&target_rel);
        // G(φ) = |a p⊥ + b d⊥|² − a² ρ², the distance condition multiplied by a² = (v·d)² so
        // that it has no poles where the beam is perpendicular to the axis.
        let g = |phi: f64| {
            let line = self.sight.rotated_about(&self.horizontal, phi);
            let p = line.point_mm - centre;
            let d = line.direction.into_inner();
            let a = v.dot(&d);
            let b = target_height - v.dot(&p);
            (perp(p) * a + perp(d) * b).norm_squared() - a * a * target_perp.norm_squared()
        };
        let mut best: Option<Angles> = None;
        let mut consider = |phi: f64| {
            if let Some(angles) = self.theta_for(phi, target_mm) {
                let better = best.is_none_or(|b| {
                    (angles.phi_rad.abs(), angles.theta_rad.abs())
                        < (b.phi_rad.abs(), b.theta_rad.abs())
                });
                if better {
                    best = Some(angles);
                }
            }
        };
        let step = std::f64::consts::TAU / SCAN_STEPS as f64;
        let at = |k: usize| -std::f64::consts::PI + step * k as f64;
        let (mut g_before, mut g_lo) = (f64::NAN, g(at(0)));
        for k in 1..=SCAN_STEPS {
            let (lo, hi) = (at(k - 1), at(k));
            let g_hi = g(hi);
            if g_lo.signum() != g_hi.signum() || g_hi == 0.0 {
                consider(bisect(&g, lo, hi, g_lo));
            } else if k >= 2 && (g_lo - g_before) * (g_hi - g_lo) < 0.0 {
                // G turned back between at(k − 2) and hi without changing sign: near a tangency
                // of the beam's sweep to the target's cylinder two roots can lie within a scan
                // step of each other (or coincide). Find G's extremum: beyond zero, it splits
                // the interval into two bracketed roots; at zero (rounding), it is the root.
                let sign = g_lo.signum();
                let (before, turn) = (at(k - 2), golden_min(&|phi| sign * g(phi), at(k - 2), hi));
                let g_turn = g(turn);
                if sign * g_turn > 0.0 {
                    consider(turn);
                } else {
                    consider(bisect(&g, before, turn, g_before));
                    consider(bisect(&g, turn, hi, g_turn));
                }
            }
            (g_before, g_lo) = (g_lo, g_hi);
        }
        best.ok_or(AimError::Unreachable)
    }

    /// For a pitch `phi_rad` at which the beam reaches the target's cylinder, the θ that turns it
    /// onto the target, if the target is then on the beam and ahead of the laser.
    fn theta_for(&self, phi_rad: f64, target_mm: &Vector3<f64>) -> Option<Angles> {
        let centre = self.vertical.point_mm;
        let v = self.vertical.direction.into_inner();
        let line = self.sight.rotated_about(&self.horizontal, phi_rad);
        let d = line.direction.into_inner();
        let a = v.dot(&d);
        if a.abs() < 1e-12 {
            return None;
        }
        let s = (v.dot(&(target_mm - centre)) - v.dot(&(line.point_mm - centre))) / a;
        let q = line.point_mm + d * s - centre;
        let q_perp = q - v * v.dot(&q);
        let t = target_mm - centre;
        let t_perp = t - v * v.dot(&t);
        let theta = v.dot(&q_perp.cross(&t_perp)).atan2(q_perp.dot(&t_perp));
        let angles = Angles {
            theta_rad: theta,
            phi_rad,
        };
        let aimed = self.sight_line(angles);
        let reach_mm = (target_mm - aimed.point_mm).norm().max(1.0);
        let on_beam = aimed.distance_to(target_mm) <= 1e-9 * reach_mm;
        (on_beam && aimed.station_of(target_mm) > 0.0).then_some(angles)
    }

    /// The 18 intrinsic parameters in the order vertical (point, direction), horizontal (point,
    /// direction), sight (point, direction); points in mm.
    pub fn to_params(&self) -> [f64; INTRINSIC_COUNT] {
        let mut out = [0.0; INTRINSIC_COUNT];
        for (k, line) in [self.vertical, self.horizontal, self.sight]
            .iter()
            .enumerate()
        {
            out[6 * k..6 * k + 3].copy_from_slice(line.point_mm.as_slice());
            out[6 * k + 3..6 * k + 6].copy_from_slice(line.direction.as_slice());
        }
        out
    }

    /// A station from 18 parameters in the order of [`Station::to_params`]; each direction must be
    /// a unit vector within [`super::line::UNIT_NORM_TOLERANCE`] and is renormalised.
    pub fn from_params(params: &[f64; INTRINSIC_COUNT]) -> Result<Self, (usize, LineError)> {
        let line = |k: usize| {
            let p = &params[6 * k..6 * k + 6];
            Line::from_rounded(
                Vector3::new(p[0], p[1], p[2]),
                Vector3::new(p[3], p[4], p[5]),
            )
            .map_err(|e| (k, e))
        };
        Ok(Self {
            vertical: line(0)?,
            horizontal: line(1)?,
            sight: line(2)?,
        })
    }
}

/// `∂(R x)/∂a` for `R` the rotation by `angle_rad` about the unit direction `a` of `axis`,
/// along the unit sphere (a change of `a`'s length is renormalised away): from Rodrigues'
/// `R x = x cos t + (a × x) sin t + a (a·x)(1 − cos t)`,
/// `(−[x]× sin t + (1 − cos t)(a xᵀ + (a·x) I)) (I − a aᵀ)`.
fn rotation_axis_derivative(axis: &Line, angle_rad: f64, x: &Vector3<f64>) -> Matrix3<f64> {
    let a = axis.direction.into_inner();
    let (s, c) = angle_rad.sin_cos();
    let raw =
        -x.cross_matrix() * s + (a * x.transpose() + Matrix3::identity() * a.dot(x)) * (1.0 - c);
    raw * (Matrix3::identity() - a * a.transpose())
}

/// Bisection of a sign change of `f` on `[lo, hi]` (`f_lo = f(lo)`) to the resolution of f64.
/// The minimiser of a unimodal `f` on `[lo, hi]` by golden-section search, to rounding.
fn golden_min(f: &impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let ratio = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (hi - ratio * (hi - lo), lo + ratio * (hi - lo));
    let (mut f_a, mut f_b) = (f(a), f(b));
    for _ in 0..200 {
        if !(lo < a && a < b && b < hi) {
            break;
        }
        if f_a < f_b {
            (hi, b, f_b) = (b, a, f_a);
            a = hi - ratio * (hi - lo);
            f_a = f(a);
        } else {
            (lo, a, f_a) = (a, b, f_b);
            b = lo + ratio * (hi - lo);
            f_b = f(b);
        }
    }
    if f_a < f_b { a } else { b }
}

fn bisect(f: &impl Fn(f64) -> f64, mut lo: f64, mut hi: f64, mut f_lo: f64) -> f64 {
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        let f_mid = f(mid);
        if f_mid == 0.0 {
            return mid;
        }
        if f_mid.signum() == f_lo.signum() {
            lo = mid;
            f_lo = f_mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::{FRAC_PI_2, TAU};

    /// An ideal theodolite: vertical axis z through the origin, horizontal axis through the
    /// origin along −y (so positive φ raises a beam that points along x), beam along x.
    fn ideal() -> Station {
        Station {
            vertical: Line::new(Vector3::zeros(), Vector3::z_axis()),
            horizontal: Line::new(Vector3::zeros(), -Vector3::y_axis()),
            sight: Line::new(Vector3::zeros(), Vector3::x_axis()),
        }
    }

    fn unit(x: f64, y: f64, z: f64) -> Unit<Vector3<f64>> {
        Unit::new_normalize(Vector3::new(x, y, z))
    }

    /// A skewed station: axes far from orthogonal and not intersecting, like [W] Table I.
    pub(crate) fn skewed_station() -> impl Strategy<Value = Station> {
        let v3 = |r: f64| (-r..r, -r..r, -r..r).prop_map(|(x, y, z)| Vector3::new(x, y, z));
        (v3(300.0), v3(0.3), v3(300.0), v3(0.3), v3(300.0), v3(0.3)).prop_map(
            |(pv, dv, ph, dh, ps, ds)| Station {
                vertical: Line::new(pv, unit(dv.x, dv.y, 1.0 + dv.z)),
                horizontal: Line::new(ph, unit(1.0 + dh.x, dh.y, dh.z)),
                sight: Line::new(ps, unit(ds.x, 1.0 + ds.y, ds.z)),
            },
        )
    }

    fn same_line(a: &Line, b: &Line, tol: f64) -> bool {
        a.point_mm.relative_eq(&b.point_mm, tol, tol)
            && a.direction.relative_eq(&b.direction, tol, tol)
    }

    proptest! {
        #[test]
        fn zero_angles_are_the_identity(station in skewed_station()) {
            let line = station.sight_line(Angles { theta_rad: 0.0, phi_rad: 0.0 });
            prop_assert!(same_line(&line, &station.sight, 1e-12));
        }

        #[test]
        fn a_full_turn_is_the_identity(
            station in skewed_station(), theta in -3.2..3.2f64, phi in -3.2..3.2f64,
            turns_theta in -2i32..3, turns_phi in -2i32..3,
        ) {
            let a = station.sight_line(Angles { theta_rad: theta, phi_rad: phi });
            let b = station.sight_line(Angles {
                theta_rad: theta + TAU * f64::from(turns_theta),
                phi_rad: phi + TAU * f64::from(turns_phi),
            });
            prop_assert!(same_line(&a, &b, 1e-9));
        }

        #[test]
        fn the_papers_quaternion_form_equals_the_matrix_form(
            station in skewed_station(), theta in -3.2..3.2f64, phi in -3.2..3.2f64,
        ) {
            let angles = Angles { theta_rad: theta, phi_rad: phi };
            let a = station.sight_line(angles);
            let b = station.sight_line_quaternion(angles);
            prop_assert!(same_line(&a, &b, 1e-12), "{a:?} vs {b:?}");
        }

        #[test]
        fn an_ideal_theodolite_gives_the_textbook_hz_v_direction(
            hz in 0.0..TAU, v in 0.05..3.1f64,
        ) {
            // θ = Hz, φ = 90° − V: t_v = [sin V cos Hz, sin V sin Hz, cos V] (DESIGN §2).
            let line = ideal().sight_line(Angles { theta_rad: hz, phi_rad: FRAC_PI_2 - v });
            let textbook = Vector3::new(v.sin() * hz.cos(), v.sin() * hz.sin(), v.cos());
            prop_assert!(line.direction.into_inner().relative_eq(&textbook, 1e-12, 1e-12));
            prop_assert!(line.point_mm.norm() < 1e-12);
        }

        #[test]
        fn rates_match_central_differences(
            station in skewed_station(), theta in -3.0..3.0f64, phi in -3.0..3.0f64,
        ) {
            let h = 1e-6;
            let at = |t: f64, p: f64| station.sight_line(Angles { theta_rad: t, phi_rad: p });
            let (_, rates) = station.sight_line_with_rates(Angles { theta_rad: theta, phi_rad: phi });
            let dt_p = (at(theta + h, phi).point_mm - at(theta - h, phi).point_mm) / (2.0 * h);
            let dp_p = (at(theta, phi + h).point_mm - at(theta, phi - h).point_mm) / (2.0 * h);
            let dt_d = (at(theta + h, phi).direction.into_inner()
                - at(theta - h, phi).direction.into_inner()) / (2.0 * h);
            let dp_d = (at(theta, phi + h).direction.into_inner()
                - at(theta, phi - h).direction.into_inner()) / (2.0 * h);
            prop_assert!(rates.point_dtheta_mm.relative_eq(&dt_p, 1e-5, 1e-7));
            prop_assert!(rates.point_dphi_mm.relative_eq(&dp_p, 1e-5, 1e-7));
            prop_assert!(rates.direction_dtheta.relative_eq(&dt_d, 1e-7, 1e-7));
            prop_assert!(rates.direction_dphi.relative_eq(&dp_d, 1e-7, 1e-7));
        }

        #[test]
        fn aiming_puts_the_beam_through_the_target(
            station in skewed_station(), theta in -3.0..3.0f64, phi in -1.2..1.2f64,
            range in 1000.0..8000.0f64,
        ) {
            let line = station.sight_line(Angles { theta_rad: theta, phi_rad: phi });
            let target = line.point_mm + line.direction.into_inner() * range;
            let angles = station.aim(&target).unwrap();
            let aimed = station.sight_line(angles);
            prop_assert!(aimed.distance_to(&target) < 1e-9, "miss {}", aimed.distance_to(&target));
            prop_assert!(aimed.station_of(&target) > 0.0);
        }

        #[test]
        fn the_intrinsics_jacobian_matches_central_differences(
            station in skewed_station(), theta in -3.0..3.0f64, phi in -3.0..3.0f64,
        ) {
            let angles = Angles { theta_rad: theta, phi_rad: phi };
            let analytic = station.sight_line_intrinsics_jacobian(angles);
            let x = station.to_params();
            for k in 0..INTRINSIC_COUNT {
                let h = if k % 6 < 3 { 1e-4 } else { 1e-7 };
                let at = |sign: f64| {
                    let mut p = x;
                    p[k] += sign * h;
                    let line = Station::from_params(&p).unwrap().sight_line(angles);
                    (line.point_mm, line.direction.into_inner())
                };
                let ((pp, dp), (pm, dm)) = (at(1.0), at(-1.0));
                let num_p = (pp - pm) / (2.0 * h);
                let num_d = (dp - dm) / (2.0 * h);
                let col = analytic.column(k);
                let scale = 1.0 + num_p.norm();
                prop_assert!((col.fixed_rows::<3>(0) - num_p).norm() < 1e-5 * scale, "point, parameter {k}");
                prop_assert!((col.fixed_rows::<3>(3) - num_d).norm() < 1e-6, "direction, parameter {k}");
            }
        }

        #[test]
        fn params_round_trip(station in skewed_station()) {
            let back = Station::from_params(&station.to_params()).unwrap();
            prop_assert!(same_line(&back.vertical, &station.vertical, 1e-15));
            prop_assert!(same_line(&back.horizontal, &station.horizontal, 1e-15));
            prop_assert!(same_line(&back.sight, &station.sight, 1e-15));
        }
    }

    #[test]
    fn a_target_where_the_sweep_is_nearly_tangent_is_reached() {
        // A skewed station (proptest's find) whose two aims at this target lie 0.05° apart, well
        // inside one scan step: the scan sees no sign change, only G's dip below zero.
        let line = |point_mm: [f64; 3], direction: [f64; 3]| {
            Line::new(
                Vector3::from(point_mm),
                Unit::new_normalize(Vector3::from(direction)),
            )
        };
        let station = Station {
            vertical: line(
                [104.0229602802843, 34.77996363047007, -295.92652030696325],
                [0.10625895697358491, 0.24159202866784224, 0.9645425474011202],
            ),
            horizontal: line(
                [-200.00701383243668, -130.39034202074905, -93.79112246420443],
                [0.9424701996201027, 0.08715845687024129, 0.32272794459736825],
            ),
            sight: line(
                [-129.88301333816466, -287.86044016413865, 191.67592588598146],
                [0.10173760463187685, 0.9740891006063084, -0.2019898113365155],
            ),
        };
        let truth = Angles {
            theta_rad: 0.0,
            phi_rad: 1.0477865693465345,
        };
        let sight = station.sight_line(truth);
        let target = sight.point_mm + sight.direction.into_inner() * 1026.9944386797101;
        let aimed = station.sight_line(station.aim(&target).expect("reachable"));
        assert!(aimed.distance_to(&target) < 1e-9);
        assert!(aimed.station_of(&target) > 0.0);
    }

    #[test]
    fn a_point_on_the_vertical_axis_of_an_offset_beam_is_unreachable() {
        let mut station = ideal();
        station.sight.point_mm = Vector3::new(0.0, 100.0, 0.0);
        assert_eq!(
            station.aim(&Vector3::new(0.0, 0.0, 500.0)),
            Err(AimError::Unreachable)
        );
    }
}
