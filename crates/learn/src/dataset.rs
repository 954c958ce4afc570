//! Training tuples extracted from bags of FMPC flights.
//!
//! For each control tick `t` of a bag: the flat state reached at the tick stamp `t` and at
//! the next tick stamp `t + dt` (the input pair), and the reference FMPC was given at tick
//! `t` — points 1..=N of the `/reference/shaped` window of tick `t`, the positions at
//! `t + dt .. t + N dt` (the label). That reference is what produced the move from `z_t` to
//! `z_{t+1}`, so the network learns the inverse map (reached pair -> reference to feed).

use crate::features::{input_vector, label_vector, FlatXY, INPUT_DIM, N_AHEAD, OUTPUT_DIM};
use crate::LearnError;
use flatflow_bag::Bag;
use flatflow_msgs::{topics, ReferenceWindow};
use std::collections::BTreeMap;
use std::io::{BufRead, Write};
use std::path::Path;

/// Where the reached flat state comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StateSource {
    /// `/plant/true_state` (position, velocity and true acceleration): the state the vehicle
    /// actually reached, free of estimator noise and lag. Default: at inference the inputs are
    /// noise-free reference states, and noisy training inputs would bias the regression.
    #[default]
    True,
    /// `/estimator/flat_state`: what the controller saw (eq. 18 accelerations, noisy).
    Estimator,
}

/// One training tuple.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Network input (see [`crate::features`]).
    pub input: [f32; INPUT_DIM],
    /// Label.
    pub label: [f32; OUTPUT_DIM],
}

/// A set of tuples.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Dataset {
    /// The tuples, in bag and tick order.
    pub samples: Vec<Sample>,
}

/// What one bag contributed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Extraction {
    /// Tuples extracted.
    pub tuples: usize,
    /// Ticks skipped: no state at `t` or `t + dt`, or a window shorter than N + 1.
    pub skipped: usize,
}

impl Dataset {
    /// Appends the tuples of one bag.
    pub fn extend_from_bag(
        &mut self,
        bag: &Bag,
        source: StateSource,
    ) -> Result<Extraction, LearnError> {
        let states = states_by_stamp(bag, source)?;
        let windows = bag.decode(&topics::REFERENCE_SHAPED)?;
        let mut ex = Extraction::default();
        for w in &windows {
            match tuple(w, &states) {
                Some(s) => {
                    self.samples.push(s);
                    ex.tuples += 1;
                }
                None => ex.skipped += 1,
            }
        }
        Ok(ex)
    }

    /// The largest distance between a reference point and the state it produced, m: the
    /// label's `sigma_{t+1}` against the input's `z_{t+1}` (x, y). It bounds how far a network
    /// trained on these tuples has seen a reference moved from the flown path.
    pub fn max_reference_gap_m(&self) -> f64 {
        self.samples
            .iter()
            .map(|s| {
                let dx = f64::from(s.label[0] - s.input[6]);
                let dy = f64::from(s.label[1] - s.input[9]);
                dx.hypot(dy)
            })
            .fold(0.0, f64::max)
    }

    /// Number of tuples.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Writes CSV: a header `in0..in11,out0..out5`, one tuple per line.
    pub fn write_csv(&self, path: &Path) -> Result<(), LearnError> {
        let file = std::fs::File::create(path).map_err(LearnError::io(path))?;
        let mut w = std::io::BufWriter::new(file);
        let header: Vec<String> = (0..INPUT_DIM)
            .map(|i| format!("in{i}"))
            .chain((0..OUTPUT_DIM).map(|i| format!("out{i}")))
            .collect();
        let mut text = header.join(",");
        text.push('\n');
        for s in &self.samples {
            let row: Vec<String> = s.input.iter().chain(&s.label).map(f32::to_string).collect();
            text.push_str(&row.join(","));
            text.push('\n');
        }
        w.write_all(text.as_bytes()).map_err(LearnError::io(path))?;
        w.flush().map_err(LearnError::io(path))
    }

    /// Reads what [`Dataset::write_csv`] wrote (floats round-trip exactly).
    pub fn read_csv(path: &Path) -> Result<Self, LearnError> {
        let file = std::fs::File::open(path).map_err(LearnError::io(path))?;
        let mut samples = Vec::new();
        for (i, line) in std::io::BufReader::new(file).lines().enumerate().skip(1) {
            let line = line.map_err(LearnError::io(path))?;
            if line.trim().is_empty() {
                continue;
            }
            samples.push(parse_row(&line).map_err(|reason| LearnError::Parse {
                path: path.to_owned(),
                line: i + 1,
                reason,
            })?);
        }
        Ok(Self { samples })
    }
}

fn parse_row(line: &str) -> Result<Sample, String> {
    let vals: Vec<f32> = line
        .split(',')
        .map(|v| v.trim().parse::<f32>().map_err(|e| format!("{v:?}: {e}")))
        .collect::<Result<_, _>>()?;
    if vals.len() != INPUT_DIM + OUTPUT_DIM || vals.iter().any(|v| !v.is_finite()) {
        return Err(format!(
            "expected {} finite values, found {}",
            INPUT_DIM + OUTPUT_DIM,
            vals.len()
        ));
    }
    let mut s = Sample {
        input: [0.0; INPUT_DIM],
        label: [0.0; OUTPUT_DIM],
    };
    s.input.copy_from_slice(&vals[..INPUT_DIM]);
    s.label.copy_from_slice(&vals[INPUT_DIM..]);
    Ok(s)
}

/// The reached flat state (x, y parts) by stamp.
fn states_by_stamp(bag: &Bag, source: StateSource) -> Result<BTreeMap<u64, FlatXY>, LearnError> {
    Ok(match source {
        StateSource::True => bag
            .decode(&topics::TRUE_STATE)?
            .iter()
            .map(|s| {
                (
                    s.header.stamp_ns,
                    FlatXY::from_xyz(s.pos_m, s.vel_mps, s.acc_mps2),
                )
            })
            .collect(),
        StateSource::Estimator => bag
            .decode(&topics::FLAT_STATE)?
            .iter()
            .map(|s| {
                (
                    s.header.stamp_ns,
                    FlatXY::from_xyz(s.pos_m, s.vel_mps, s.acc_mps2),
                )
            })
            .collect(),
    })
}

/// The tuple of the tick of window `w`, if its states and enough points exist.
fn tuple(w: &ReferenceWindow, states: &BTreeMap<u64, FlatXY>) -> Option<Sample> {
    let pts = w.valid();
    if pts.len() < N_AHEAD + 1 || w.dt_s.is_nan() || w.dt_s <= 0.0 {
        return None;
    }
    let t = w.header.stamp_ns;
    let next = t + (w.dt_s * 1e9).round() as u64;
    let (cur, nxt) = (states.get(&t)?, states.get(&next)?);
    let mut refs = [[0.0; 2]; N_AHEAD];
    for (r, p) in refs.iter_mut().zip(&pts[1..=N_AHEAD]) {
        *r = [p.pos_m[0], p.pos_m[1]];
    }
    Some(Sample {
        input: input_vector(cur, nxt),
        label: label_vector(cur.pos, &refs),
    })
}
