//! The simulated "real" vehicle: what the controller's model (eq. 3) does not know.
//!
//! Differences from the model, all set in the vehicle file: attitude gains k_phi, k_theta and
//! their own time constants (eq. 4), an input delay on every command, a second-order
//! vertical-velocity response with its own delay (eq. 5's intent), linear drag against the
//! air, command saturation, steady wind plus seeded gusts, and seeded measurement noise.
//!
//! A step may switch its command partway ([`Vehicle::step_switching`]): real time applies a
//! command from the instant it arrives, not from the next step boundary. The switch travels
//! through the input delays with its fraction of the step, and the step is integrated piecewise
//! (one RK4 step per constant-input piece), so a switch at a boundary is the plain step.

use crate::flatness::{horizontal_acceleration, Input};
use crate::params::VehicleParams;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::collections::VecDeque;

/// Continuous state of the simulated vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VehicleState {
    /// Position.
    pub pos: [f64; 3],
    /// Velocity.
    pub vel: [f64; 3],
    /// Roll, pitch, yaw.
    pub att: [f64; 3],
    /// Output of the vertical-velocity loop's second-order response (acceleration before drag).
    pub az: f64,
}

/// What the evaluation sees: the truth at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Truth {
    /// State.
    pub state: VehicleState,
    /// Acceleration.
    pub acc: [f64; 3],
    /// Wind.
    pub wind: [f64; 3],
    /// Command acting now (after delay and saturation).
    pub cmd_applied: [f64; 4],
}

/// A noisy measurement.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measured {
    /// Position.
    pub pos: [f64; 3],
    /// Velocity.
    pub vel: [f64; 3],
    /// Roll, pitch, yaw.
    pub att: [f64; 3],
}

/// One step's command to a delay line: `before` until fraction `at` of the step, then `after`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Switch<T: Copy> {
    before: T,
    after: T,
    at: f64,
}

impl<T: Copy + PartialEq> Switch<T> {
    fn constant(v: T) -> Self {
        Self {
            before: v,
            after: v,
            at: 0.0,
        }
    }
    /// Where inside the step the value changes, if it does.
    fn inside(&self) -> Option<f64> {
        (self.before != self.after && self.at > 0.0 && self.at < 1.0).then_some(self.at)
    }
    /// The value over a piece of the step that starts at fraction `from`.
    fn value_from(&self, from: f64) -> T {
        if from < self.at {
            self.before
        } else {
            self.after
        }
    }
}

/// A fixed-length delay line: what goes in comes out `len` pushes later.
#[derive(Debug, Clone)]
struct DelayLine<T: Copy> {
    buf: VecDeque<T>,
}

impl<T: Copy> DelayLine<T> {
    fn new(len: usize, init: T) -> Self {
        Self {
            buf: std::iter::repeat_n(init, len).collect(),
        }
    }
    fn push_pop(&mut self, v: T) -> T {
        self.buf.push_back(v);
        self.buf.pop_front().unwrap_or(v)
    }
}

/// Gauss-Markov gusts per axis on top of the steady wind.
#[derive(Debug, Clone)]
struct Wind {
    steady: [f64; 3],
    gust: [f64; 3],
    decay: f64,
    drive: f64,
    rng: ChaCha8Rng,
}

impl Wind {
    fn new(p: &VehicleParams, dt: f64, seed: u64) -> Self {
        let w = &p.wind;
        let decay = if w.gust_tau_s > 0.0 {
            (-dt / w.gust_tau_s).exp()
        } else {
            0.0
        };
        Self {
            steady: w.steady_mps,
            gust: [0.0; 3],
            decay,
            drive: w.gust_std_mps * (1.0 - decay * decay).sqrt(),
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x57_49_4e_44),
        }
    }
    fn step(&mut self) -> [f64; 3] {
        if self.drive > 0.0 {
            for g in &mut self.gust {
                let n: f64 = StandardNormal.sample(&mut self.rng);
                *g = self.decay * *g + self.drive * n;
            }
        }
        std::array::from_fn(|i| self.steady[i] + self.gust[i])
    }
}

/// The simulated vehicle, integrated with fixed-step RK4.
#[derive(Debug, Clone)]
pub struct Vehicle {
    p: VehicleParams,
    dt: f64,
    state: VehicleState,
    att_delay: DelayLine<Switch<[f64; 3]>>,
    vz_delay: DelayLine<Switch<f64>>,
    applied: [f64; 4],
    wind_now: [f64; 3],
    wind: Wind,
    noise: ChaCha8Rng,
    steps: u64,
}

impl Vehicle {
    /// A vehicle hovering at `pos` with yaw `yaw`. `seed` drives noise and gusts.
    pub fn new(p: &VehicleParams, pos: [f64; 3], yaw: f64, seed: u64) -> Self {
        let dt = 1.0 / p.physics_hz;
        let steps = |d: f64| (d * p.physics_hz).round() as usize;
        let mut wind = Wind::new(p, dt, seed);
        let wind_now = wind.step();
        Self {
            p: p.clone(),
            dt,
            state: VehicleState {
                pos,
                att: [0.0, 0.0, yaw],
                ..Default::default()
            },
            att_delay: DelayLine::new(steps(p.att_delay_s), Switch::constant([0.0; 3])),
            vz_delay: DelayLine::new(steps(p.vz_delay_s), Switch::constant(0.0)),
            applied: [0.0; 4],
            wind_now,
            wind,
            noise: ChaCha8Rng::seed_from_u64(seed),
            steps: 0,
        }
    }

    /// Physics step, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Physics steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Saturates a command to the vehicle's limits (what the AR.Drone firmware does).
    pub fn saturate(&self, u: &Input) -> [f64; 4] {
        let l = &self.p.limits;
        [
            u.zd_cmd.clamp(-l.max_vz_mps, l.max_vz_mps),
            u.phi_cmd.clamp(-l.max_tilt_rad, l.max_tilt_rad),
            u.theta_cmd.clamp(-l.max_tilt_rad, l.max_tilt_rad),
            u.psid_cmd
                .clamp(-l.max_yaw_rate_radps, l.max_yaw_rate_radps),
        ]
    }

    /// Advances one physics step under command `u` (non-finite commands are treated as hover).
    pub fn step(&mut self, u: &Input) {
        self.step_switching(u, u, 0.0);
    }

    /// Advances one physics step whose command changes from `before` to `after` at fraction
    /// `at` of the step (clamped to [0, 1]; NaN is 0). Non-finite commands are hover.
    pub fn step_switching(&mut self, before: &Input, after: &Input, at: f64) {
        let [b, a] = [before, after].map(|u| self.saturate(&finite_or_hover(u)));
        let at = if at.is_nan() { 0.0 } else { at.clamp(0.0, 1.0) };
        let att = self.att_delay.push_pop(Switch {
            before: [b[1], b[2], b[3]],
            after: [a[1], a[2], a[3]],
            at,
        });
        let vz = self.vz_delay.push_pop(Switch {
            before: b[0],
            after: a[0],
            at,
        });
        self.wind_now = self.wind.step();
        // Piece ends in order, without allocating on this hot path (repeated ends are skipped).
        let mut cuts = [att.inside(), vz.inside(), None].map(|c| c.unwrap_or(1.0));
        cuts.sort_by(f64::total_cmp);
        let mut from = 0.0;
        for to in cuts {
            if to > from {
                let [phi_c, theta_c, psid_c] = att.value_from(from);
                self.applied = [vz.value_from(from), phi_c, theta_c, psid_c];
                self.state = self.rk4(self.state, (to - from) * self.dt);
                from = to;
            }
        }
        self.steps += 1;
    }

    /// One RK4 step of length `h` under the applied command.
    fn rk4(&self, x: VehicleState, h: f64) -> VehicleState {
        let f = |x: &VehicleState| self.derivative(x);
        let k1 = f(&x);
        let k2 = f(&axpy(&x, &k1, h / 2.0));
        let k3 = f(&axpy(&x, &k2, h / 2.0));
        let k4 = f(&axpy(&x, &k3, h));
        let mut next = x;
        for (k, w) in [(&k1, 1.0), (&k2, 2.0), (&k3, 2.0), (&k4, 1.0)] {
            next = axpy(&next, k, h * w / 6.0);
        }
        next
    }

    fn derivative(&self, x: &VehicleState) -> VehicleState {
        let p = &self.p;
        let [zd_c, phi_c, theta_c, psid_c] = self.applied;
        let air = std::array::from_fn::<f64, 3, _>(|i| x.vel[i] - self.wind_now[i]);
        let [ax, ay] = horizontal_acceleration(x.att[0], x.att[1], x.att[2], x.az);
        let wn = p.vz_wn_radps;
        VehicleState {
            pos: x.vel,
            vel: [
                ax - p.drag_per_s[0] * air[0],
                ay - p.drag_per_s[1] * air[1],
                x.az - p.drag_per_s[2] * air[2],
            ],
            att: [
                (p.k_phi * phi_c - x.att[0]) / p.tau_phi,
                (p.k_theta * theta_c - x.att[1]) / p.tau_theta,
                psid_c,
            ],
            az: wn * wn * (zd_c - x.vel[2]) - 2.0 * p.vz_zeta * wn * x.az,
        }
    }

    /// The truth now.
    pub fn truth(&self) -> Truth {
        let d = self.derivative(&self.state);
        Truth {
            state: self.state,
            acc: d.vel,
            wind: self.wind_now,
            cmd_applied: self.applied,
        }
    }

    /// A noisy measurement of the current state.
    pub fn measure(&mut self) -> Measured {
        let n = self.p.noise;
        let mut noisy = |v: [f64; 3], sd: f64| {
            v.map(|x| {
                let e: f64 = StandardNormal.sample(&mut self.noise);
                x + sd * e
            })
        };
        let s = self.state;
        Measured {
            pos: noisy(s.pos, n.pos_m),
            vel: noisy(s.vel, n.vel_mps),
            att: noisy(s.att, n.att_rad),
        }
    }
}

fn finite_or_hover(u: &Input) -> Input {
    if u.as_array().iter().all(|v| v.is_finite()) {
        *u
    } else {
        Input::default()
    }
}

fn axpy(x: &VehicleState, d: &VehicleState, h: f64) -> VehicleState {
    let add3 = |a: [f64; 3], b: [f64; 3]| std::array::from_fn(|i| a[i] + h * b[i]);
    VehicleState {
        pos: add3(x.pos, d.pos),
        vel: add3(x.vel, d.vel),
        att: add3(x.att, d.att),
        az: x.az + h * d.az,
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::params::{Limits, NoiseParams, WindParams};

    pub(crate) fn params() -> VehicleParams {
        VehicleParams {
            physics_hz: 200.0,
            measurement_hz: 100.0,
            tau_phi: 0.3,
            tau_theta: 0.3,
            k_phi: 1.1,
            k_theta: 0.9,
            att_delay_s: 0.05,
            vz_wn_radps: 4.0,
            vz_zeta: 0.7,
            vz_delay_s: 0.1,
            drag_per_s: [0.25, 0.25, 0.1],
            limits: Limits {
                max_tilt_rad: 0.35,
                max_vz_mps: 1.0,
                max_yaw_rate_radps: 1.75,
            },
            noise: NoiseParams {
                pos_m: 0.0,
                vel_mps: 0.0,
                att_rad: 0.0,
            },
            wind: WindParams::default(),
        }
    }

    #[test]
    fn hover_stays_put() {
        let mut v = Vehicle::new(&params(), [1.0, 2.0, 1.5], 0.3, 1);
        for _ in 0..2000 {
            v.step(&Input::default());
        }
        assert_eq!(v.truth().state.pos, [1.0, 2.0, 1.5]);
    }

    #[test]
    fn pitch_step_settles_at_gain_times_command_after_delay() {
        let mut v = Vehicle::new(&params(), [0.0; 3], 0.0, 1);
        let u = Input {
            theta_cmd: 0.1,
            ..Default::default()
        };
        for _ in 0..10 {
            v.step(&u); // 0.05 s: still inside the delay
        }
        assert_eq!(v.truth().state.att[1], 0.0);
        for _ in 0..1000 {
            v.step(&u);
        }
        assert!((v.truth().state.att[1] - 0.09).abs() < 1e-6);
        assert!(
            v.truth().state.vel[0] > 0.0,
            "positive pitch accelerates along +x"
        );
    }

    #[test]
    fn commands_saturate_and_nan_means_hover() {
        let mut v = Vehicle::new(&params(), [0.0; 3], 0.0, 1);
        let big = Input {
            zd_cmd: 9.0,
            phi_cmd: -2.0,
            theta_cmd: 2.0,
            psid_cmd: 9.0,
        };
        assert_eq!(v.saturate(&big), [1.0, -0.35, 0.35, 1.75]);
        v.step(&Input {
            phi_cmd: f64::NAN,
            ..Default::default()
        });
        assert!(v.truth().state.att.iter().all(|a| a.is_finite()));
    }

    #[test]
    fn vertical_response_is_second_order_with_delay() {
        let mut v = Vehicle::new(&params(), [0.0; 3], 0.0, 1);
        let u = Input {
            zd_cmd: 0.5,
            ..Default::default()
        };
        for _ in 0..20 {
            v.step(&u);
        }
        assert_eq!(v.truth().state.vel[2], 0.0, "0.1 s delay");
        v.step(&u);
        v.step(&u);
        let early = v.truth().state.vel[2];
        assert!(
            early > 0.0 && early < 1e-3,
            "second order starts with zero slope: {early}"
        );
        for _ in 0..2000 {
            v.step(&u);
        }
        // Steady state: wn^2 (c - v) = drag_z * v * (2 zeta wn)... solve numerically: below command.
        let vz = v.truth().state.vel[2];
        assert!(vz > 0.4 && vz < 0.5, "{vz}");
    }

    fn climb_and_pitch() -> Input {
        Input {
            zd_cmd: 0.8,
            theta_cmd: 0.2,
            ..Default::default()
        }
    }

    /// Flies 60 steps of hover and climb-and-pitch; step 5 switches at fraction `at`.
    fn switched_at(p: &VehicleParams, at: f64) -> VehicleState {
        let mut v = Vehicle::new(p, [0.0; 3], 0.0, 1);
        let (hover, go) = (Input::default(), climb_and_pitch());
        for k in 0..60 {
            match k {
                0..5 => v.step(&hover),
                5 => v.step_switching(&hover, &go, at),
                _ => v.step(&go),
            }
        }
        v.truth().state
    }

    fn distance(a: &VehicleState, b: &VehicleState) -> f64 {
        let (pa, pb) = (
            [a.pos, a.vel, a.att].concat(),
            [b.pos, b.vel, b.att].concat(),
        );
        let d2: f64 = pa.iter().zip(&pb).map(|(x, y)| (x - y).powi(2)).sum();
        (d2 + (a.az - b.az).powi(2)).sqrt()
    }

    #[test]
    fn a_switch_at_a_step_boundary_is_the_plain_step() {
        let p = params();
        let plain = |first_go: usize| {
            let mut v = Vehicle::new(&p, [0.0; 3], 0.0, 1);
            for k in 0..60 {
                v.step(&if k < first_go {
                    Input::default()
                } else {
                    climb_and_pitch()
                });
            }
            v.truth().state
        };
        assert_eq!(switched_at(&p, 0.0), plain(5));
        assert_eq!(switched_at(&p, 1.0), plain(6));
        assert_eq!(switched_at(&p, f64::NAN), plain(5));
    }

    #[test]
    fn a_switch_inside_a_step_acts_from_its_instant_through_the_delays() {
        // Reference: the same vehicle at twice the rate, switching at the half step.
        let p = params();
        let mut fine = p.clone();
        fine.physics_hz = 2.0 * p.physics_hz;
        let mut v = Vehicle::new(&fine, [0.0; 3], 0.0, 1);
        for k in 0..120 {
            v.step(&if k < 11 {
                Input::default()
            } else {
                climb_and_pitch()
            });
        }
        let reference = v.truth().state;
        let half = switched_at(&p, 0.5);
        let (early, late) = (switched_at(&p, 0.0), switched_at(&p, 1.0));
        let err = distance(&half, &reference);
        assert!(
            reference.vel[2] > 0.0 && reference.att[1] > 0.0,
            "{reference:?}"
        );
        // What is left is RK4's error of the coarser steps, far below half a step's timing.
        assert!(err < 1e-6, "half-step switch vs twice the rate: {err}");
        for other in [early, late] {
            let off = distance(&other, &reference);
            assert!(off > 1e-4 && off > 100.0 * err, "{off} vs {err}");
        }
    }

    #[test]
    fn same_seed_same_noise() {
        let mut p = params();
        p.noise = NoiseParams {
            pos_m: 0.01,
            vel_mps: 0.02,
            att_rad: 0.005,
        };
        p.wind = WindParams {
            steady_mps: [1.0, 0.0, 0.0],
            gust_std_mps: 0.5,
            gust_tau_s: 2.0,
        };
        let run = |seed| {
            let mut v = Vehicle::new(&p, [0.0; 3], 0.0, seed);
            (0..100)
                .map(|_| {
                    v.step(&Input::default());
                    v.measure().pos[0]
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
    }
}
