//! State estimator and flat mapper: measurements -> state estimate -> flat state (eq. 18).
//!
//! Why a linear Kalman filter: position and velocity are measured directly and, with the
//! horizontal acceleration implied by the measured attitude (eq. 18) as a known input, each
//! axis is a linear-Gaussian system, for which the KF is the optimal linear estimator; an EKF
//! or UKF would linearize nothing here. Attitude gets a light scalar filter (random walk).

use crate::dynamics::Measured;
use crate::flatness::{horizontal_acceleration, state_to_flat, FlatState, State};
use crate::params::NoiseParams;
use nalgebra::{Matrix2, Vector2};
use std::f64::consts::PI;

/// Tuning of the estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorTuning {
    /// Measurement noise the filter assumes.
    pub noise: NoiseParams,
    /// Acceleration noise density (model error: drag, wind, vertical loop), m/s^2.
    pub accel_sd: f64,
    /// Attitude random-walk rate, rad/s^0.5.
    pub att_rate_sd: f64,
}

impl EstimatorTuning {
    /// Tuning for a vehicle with this measurement noise.
    pub fn for_noise(noise: NoiseParams) -> Self {
        Self {
            noise,
            accel_sd: 1.0,
            att_rate_sd: 2.0,
        }
    }
}

#[derive(Debug, Clone)]
struct AxisKf {
    x: Vector2<f64>,
    p: Matrix2<f64>,
}

impl AxisKf {
    fn new(pos: f64, vel: f64, r: &Matrix2<f64>) -> Self {
        Self {
            x: Vector2::new(pos, vel),
            p: *r,
        }
    }

    /// Predict with known acceleration `a` over `dt`, then update with measured (p, v).
    fn step(&mut self, a: f64, dt: f64, z: Vector2<f64>, q_sd: f64, r: &Matrix2<f64>) {
        let f = Matrix2::new(1.0, dt, 0.0, 1.0);
        let g = Vector2::new(0.5 * dt * dt, dt);
        self.x = f * self.x + g * a;
        self.p = f * self.p * f.transpose() + g * g.transpose() * (q_sd * q_sd);
        // H = I: both components are measured.
        let s = self.p + r;
        let k = match s.try_inverse() {
            Some(inv) => self.p * inv,
            None => return,
        };
        self.x += k * (z - self.x);
        self.p = (Matrix2::identity() - k) * self.p;
    }
}

/// The estimator: one KF per axis plus attitude smoothing.
#[derive(Debug, Clone)]
pub struct Estimator {
    tuning: EstimatorTuning,
    axes: Option<[AxisKf; 3]>,
    att: [f64; 3],
    att_var: f64,
    r: Matrix2<f64>,
}

impl Estimator {
    /// A new estimator; it initializes on the first measurement.
    pub fn new(tuning: EstimatorTuning) -> Self {
        let n = tuning.noise;
        let r = Matrix2::new(
            n.pos_m.powi(2).max(1e-12),
            0.0,
            0.0,
            n.vel_mps.powi(2).max(1e-12),
        );
        Self {
            tuning,
            axes: None,
            att: [0.0; 3],
            att_var: 0.0,
            r,
        }
    }

    /// Folds in a measurement taken `dt` after the previous one; returns the state estimate.
    pub fn update(&mut self, m: &Measured, dt: f64) -> State {
        let Some(axes) = self.axes.as_mut() else {
            self.att = m.att;
            self.att_var = self.tuning.noise.att_rad.powi(2);
            self.axes = Some(std::array::from_fn(|i| {
                AxisKf::new(m.pos[i], m.vel[i], &self.r)
            }));
            return self.state();
        };
        // Acceleration implied by the attitude before this update: the known input of the model.
        let [ax, ay] = horizontal_acceleration(self.att[0], self.att[1], self.att[2], 0.0);
        for (i, (kf, a)) in axes.iter_mut().zip([ax, ay, 0.0]).enumerate() {
            let z = Vector2::new(m.pos[i], m.vel[i]);
            kf.step(a, dt, z, self.tuning.accel_sd, &self.r);
        }
        self.update_attitude(&m.att, dt);
        self.state()
    }

    fn update_attitude(&mut self, att: &[f64; 3], dt: f64) {
        let q = self.tuning.att_rate_sd.powi(2) * dt;
        let r = self.tuning.noise.att_rad.powi(2).max(1e-12);
        let p = self.att_var + q;
        let k = p / (p + r);
        for (i, (est, meas)) in self.att.iter_mut().zip(att).enumerate() {
            // Yaw innovation wrapped so that crossing +-pi does not jump.
            let innov = if i == 2 {
                wrap_angle(meas - *est)
            } else {
                meas - *est
            };
            *est += k * innov;
        }
        self.att_var = (1.0 - k) * p;
    }

    /// Current state estimate (zero before the first measurement).
    pub fn state(&self) -> State {
        let Some(axes) = &self.axes else {
            return State::default();
        };
        State {
            pos: std::array::from_fn(|i| axes[i].x[0]),
            vel: std::array::from_fn(|i| axes[i].x[1]),
            phi: self.att[0],
            theta: self.att[1],
            psi: self.att[2],
        }
    }

    /// Current flat state (eq. 18).
    pub fn flat(&self) -> FlatState {
        state_to_flat(&self.state())
    }
}

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w == -PI {
        PI
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::Vehicle;
    use crate::flatness::Input;

    #[test]
    fn converges_on_noisy_data_better_than_raw_measurements() {
        let mut p = crate::dynamics::tests::params();
        p.noise = NoiseParams {
            pos_m: 0.02,
            vel_mps: 0.05,
            att_rad: 0.01,
        };
        let mut v = Vehicle::new(&p, [0.0, 0.0, 1.0], 0.0, 3);
        let mut est = Estimator::new(EstimatorTuning::for_noise(p.noise));
        let (mut err_est, mut err_raw, mut n) = (0.0, 0.0, 0.0);
        for k in 0..3000 {
            let u = Input {
                theta_cmd: 0.1 * (k as f64 * 0.005).sin(),
                phi_cmd: 0.05,
                ..Default::default()
            };
            v.step(&u);
            v.step(&u);
            let m = v.measure();
            let s = est.update(&m, 0.01);
            if k > 200 {
                let t = v.truth().state;
                err_est += (s.pos[0] - t.pos[0]).powi(2);
                err_raw += (m.pos[0] - t.pos[0]).powi(2);
                n += 1.0;
            }
        }
        let (rms_est, rms_raw) = ((err_est / n).sqrt(), (err_raw / n).sqrt());
        assert!(
            rms_est < 0.7 * rms_raw,
            "estimate {rms_est} vs raw {rms_raw}"
        );
    }

    #[test]
    fn wraps_yaw_across_pi() {
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-12);
        let mut est = Estimator::new(EstimatorTuning::for_noise(NoiseParams {
            pos_m: 0.01,
            vel_mps: 0.01,
            att_rad: 0.01,
        }));
        let m = |yaw: f64| Measured {
            att: [0.0, 0.0, yaw],
            ..Default::default()
        };
        est.update(&m(PI - 0.01), 0.01);
        est.update(&m(-PI + 0.01), 0.01);
        assert!(
            est.state().psi.abs() > 3.0,
            "no jump through zero: {}",
            est.state().psi
        );
    }
}
