//! Circles fitted to planar points: Kåsa's algebraic fit where the points
//! go round, Taubin's on a partial arc.

/// The circle through planar points `(u, v)`: centre `(u, v)` and radius
/// (the points' units), or `None` for fewer than 3 points or points that
/// are not finite (points on a line give no circle or one that does not
/// fit them; [`crate::geometry::sections::section`] reports the fit's rms for its callers to judge).
/// The simple algebraic (Kåsa) fit where
/// the points go round at least 270° of it ([`arc_sectors`] ≥ 12 of 16),
/// [`circle_taubin`] where they cover a partial arc (a single-view scan's
/// half ring: Kåsa's circle shrinks towards the points there, and the
/// centre with it), unless Taubin's centre lies more than Kåsa's radius
/// from Kåsa's (a piece that is no arc: where two parts meet; without
/// this test clean key frames lost precision on a few poses). What
/// [`crate::geometry::sections::section`] fits.
pub fn circle_fit(pts: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    let kasa = circle_kasa(pts)?;
    if arc_sectors(pts, kasa) >= 12 {
        return Some(kasa);
    }
    match circle_taubin(pts) {
        Some(t) if (t.0 - kasa.0).hypot(t.1 - kasa.1) <= kasa.2 => Some(t),
        _ => Some(kasa),
    }
}

/// Kåsa's algebraic circle fit: least squares of `u² + v² + a u + b v + c`.
fn circle_kasa(pts: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut r = nalgebra::Vector3::<f64>::zeros();
    for &(u, v) in pts {
        let row = nalgebra::Vector3::new(u, v, 1.0);
        m += row * row.transpose();
        r -= row * (u * u + v * v);
    }
    let sol = m.cholesky()?.solve(&r);
    let (cu, cv) = (-0.5 * sol[0], -0.5 * sol[1]);
    let r2 = cu * cu + cv * cv - sol[2];
    (r2.is_finite() && r2 > 0.0).then(|| (cu, cv, r2.sqrt()))
}

/// How many of 16 equal sectors round the centre of `circle` hold a point.
pub fn arc_sectors(pts: &[(f64, f64)], (cu, cv, _): (f64, f64, f64)) -> usize {
    let mut sectors = [false; 16];
    for &(u, v) in pts {
        let a = (v - cv).atan2(u - cu) + std::f64::consts::PI;
        sectors[((a / std::f64::consts::TAU * 16.0) as usize).min(15)] = true;
    }
    sectors.iter().filter(|&&b| b).count()
}

/// The circle through planar points `(u, v)` by Taubin's algebraic fit
/// (G. Taubin 1991, in N. Chernov's Newton form): centre `(u, v)` and
/// radius, or `None` for fewer than 3 points or a degenerate set. Unlike
/// the simple algebraic (Kåsa) fit, it is nearly unbiased on a partial
/// arc with noise, as a single-view scan gives half a ring: Kåsa's circle
/// shrinks towards the points there.
pub fn circle_taubin(pts: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let (mu, mv) = pts
        .iter()
        .fold((0.0, 0.0), |(a, b), &(u, v)| (a + u / n, b + v / n));
    let (mut mxx, mut myy, mut mxy, mut mxz, mut myz, mut mzz) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for &(u, v) in pts {
        let (x, y) = (u - mu, v - mv);
        let z = x * x + y * y;
        mxx += x * x;
        myy += y * y;
        mxy += x * y;
        mxz += x * z;
        myz += y * z;
        mzz += z * z;
    }
    let (mxx, myy, mxy, mxz, myz, mzz) = (mxx / n, myy / n, mxy / n, mxz / n, myz / n, mzz / n);
    let mz = mxx + myy;
    let cov_xy = mxx * myy - mxy * mxy;
    let var_z = mzz - mz * mz;
    let a3 = 4.0 * mz;
    let a2 = -3.0 * mz * mz - mzz;
    let a1 = var_z * mz + 4.0 * cov_xy * mz - mxz * mxz - myz * myz;
    let a0 = mxz * (mxz * myy - myz * mxy) + myz * (myz * mxx - mxz * mxy) - var_z * cov_xy;
    // Newton's method on the characteristic polynomial, from 0 (where
    // the polynomial is Kåsa's); it stops where a step no longer lowers
    // |P|. A root below 0, or no stop within the steps, is no Taubin
    // circle: `None` (and `circle_fit` keeps Kåsa's).
    const NEWTON_STEPS: usize = 99;
    let (mut x, mut y) = (0.0f64, a0);
    let mut stopped = false;
    for _ in 0..NEWTON_STEPS {
        let dy = a1 + x * (2.0 * a2 + 3.0 * a3 * x);
        let xn = x - y / dy;
        if xn == x || !xn.is_finite() {
            stopped = true;
            break;
        }
        let yn = a0 + xn * (a1 + xn * (a2 + xn * a3));
        if yn.abs() >= y.abs() {
            stopped = true;
            break;
        }
        x = xn;
        y = yn;
    }
    if !stopped || x < 0.0 {
        return None;
    }
    let det = x * x - x * mz + cov_xy;
    let cx = (mxz * (myy - x) - myz * mxy) / det / 2.0;
    let cy = (myz * (mxx - x) - mxz * mxy) / det / 2.0;
    let r2 = cx * cx + cy * cy + mz;
    (cx.is_finite() && cy.is_finite() && r2.is_finite() && r2 > 0.0)
        .then(|| (cx + mu, cy + mv, r2.sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A half ring of radius 1 with noise a fifth of the radius, as a
    /// single-view scan cuts a limb: Taubin's fit keeps the radius and
    /// the centre, Kåsa's shrinks the circle towards the points.
    #[test]
    fn a_noisy_half_ring_keeps_its_centre() {
        let pts: Vec<(f64, f64)> = (0..200)
            .map(|i| {
                let a = std::f64::consts::PI * (i as f64 + 0.5) / 200.0;
                let noise = 0.2 * ((i as f64 * 0.618_034).fract() - 0.5) * 2.0;
                (
                    2.0 + (1.0 + noise) * a.cos(),
                    -1.0 + (1.0 + noise) * a.sin(),
                )
            })
            .collect();
        let kasa = circle_kasa(&pts).unwrap();
        let (cu, cv, r) = circle_fit(&pts).unwrap();
        assert!(arc_sectors(&pts, kasa) < 12, "{}", arc_sectors(&pts, kasa));
        let off = (cu - 2.0).hypot(cv + 1.0);
        let kasa_off = (kasa.0 - 2.0).hypot(kasa.1 + 1.0);
        assert!(off < 0.03 && (r - 1.0).abs() < 0.03, "{cu} {cv} {r}");
        assert!(kasa_off > 2.0 * off, "Kåsa {kasa:?}");
        // A whole ring: Kåsa's fit, the same circle.
        let ring: Vec<(f64, f64)> = (0..64)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / 64.0;
                (a.cos(), a.sin())
            })
            .collect();
        let (cu, cv, r) = circle_fit(&ring).unwrap();
        assert!(cu.abs() < 1e-9 && cv.abs() < 1e-9 && (r - 1.0).abs() < 1e-9);
        // No circle through two points or a NaN.
        assert!(circle_fit(&ring[..2]).is_none());
        let mut bad = pts.clone();
        bad[7].0 = f64::NAN;
        assert!(circle_fit(&bad).is_none());
    }
}
