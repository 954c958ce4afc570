//! System identification (paper Section 5.1): step commands on the simulated vehicle, then a
//! least-squares fit of the controller model's first-order time constants.

use crate::dynamics::Vehicle;
use crate::flatness::Input;
use crate::params::{ModelParams, VehicleParams};

/// One fitted channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelFit {
    /// Fitted time constant, s.
    pub tau: f64,
    /// RMS residual of the fit, in the channel's unit.
    pub rms_residual: f64,
    /// Steady-state gain actually observed (the model assumes 1).
    pub observed_gain: f64,
}

/// The result of `identify`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Identification {
    /// Vertical velocity.
    pub z: ChannelFit,
    /// Roll.
    pub phi: ChannelFit,
    /// Pitch.
    pub theta: ChannelFit,
}

impl Identification {
    /// The model the controllers use.
    pub fn model(&self) -> ModelParams {
        ModelParams {
            tau_z: self.z.tau,
            tau_phi: self.phi.tau,
            tau_theta: self.theta.tau,
        }
    }
}

/// Settings of the step experiments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdentSettings {
    /// Step duration, s.
    pub duration_s: f64,
    /// Vertical-velocity step, m/s.
    pub vz_step: f64,
    /// Attitude step, rad.
    pub att_step: f64,
    /// Noise seed.
    pub seed: u64,
}

impl Default for IdentSettings {
    fn default() -> Self {
        Self {
            duration_s: 6.0,
            vz_step: 0.5,
            att_step: 0.1,
            seed: 1,
        }
    }
}

/// Channel of a step experiment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Channel {
    Vz,
    Roll,
    Pitch,
}

/// Applies the three steps to the vehicle (noisy measurements) and fits each channel.
pub fn identify(p: &VehicleParams, s: &IdentSettings) -> Identification {
    let fit = |ch, step| {
        let (t, y) = step_response(p, s, ch, step);
        fit_first_order(&t, &y, step)
    };
    Identification {
        z: fit(Channel::Vz, s.vz_step),
        phi: fit(Channel::Roll, s.att_step),
        theta: fit(Channel::Pitch, s.att_step),
    }
}

/// Measured response (at the measurement rate) to a step applied at t = 0.
fn step_response(
    p: &VehicleParams,
    s: &IdentSettings,
    ch: Channel,
    step: f64,
) -> (Vec<f64>, Vec<f64>) {
    let mut v = Vehicle::new(p, [0.0, 0.0, 1.5], 0.0, s.seed);
    let u = match ch {
        Channel::Vz => Input {
            zd_cmd: step,
            ..Default::default()
        },
        Channel::Roll => Input {
            phi_cmd: step,
            ..Default::default()
        },
        Channel::Pitch => Input {
            theta_cmd: step,
            ..Default::default()
        },
    };
    let per_meas = (p.physics_hz / p.measurement_hz).round() as usize;
    let n = (s.duration_s * p.measurement_hz).round() as usize;
    let (mut t, mut y) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for k in 1..=n {
        for _ in 0..per_meas {
            v.step(&u);
        }
        let m = v.measure();
        t.push(k as f64 / p.measurement_hz);
        y.push(match ch {
            Channel::Vz => m.vel[2],
            Channel::Roll => m.att[0],
            Channel::Pitch => m.att[1],
        });
    }
    (t, y)
}

/// Fits y = step (1 - exp(-t / tau)) by golden-section search on tau (the model's gain is 1).
pub fn fit_first_order(t: &[f64], y: &[f64], step: f64) -> ChannelFit {
    let sse = |tau: f64| -> f64 {
        t.iter()
            .zip(y)
            .map(|(&t, &y)| (y - step * (1.0 - (-t / tau).exp())).powi(2))
            .sum()
    };
    let (mut a, mut b) = (0.01f64, 10.0f64);
    let phi = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..100 {
        let (c, d) = (b - phi * (b - a), a + phi * (b - a));
        if sse(c) < sse(d) {
            b = d
        } else {
            a = c
        }
    }
    let tau = 0.5 * (a + b);
    let tail = y.len() / 5;
    let observed_gain = y[y.len() - tail.max(1)..].iter().sum::<f64>() / tail.max(1) as f64 / step;
    ChannelFit {
        tau,
        rms_residual: (sse(tau) / t.len().max(1) as f64).sqrt(),
        observed_gain,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_pure_first_order_time_constant() {
        let t: Vec<f64> = (1..=600).map(|k| k as f64 * 0.01).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|t| 0.2 * (1.0 - (-t / 0.7f64).exp()))
            .collect();
        let f = fit_first_order(&t, &y, 0.2);
        assert!((f.tau - 0.7).abs() < 1e-4, "{f:?}");
        assert!(f.rms_residual < 1e-6 && (f.observed_gain - 1.0).abs() < 0.01);
    }

    #[test]
    fn delay_and_lag_show_up_as_longer_time_constants() {
        let p = crate::dynamics::tests::params();
        let id = identify(&p, &IdentSettings::default());
        // The fit has gain 1: k_theta < 1 plus the 0.05 s delay stretch the pitch time constant;
        // k_phi > 1 makes roll rise faster than the unit-gain model, shortening it.
        assert!(
            id.theta.tau > p.tau_theta && id.theta.tau < p.tau_theta + 0.4,
            "{:?}",
            id.theta
        );
        assert!(
            id.phi.tau < id.theta.tau && id.phi.tau > 0.1,
            "{:?}",
            id.phi
        );
        assert!(
            (id.phi.observed_gain - p.k_phi).abs() < 0.02,
            "{:?}",
            id.phi
        );
        assert!(
            (id.theta.observed_gain - p.k_theta).abs() < 0.02,
            "{:?}",
            id.theta
        );
        assert!(id.z.tau > 0.3 && id.z.tau < 1.5, "{:?}", id.z);
    }
}
