//! Damped least squares (Levenberg–Marquardt) with a central-difference Jacobian, for the
//! calibrations that fit a few dozen parameters to a few hundred residuals (the arm's sag, the
//! working volume's camera and depth).

use nalgebra::{DMatrix, DVector};

/// The step of the central differences, in the parameters' own units (rad, mm, or a scale).
const STEP: f64 = 1e-7;

/// Minimises ‖residuals(p)‖² from `start` for at most `iterations` accepted steps; returns the
/// parameters. A step that does not lower the cost (or gives a non-finite one) is retried with
/// more damping; it stops when no step helps.
pub fn minimise(
    residuals: impl Fn(&DVector<f64>) -> DVector<f64>,
    start: DVector<f64>,
    iterations: usize,
) -> DVector<f64> {
    let np = start.len();
    let mut p = start;
    let mut r = residuals(&p);
    let mut cost = r.norm_squared();
    if !cost.is_finite() {
        return p;
    }
    let mut lambda = 1e-3;
    for _ in 0..iterations {
        let mut j = DMatrix::zeros(r.len(), np);
        for i in 0..np {
            let (mut a, mut b) = (p.clone(), p.clone());
            a[i] += STEP;
            b[i] -= STEP;
            let d = (residuals(&a) - residuals(&b)) / (2.0 * STEP);
            j.set_column(i, &d);
        }
        let jt = j.transpose();
        let jtj = &jt * &j;
        let g = &jt * &r;
        let mut improved = false;
        for _ in 0..8 {
            let mut a = jtj.clone();
            for i in 0..np {
                a[(i, i)] += lambda * (1.0 + jtj[(i, i)]);
            }
            let Some(step) = a.lu().solve(&(-&g)) else {
                lambda *= 10.0;
                continue;
            };
            let next = &p + &step;
            let rn = residuals(&next);
            let cn = rn.norm_squared();
            if cn.is_finite() && cn < cost {
                p = next;
                r = rn;
                lambda = (lambda / 3.0).max(1e-9);
                improved = cost - cn > 1e-12 * cost.max(1.0);
                cost = cn;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn it_fits_a_curve_it_cannot_solve_in_closed_form() {
        // y = a·exp(b·x) + c through exact samples; start far off.
        let truth = [2.0, -0.7, 0.5];
        let xs: Vec<f64> = (0..20).map(|i| i as f64 * 0.25).collect();
        let ys: Vec<f64> = xs
            .iter()
            .map(|x| truth[0] * (truth[1] * x).exp() + truth[2])
            .collect();
        let p = minimise(
            |p| {
                DVector::from_iterator(
                    xs.len(),
                    xs.iter()
                        .zip(&ys)
                        .map(|(x, y)| p[0] * (p[1] * x).exp() + p[2] - y),
                )
            },
            DVector::from_vec(vec![1.0, -0.1, 0.0]),
            100,
        );
        for (got, want) in p.iter().zip(truth) {
            assert!((got - want).abs() < 1e-6, "{p:?}");
        }
    }

    #[test]
    fn a_non_finite_start_is_returned_unchanged() {
        let p = minimise(
            |p| DVector::from_vec(vec![p[0].ln()]),
            DVector::from_vec(vec![-1.0]),
            10,
        );
        assert_eq!(p[0], -1.0);
    }
}
