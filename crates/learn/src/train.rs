//! Training with candle (CPU): Adam on the RMSE of the normalized labels, seeded.
//!
//! Every source of randomness (weight initialization, validation split, batch order) comes
//! from one ChaCha8 generator seeded with [`TrainConfig::seed`]; candle's own generator is
//! never used. With the same data, seed and thread count the weights are bit-identical.
//! [`TrainConfig::split_seed`] fixes the split apart from the seed, so that models of several
//! seeds differ only in initialization and batch order and share one validation set.

use crate::dataset::Sample;
use crate::features::{INPUT_DIM, OUTPUT_DIM};
use crate::net::{Arch, Layer, Weights, HIDDEN_LAYERS, HIDDEN_UNITS};
use crate::norm::Norm;
use crate::LearnError;
use candle_core::{Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Training settings; [`TrainConfig::paper`] gives Section 5.2's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// Architecture.
    pub arch: Arch,
    /// Passes over the training split (paper: 60).
    pub epochs: usize,
    /// Batch size (paper: 10).
    pub batch: usize,
    /// Adam learning rate (paper: not given; Adam's usual 1e-3).
    pub lr: f64,
    /// Seed of initialization and batch order, and of the split unless `split_seed` is set.
    pub seed: u64,
    /// Seed of the validation split alone (None: `seed`'s). Equal to `seed` it changes nothing.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub split_seed: Option<u64>,
    /// Fraction of the tuples held out for validation.
    pub val_fraction: f64,
}

impl TrainConfig {
    /// The paper's settings, seed 1, 10 % validation.
    pub fn paper(arch: Arch) -> Self {
        Self {
            arch,
            epochs: 60,
            batch: 10,
            lr: 1e-3,
            seed: 1,
            split_seed: None,
            val_fraction: 0.1,
        }
    }
}

/// Losses after one epoch (RMSE of the normalized labels).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpochStats {
    /// Epoch, from 1.
    pub epoch: usize,
    /// Mean batch RMSE over the epoch.
    pub train_rmse: f32,
    /// RMSE on the validation split after the epoch.
    pub val_rmse: f32,
    /// Wall time of the epoch (training steps and validation), s.
    #[serde(default)]
    pub seconds: f64,
}

/// A trained network and how it got there.
#[derive(Debug, Clone)]
pub struct TrainOutcome {
    /// The weights with their normalization.
    pub weights: Weights,
    /// One entry per epoch.
    pub history: Vec<EpochStats>,
    /// Tuples trained on.
    pub train_len: usize,
    /// The held-out tuples.
    pub val: Vec<Sample>,
    /// Validation RMSE in metres (de-normalized outputs vs labels).
    pub val_rmse_m: f32,
}

/// The network as candle variables; the last layer is the linear output.
struct Net {
    arch: Arch,
    layers: Vec<(Var, Var)>,
}

impl Net {
    fn init(arch: Arch, rng: &mut ChaCha8Rng, dev: &Device) -> Result<Self, LearnError> {
        let mut layers = Vec::with_capacity(HIDDEN_LAYERS + 1);
        for k in 0..=HIDDEN_LAYERS {
            let (inputs, outputs) = (arch.layer_inputs(k), out_units(k));
            // PyTorch's default for Linear: U(-1/sqrt(fan_in), 1/sqrt(fan_in)).
            let bound = 1.0 / (inputs as f32).sqrt();
            let mut draw = |n: usize| -> Vec<f32> {
                (0..n).map(|_| rng.random_range(-bound..bound)).collect()
            };
            let w = Tensor::from_vec(draw(inputs * outputs), (outputs, inputs), dev)?;
            let b = Tensor::from_vec(draw(outputs), outputs, dev)?;
            layers.push((Var::from_tensor(&w)?, Var::from_tensor(&b)?));
        }
        Ok(Self { arch, layers })
    }

    fn from_weights(w: &Weights, dev: &Device) -> Result<Self, LearnError> {
        let layers = w
            .hidden
            .iter()
            .chain(std::iter::once(&w.output))
            .map(|l| {
                let wt = Tensor::from_vec(l.w.clone(), (l.outputs, l.inputs), dev)?;
                let b = Tensor::from_vec(l.b.clone(), l.outputs, dev)?;
                Ok((Var::from_tensor(&wt)?, Var::from_tensor(&b)?))
            })
            .collect::<Result<_, LearnError>>()?;
        Ok(Self {
            arch: w.arch,
            layers,
        })
    }

    /// Normalized input (batch x 12) -> normalized output (batch x 6).
    fn forward(&self, x: &Tensor) -> Result<Tensor, LearnError> {
        let mut features = vec![x.clone()];
        let mut last = x.clone();
        let n = self.layers.len();
        for (k, (w, b)) in self.layers.iter().enumerate() {
            let src = match self.arch {
                Arch::Dnn => last.clone(),
                Arch::Densenet => Tensor::cat(&features, 1)?,
            };
            let y = src
                .matmul(&w.as_tensor().t()?)?
                .broadcast_add(b.as_tensor())?;
            if k + 1 == n {
                return Ok(y);
            }
            last = y.relu()?;
            features.push(last.clone());
        }
        Ok(last)
    }

    fn vars(&self) -> Vec<Var> {
        self.layers
            .iter()
            .flat_map(|(w, b)| [w.clone(), b.clone()])
            .collect()
    }

    fn to_weights(&self, input_norm: Norm, label_norm: Norm) -> Result<Weights, LearnError> {
        let mut layers = self
            .layers
            .iter()
            .map(|(w, b)| {
                let (outputs, inputs) = w.as_tensor().dims2()?;
                Ok(Layer {
                    inputs,
                    outputs,
                    w: w.as_tensor().flatten_all()?.to_vec1()?,
                    b: b.as_tensor().to_vec1()?,
                })
            })
            .collect::<Result<Vec<_>, LearnError>>()?;
        let output = layers
            .pop()
            .ok_or_else(|| LearnError::Dataset("no layers".into()))?;
        Ok(Weights {
            arch: self.arch,
            hidden: layers,
            output,
            input_norm,
            label_norm,
        })
    }
}

fn out_units(k: usize) -> usize {
    if k == HIDDEN_LAYERS {
        OUTPUT_DIM
    } else {
        HIDDEN_UNITS
    }
}

/// Normalized rows of a split, flattened.
struct Split {
    x: Vec<f32>,
    y: Vec<f32>,
    len: usize,
}

impl Split {
    fn new(samples: &[&Sample], inorm: &Norm, lnorm: &Norm) -> Self {
        let mut x = Vec::with_capacity(samples.len() * INPUT_DIM);
        let mut y = Vec::with_capacity(samples.len() * OUTPUT_DIM);
        for s in samples {
            let (mut i, mut l) = (s.input, s.label);
            inorm.apply(&mut i);
            lnorm.apply(&mut l);
            x.extend_from_slice(&i);
            y.extend_from_slice(&l);
        }
        Self {
            x,
            y,
            len: samples.len(),
        }
    }

    fn batch(&self, rows: &[usize], dev: &Device) -> Result<(Tensor, Tensor), LearnError> {
        let x: Vec<f32> = rows
            .iter()
            .flat_map(|&r| self.x[r * INPUT_DIM..(r + 1) * INPUT_DIM].iter().copied())
            .collect();
        let y: Vec<f32> = rows
            .iter()
            .flat_map(|&r| self.y[r * OUTPUT_DIM..(r + 1) * OUTPUT_DIM].iter().copied())
            .collect();
        Ok((
            Tensor::from_vec(x, (rows.len(), INPUT_DIM), dev)?,
            Tensor::from_vec(y, (rows.len(), OUTPUT_DIM), dev)?,
        ))
    }
}

fn rmse(pred: &Tensor, y: &Tensor) -> Result<Tensor, LearnError> {
    Ok((pred - y)?.sqr()?.mean_all()?.sqrt()?)
}

/// Trains on `samples`; `on_epoch` sees every epoch's losses (for a progress bar).
pub fn train(
    samples: &[Sample],
    cfg: &TrainConfig,
    on_epoch: &mut dyn FnMut(&EpochStats),
) -> Result<TrainOutcome, LearnError> {
    if samples.len() < 10 || cfg.batch == 0 || !(0.0..1.0).contains(&cfg.val_fraction) {
        return Err(LearnError::Dataset(format!(
            "need >= 10 tuples, batch > 0 and val_fraction in [0, 1) (have {}, {}, {})",
            samples.len(),
            cfg.batch,
            cfg.val_fraction
        )));
    }
    let _ftz = FlushDenormals::new();
    let dev = Device::Cpu;
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut order: Vec<usize> = (0..samples.len()).collect();
    order.shuffle(&mut rng);
    if let Some(split) = cfg.split_seed.filter(|&s| s != cfg.seed) {
        // `rng` has drawn its own split all the same: seed == split_seed changes nothing
        order.sort_unstable();
        order.shuffle(&mut ChaCha8Rng::seed_from_u64(split));
    }
    let n_val = ((samples.len() as f64 * cfg.val_fraction).round() as usize).max(1);
    let (val_idx, train_idx) = order.split_at(n_val);
    let train_s: Vec<&Sample> = train_idx.iter().map(|&i| &samples[i]).collect();
    let val_s: Vec<&Sample> = val_idx.iter().map(|&i| &samples[i]).collect();
    let inorm = Norm::fit(train_s.iter().map(|s| &s.input[..]), INPUT_DIM);
    let lnorm = Norm::fit(train_s.iter().map(|s| &s.label[..]), OUTPUT_DIM);
    let (tr, va) = (
        Split::new(&train_s, &inorm, &lnorm),
        Split::new(&val_s, &inorm, &lnorm),
    );
    let net = Net::init(cfg.arch, &mut rng, &dev)?;
    let params = ParamsAdamW {
        lr: cfg.lr,
        weight_decay: 0.0, // AdamW without decay is Adam
        ..Default::default()
    };
    let mut opt = AdamW::new(net.vars(), params)?;
    let all_val: Vec<usize> = (0..va.len).collect();
    let (vx, vy) = va.batch(&all_val, &dev)?;
    let mut history = Vec::with_capacity(cfg.epochs);
    let mut rows: Vec<usize> = (0..tr.len).collect();
    for epoch in 1..=cfg.epochs {
        rows.shuffle(&mut rng);
        let start = std::time::Instant::now();
        let train_rmse = run_epoch(&net, &mut opt, &tr, &rows, cfg.batch, &dev)?;
        let val_rmse = rmse(&net.forward(&vx)?, &vy)?.to_scalar::<f32>()?;
        let stats = EpochStats {
            epoch,
            train_rmse,
            val_rmse,
            seconds: start.elapsed().as_secs_f64(),
        };
        on_epoch(&stats);
        history.push(stats);
    }
    let weights = net.to_weights(inorm, lnorm)?;
    let val: Vec<Sample> = val_s.into_iter().copied().collect();
    let val_rmse_m = rmse_m(&weights, &val);
    Ok(TrainOutcome {
        weights,
        history,
        train_len: tr.len,
        val,
        val_rmse_m,
    })
}

fn run_epoch(
    net: &Net,
    opt: &mut AdamW,
    tr: &Split,
    rows: &[usize],
    batch: usize,
    dev: &Device,
) -> Result<f32, LearnError> {
    let mut sum = 0f64;
    for chunk in rows.chunks(batch) {
        let (x, y) = tr.batch(chunk, dev)?;
        let loss = rmse(&net.forward(&x)?, &y)?;
        opt.backward_step(&loss)?;
        sum += f64::from(loss.to_scalar::<f32>()?) * chunk.len() as f64;
    }
    Ok((sum / rows.len().max(1) as f64) as f32)
}

/// RMSE in metres of the de-normalized predictions over every output.
pub fn rmse_m(weights: &Weights, samples: &[Sample]) -> f32 {
    let mut sum = 0f64;
    for s in samples {
        let p = weights.predict(&s.input);
        sum += p
            .iter()
            .zip(&s.label)
            .map(|(a, b)| f64::from(a - b).powi(2))
            .sum::<f64>();
    }
    (sum / (samples.len().max(1) * OUTPUT_DIM) as f64).sqrt() as f32
}

/// candle's forward pass (normalization included) on raw inputs: what the ONNX model must
/// reproduce.
pub fn candle_predict(
    weights: &Weights,
    inputs: &[[f32; INPUT_DIM]],
) -> Result<Vec<[f32; OUTPUT_DIM]>, LearnError> {
    let dev = Device::Cpu;
    let net = Net::from_weights(weights, &dev)?;
    let n = inputs.len();
    let flat: Vec<f32> = inputs.iter().flatten().copied().collect();
    let x = Tensor::from_vec(flat, (n, INPUT_DIM), &dev)?;
    let mean = Tensor::from_slice(&weights.input_norm.mean, INPUT_DIM, &dev)?;
    let std = Tensor::from_slice(&weights.input_norm.std, INPUT_DIM, &dev)?;
    let xn = x.broadcast_sub(&mean)?.broadcast_div(&std)?;
    let lmean = Tensor::from_slice(&weights.label_norm.mean, OUTPUT_DIM, &dev)?;
    let lstd = Tensor::from_slice(&weights.label_norm.std, OUTPUT_DIM, &dev)?;
    let y = net
        .forward(&xn)?
        .broadcast_mul(&lstd)?
        .broadcast_add(&lmean)?;
    Ok(y.to_vec2::<f32>()?
        .into_iter()
        .map(|r| {
            let mut o = [0f32; OUTPUT_DIM];
            o.copy_from_slice(&r);
            o
        })
        .collect())
}

/// Flush-to-zero and denormals-are-zero for this thread's SSE arithmetic while it lives; the
/// previous mode comes back on drop. Adam's second moments and late-epoch gradients drift into
/// the subnormal f32 range, where every operation costs ~100 cycles: without this the last
/// epochs take 2.7x as long as the first (measured). Runs stay deterministic; values below
/// 1.2e-38 become 0, which changes no reported loss in its first four digits.
struct FlushDenormals {
    #[cfg(target_arch = "x86_64")]
    saved: u32,
}

#[allow(unsafe_code, deprecated)]
impl FlushDenormals {
    fn new() -> Self {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: reads MXCSR and sets only its FTZ (bit 15) and DAZ (bit 6) bits; this
        // changes floating-point results of this thread, never memory safety.
        unsafe {
            use std::arch::x86_64::{_mm_getcsr, _mm_setcsr};
            let saved = _mm_getcsr();
            _mm_setcsr(saved | (1 << 15) | (1 << 6));
            Self { saved }
        }
        #[cfg(not(target_arch = "x86_64"))]
        Self {}
    }
}

#[allow(unsafe_code, deprecated)]
impl Drop for FlushDenormals {
    fn drop(&mut self) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: restores the MXCSR value read in `new`.
        unsafe {
            std::arch::x86_64::_mm_setcsr(self.saved)
        }
    }
}
