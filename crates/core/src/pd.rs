//! PD baseline with feedback linearization (paper Section 5.1).
//!
//! x and y are second-order systems: a desired acceleration from the reference acceleration
//! plus PD feedback on position and velocity, turned into roll and pitch by inverting eq. 3 at
//! the *measured* yaw (feedback linearization). z and yaw are first-order: the commanded
//! vertical velocity and yaw rate are the reference rates plus P feedback.

use crate::config::PdGains;
use crate::estimator::wrap_angle;
use crate::flatness::{attitude_of, FlatState, Input};
use crate::trajectory::RefSample;

/// The PD controller (stateless).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pd {
    gains: PdGains,
}

impl Pd {
    /// A PD controller with these gains.
    pub fn new(gains: PdGains) -> Self {
        Self { gains }
    }

    /// Command for flat state `z` tracking reference point `r`. Non-finite inputs give hover.
    pub fn step(&self, z: &FlatState, r: &RefSample) -> Input {
        let g = &self.gains;
        let ax = r.acc[0] + g.kp_xy * (r.pos[0] - z.x) + g.kd_xy * (r.vel[0] - z.xd);
        let ay = r.acc[1] + g.kp_xy * (r.pos[1] - z.y) + g.kd_xy * (r.vel[1] - z.yd);
        let (phi, theta) = attitude_of(ax, ay, z.psi, 0.0);
        let u = Input {
            zd_cmd: r.vel[2] + g.kp_z * (r.pos[2] - z.z),
            phi_cmd: phi,
            theta_cmd: theta,
            psid_cmd: r.yaw_rate + g.kp_yaw * wrap_angle(r.yaw - z.psi),
        };
        if u.as_array().iter().all(|v| v.is_finite()) {
            u
        } else {
            Input::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flatness::horizontal_acceleration;

    #[test]
    fn on_reference_it_feeds_the_reference_acceleration_forward() {
        let pd = Pd::new(PdGains::default());
        let r = RefSample {
            pos: [1.0, 2.0, 1.5],
            vel: [0.5, 0.0, 0.1],
            acc: [0.8, -0.3, 0.0],
            yaw: 0.4,
            ..Default::default()
        };
        let z = FlatState {
            x: 1.0,
            xd: 0.5,
            y: 2.0,
            z: 1.5,
            psi: 0.4,
            ..Default::default()
        };
        let u = pd.step(&z, &r);
        let a = horizontal_acceleration(u.phi_cmd, u.theta_cmd, 0.4, 0.0);
        assert!((a[0] - 0.8).abs() < 1e-12 && (a[1] + 0.3).abs() < 1e-12);
        assert!((u.zd_cmd - 0.1).abs() < 1e-12 && u.psid_cmd.abs() < 1e-12);
    }

    #[test]
    fn gains_act_on_errors() {
        let pd = Pd::new(PdGains::default());
        let z = FlatState {
            z: 1.0,
            ..Default::default()
        };
        let r = RefSample {
            pos: [0.0, 0.0, 1.1],
            ..Default::default()
        };
        assert!(
            (pd.step(&z, &r).zd_cmd - 1.0).abs() < 1e-12,
            "kp_z = 10 on 0.1 m"
        );
        let z = FlatState {
            xd: -0.1,
            ..Default::default()
        };
        let u = pd.step(&z, &RefSample::default());
        assert!(
            (u.theta_cmd - (0.8f64 / 9.81).atan()).abs() < 1e-12,
            "kd = 8 on 0.1 m/s"
        );
        let nan = FlatState {
            x: f64::NAN,
            ..Default::default()
        };
        assert_eq!(pd.step(&nan, &RefSample::default()), Input::default());
    }
}
