//! Fixed-step integrators.

use crate::error::SimError;
use crate::model::robot::Robot;

/// One classical Runge–Kutta 4 step of ẋ = f(t, x).
pub fn rk4_step<F>(mut f: F, t: f64, x: &[f64], dt: f64) -> Result<Vec<f64>, SimError>
where
    F: FnMut(f64, &[f64]) -> Result<Vec<f64>, SimError>,
{
    let axpy =
        |a: f64, k: &[f64]| -> Vec<f64> { x.iter().zip(k).map(|(xi, ki)| xi + a * ki).collect() };
    let k1 = f(t, x)?;
    let k2 = f(t + 0.5 * dt, &axpy(0.5 * dt, &k1))?;
    let k3 = f(t + 0.5 * dt, &axpy(0.5 * dt, &k2))?;
    let k4 = f(t + dt, &axpy(dt, &k3))?;
    Ok((0..x.len())
        .map(|i| x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
        .collect())
}

impl Robot {
    /// State derivative of the rigid arm, state x = (q, q̇), under joint torques τ.
    pub fn state_derivative(&self, x: &[f64], tau: &[f64]) -> Result<Vec<f64>, SimError> {
        let n = self.dof();
        if x.len() != 2 * n {
            return Err(SimError::Dimension {
                what: "state (q, qd)",
                got: x.len(),
                expected: 2 * n,
            });
        }
        let (q, qd) = x.split_at(n);
        let qdd = self.forward_dynamics(q, qd, tau)?;
        let mut dx = qd.to_vec();
        dx.extend(qdd);
        Ok(dx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rk4_is_fourth_order_on_exponential() {
        // ẋ = x: the one-step error of RK4 is exp(h) − (1 + h + h²/2 + h³/6 + h⁴/24).
        let f = |_t: f64, x: &[f64]| Ok(x.to_vec());
        let h = 0.1;
        let x = rk4_step(f, 0.0, &[1.0], h).unwrap_or_else(|e| panic!("{e}"));
        let taylor = 1.0 + h + h * h / 2.0 + h.powi(3) / 6.0 + h.powi(4) / 24.0;
        assert!((x[0] - taylor).abs() < 1e-15);
    }
}
