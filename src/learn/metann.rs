//! The MetaNN (paper section 4.2): a ReLU MLP in burn mapping an initial
//! set (box centre and width per state) and the held inputs to the
//! template's coefficients, trained with the L1 loss on a dataset of
//! certified certificates; and online certification of its predictions,
//! with repair (CEGIS seeded from the prediction) when the verifier rejects
//! one.
//!
//! Backend: burn's `flex` CPU backend (with autodiff for training), which
//! is faster than `ndarray` for this model size (docs/design.md).
//! Inputs and outputs are standardised; the statistics are saved with the
//! model. Saving is atomic: the weights (`.bpk`) and the metadata (`.json`)
//! are written beside their final names and renamed, metadata last.

use super::LearnError;
use super::certify::{CertifyPolicy, first_failure, prove_prediction};
use crate::ir::{Mode, Problem, Spec};
use crate::model::BarrierModel;
use crate::model::instance::Instance;
use crate::sim::region::Bloat;
use crate::symbolic::rational::{Rational, to_f64};
use crate::synth::{self, SynthOptions};
use crate::verify;
use crate::verify::certificate::{Number, Record};
use burn::module::Module;
use burn::nn::loss::{LpLossConfig, Reduction};
use burn::nn::{Linear, LinearConfig, Relu};
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor, TensorData};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

#[derive(Module, Debug)]
struct Mlp {
    layers: Vec<Linear>,
    relu: Relu,
}

impl Mlp {
    fn new(sizes: &[usize], device: &Device) -> Mlp {
        let layers = sizes
            .windows(2)
            .map(|w| LinearConfig::new(w[0], w[1]).init(device))
            .collect();
        Mlp {
            layers,
            relu: Relu::new(),
        }
    }

    fn forward(&self, mut x: Tensor<2>) -> Tensor<2> {
        let n = self.layers.len();
        for (i, layer) in self.layers.iter().enumerate() {
            x = layer.forward(x);
            if i + 1 < n {
                x = self.relu.forward(x);
            }
        }
        x
    }
}

/// Everything saved beside the weights.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ModelMeta {
    /// The system's name.
    pub spec: String,
    /// The problem trained for.
    pub problem: String,
    /// A fingerprint of states, template basis and dynamics.
    pub fingerprint: String,
    /// Template basis, in order (a model is only valid for this basis).
    pub basis: Vec<String>,
    /// Input feature names, in order.
    pub features: Vec<String>,
    /// Layer sizes, input to output.
    pub sizes: Vec<usize>,
    /// Input means and standard deviations.
    pub x_mean: Vec<f64>,
    /// Input standard deviations.
    pub x_std: Vec<f64>,
    /// Output means.
    pub y_mean: Vec<f64>,
    /// Output standard deviations.
    pub y_std: Vec<f64>,
    /// Epochs trained (best validation epoch).
    pub epochs: usize,
    /// Training L1 loss at that epoch (standardised units).
    pub train_loss: f64,
    /// Validation L1 loss at that epoch.
    pub val_loss: f64,
    /// Further members of an ensemble (the first member is described by
    /// the fields above): a prediction is the mean of every member's.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub members: Vec<MemberMeta>,
}

impl ModelMeta {
    /// Checks that the layer sizes and every normalisation vector fit the
    /// feature and basis lists (a damaged or hand-edited sidecar would
    /// otherwise index out of bounds at prediction).
    fn check_shapes(&self) -> Result<(), String> {
        let (f, b) = (self.features.len(), self.basis.len());
        if self.sizes.len() < 2 || self.sizes.contains(&0) {
            return Err(format!("layer sizes {:?} are not a network", self.sizes));
        }
        if self.sizes[0] != f || self.sizes[self.sizes.len() - 1] != b {
            return Err(format!(
                "layer sizes {:?} do not match {f} features and {b} basis monomials",
                self.sizes
            ));
        }
        let norms = std::iter::once((&self.x_mean, &self.x_std, &self.y_mean, &self.y_std)).chain(
            self.members
                .iter()
                .map(|m| (&m.x_mean, &m.x_std, &m.y_mean, &m.y_std)),
        );
        for (k, (xm, xs, ym, ys)) in norms.enumerate() {
            let fits = xm.len() == f && xs.len() == f && ym.len() == b && ys.len() == b;
            let finite = xm
                .iter()
                .chain(xs)
                .chain(ym)
                .chain(ys)
                .all(|v| v.is_finite());
            if !fits || !finite {
                return Err(format!(
                    "the normalisation of member {k} does not fit {f} features and {b} basis monomials (or is not finite)"
                ));
            }
        }
        Ok(())
    }
}

/// One further member of an ensemble: the same layer sizes, its own
/// training seed, normalisation and figures.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MemberMeta {
    /// Training seed.
    pub seed: u64,
    /// Input means.
    pub x_mean: Vec<f64>,
    /// Input standard deviations.
    pub x_std: Vec<f64>,
    /// Output means.
    pub y_mean: Vec<f64>,
    /// Output standard deviations.
    pub y_std: Vec<f64>,
    /// Epochs trained (best validation epoch).
    pub epochs: usize,
    /// Training loss at that epoch.
    pub train_loss: f64,
    /// Validation loss at that epoch.
    pub val_loss: f64,
}

/// A trained MetaNN (one network or an ensemble), ready to predict.
pub struct MetaNet {
    mlp: Mlp,
    /// The same layers as plain arrays, for one-sample inference: a burn
    /// forward pass of one sample costs about 0.3 ms in tensor set-up,
    /// these loops a few microseconds.
    dense: Vec<Dense>,
    /// Further ensemble members (weights and plain layers), in the order
    /// of `meta.members`.
    members: Vec<(Mlp, Vec<Dense>)>,
    /// Its metadata.
    pub meta: ModelMeta,
}

/// One linear layer: `y = x W + b`, `W` row-major `inputs × outputs`.
#[derive(Clone, Debug)]
struct Dense {
    weight: Vec<f32>,
    bias: Vec<f32>,
    outputs: usize,
}

fn dense_layers(mlp: &Mlp) -> Vec<Dense> {
    mlp.layers
        .iter()
        .map(|l| {
            let outputs = l.weight.val().dims()[1];
            let values = |t: Tensor<2>| t.into_data().try_to_vec::<f32>().unwrap_or_default();
            let weight = values(l.weight.val());
            let bias = l
                .bias
                .as_ref()
                .map(|b| b.val().into_data().try_to_vec::<f32>().unwrap_or_default())
                .unwrap_or_else(|| vec![0.0; outputs]);
            Dense {
                weight,
                bias,
                outputs,
            }
        })
        .collect()
}

impl MetaNet {
    fn from_mlp(mlp: Mlp, meta: ModelMeta) -> MetaNet {
        let dense = dense_layers(&mlp);
        MetaNet {
            mlp,
            dense,
            members: Vec::new(),
            meta,
        }
    }

    /// Joins networks trained for the same problem and layer sizes into an
    /// ensemble whose prediction is the mean of theirs (the first one's
    /// metadata describes the model; its figures are the first member's).
    pub fn ensemble(nets: Vec<MetaNet>, seeds: &[u64]) -> Result<MetaNet, LearnError> {
        let mut nets = nets.into_iter();
        let mut first = nets
            .next()
            .ok_or_else(|| LearnError::Invalid("an ensemble needs a member".into()))?;
        for (k, net) in nets.enumerate() {
            let (a, b) = (&first.meta, &net.meta);
            if a.sizes != b.sizes || a.basis != b.basis || a.features != b.features {
                return Err(LearnError::Model(
                    "ensemble members differ in layers, basis or features".into(),
                ));
            }
            let m = net.meta;
            first.meta.members.push(MemberMeta {
                seed: seeds.get(k + 1).copied().unwrap_or(0),
                x_mean: m.x_mean,
                x_std: m.x_std,
                y_mean: m.y_mean,
                y_std: m.y_std,
                epochs: m.epochs,
                train_loss: m.train_loss,
                val_loss: m.val_loss,
            });
            first.members.push((net.mlp, net.dense));
            first.members.extend(net.members);
            first.meta.members.extend(m.members);
        }
        Ok(first)
    }

    /// Number of networks (1 unless an ensemble).
    pub fn size(&self) -> usize {
        1 + self.members.len()
    }
}

/// A plain-array network on standardised inputs (ReLU between layers).
fn forward_dense(dense: &[Dense], x: &[f32]) -> Vec<f32> {
    let mut x = x.to_vec();
    for (k, layer) in dense.iter().enumerate() {
        let mut y = layer.bias.clone();
        for (i, xi) in x.iter().enumerate() {
            let row = &layer.weight[i * layer.outputs..(i + 1) * layer.outputs];
            for (yj, w) in y.iter_mut().zip(row) {
                *yj += xi * w;
            }
        }
        if k + 1 < dense.len() {
            for v in &mut y {
                *v = v.max(0.0);
            }
        }
        x = y;
    }
    x
}

/// The input features of an instance: box centre and width per state, then
/// the held inputs left open by the problem.
pub fn feature_names(spec: &Spec, problem: &Problem) -> Vec<String> {
    let mut names: Vec<String> = spec.states.iter().map(|s| format!("center:{s}")).collect();
    names.extend(spec.states.iter().map(|s| format!("width:{s}")));
    names.extend(
        BarrierModel::build(spec, problem)
            .symbolic_inputs
            .iter()
            .map(|s| format!("input:{}", s.name)),
    );
    names
}

/// The features of an instance.
pub fn features(
    initial: &[(Rational, Rational)],
    inputs: &[(String, Rational)],
    names: &[String],
) -> Vec<f64> {
    let mut out: Vec<f64> = initial
        .iter()
        .map(|(l, h)| 0.5 * (to_f64(l) + to_f64(h)))
        .collect();
    out.extend(initial.iter().map(|(l, h)| to_f64(h) - to_f64(l)));
    for n in names.iter().filter_map(|n| n.strip_prefix("input:")) {
        out.push(
            inputs
                .iter()
                .find(|(m, _)| m == n)
                .map(|(_, v)| to_f64(v))
                .unwrap_or(0.0),
        );
    }
    out
}

/// What a record says of its instance: the exact initial box (one interval
/// per state) and the values of the held inputs.
pub type InstanceValues = (Vec<(Rational, Rational)>, Vec<(String, Rational)>);

/// A record's instance (None when its initial box does not bound every
/// state, or a number is not exact).
pub fn record_instance(spec: &Spec, record: &Record) -> Option<InstanceValues> {
    let init = record.initial.as_ref()?;
    let initial = spec
        .states
        .iter()
        .map(|s| {
            let (lo, hi) = init.get(s)?;
            Some((lo.exact("").ok()?, hi.exact("").ok()?))
        })
        .collect::<Option<Vec<_>>>()?;
    let inputs = record
        .inputs
        .iter()
        .flatten()
        .filter_map(|(k, v)| Some((k.clone(), v.exact("").ok()?)))
        .collect();
    Some((initial, inputs))
}

/// A fingerprint of what a model depends on: states, template basis and
/// the closed-loop dynamics (FNV-1a over their printed forms).
pub fn fingerprint(spec: &Spec, problem: &Problem) -> String {
    let model = BarrierModel::build(spec, problem);
    let mut text = spec.states.join(",");
    for m in &model.basis {
        text.push_str(&format!(";{m}"));
    }
    for f in &model.field {
        text.push_str(&format!("|{f}"));
    }
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Where training runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Accelerator {
    /// burn's `flex` CPU backend (the default).
    Cpu,
    /// A GPU through burn's wgpu backend (needs the `gpu` cargo feature):
    /// the best one wgpu finds, or discrete GPU `N`.
    Gpu(Option<usize>),
}

impl Accelerator {
    /// Parses `cpu`, `gpu` or `gpu:N`.
    pub fn parse(text: &str) -> Result<Accelerator, String> {
        match text {
            "cpu" => Ok(Accelerator::Cpu),
            "gpu" => Ok(Accelerator::Gpu(None)),
            other => other
                .strip_prefix("gpu:")
                .and_then(|n| n.parse().ok())
                .map(|n| Accelerator::Gpu(Some(n)))
                .ok_or_else(|| format!("unknown device `{other}` (expected cpu, gpu or gpu:N)")),
        }
    }

    /// The burn device, or why this build cannot use it.
    pub fn device(self) -> Result<Device, LearnError> {
        match self {
            Accelerator::Cpu => Ok(Device::flex()),
            #[cfg(feature = "gpu")]
            Accelerator::Gpu(index) => Ok(Device::wgpu(match index {
                None => burn::tensor::DeviceKind::DefaultDevice,
                Some(n) => burn::tensor::DeviceKind::DiscreteGpu(n),
            })),
            #[cfg(not(feature = "gpu"))]
            Accelerator::Gpu(_) => Err(LearnError::Invalid(
                "this reachbc was built without GPU support; rebuild with `cargo build --release --features gpu`"
                    .into(),
            )),
        }
    }
}

/// Training settings.
#[derive(Clone, Debug)]
pub struct TrainOptions {
    /// Hidden layer sizes.
    pub hidden: Vec<usize>,
    /// Most epochs.
    pub epochs: usize,
    /// Seed (weights, shuffling, split).
    pub seed: u64,
    /// Adam learning rate.
    pub lr: f64,
    /// Mini-batch size.
    pub batch: usize,
    /// Fraction of records held out for validation.
    pub validation: f64,
    /// Stop after this many epochs without a better validation loss.
    pub patience: usize,
    /// Scale every target certificate to unit norm (see [`train`]).
    pub unit_scale: bool,
    /// Weight of the certificate-aware initial-condition term: the mean
    /// hinge `max(0, B_pred(p)/s + margin)` over X0's vertices and centre
    /// `p`, where `s` is the largest `|B|` of the record's own certificate
    /// there (0 disables it).
    pub init_hinge: f64,
    /// Weight of the certificate-aware flow term: the mean hinge
    /// `max(0, L_pred(p)/s + margin)` of the Lie derivative over points `p`
    /// of the record's own zero level set inside its working region
    /// ([`FLOW_RAYS`] rays from X0's centre), where `s` is the largest
    /// `|L|` of the record's certificate there (0 disables it).
    pub flow_hinge: f64,
    /// The relative margin of both hinges.
    pub hinge_margin: f64,
    /// Early stopping (and the model kept) on the validation loss with the
    /// same terms as training, instead of its L1 term alone.
    pub stop_on_total: bool,
    /// Where to train. The saved weights load on any backend; online
    /// inference always runs on the CPU, where one sample takes microseconds.
    pub accelerator: Accelerator,
}

/// One epoch's losses.
#[derive(Clone, Debug, Serialize)]
pub struct EpochLoss {
    /// Epoch number (from 1).
    pub epoch: usize,
    /// Mean training loss: L1 (standardised units) plus the weighted hinge
    /// terms, if any.
    pub train: f64,
    /// Validation loss: L1, plus the hinge terms with
    /// [`TrainOptions::stop_on_total`] (early stopping uses it).
    pub validation: f64,
}

fn stats(rows: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>) {
    let d = rows[0].len();
    let n = rows.len() as f64;
    let mean: Vec<f64> = (0..d)
        .map(|j| rows.iter().map(|r| r[j]).sum::<f64>() / n)
        .collect();
    let std: Vec<f64> = (0..d)
        .map(|j| {
            (rows.iter().map(|r| (r[j] - mean[j]).powi(2)).sum::<f64>() / n)
                .sqrt()
                .max(1e-9)
        })
        .collect();
    (mean, std)
}

fn tensor(rows: &[Vec<f64>], mean: &[f64], std: &[f64], device: &Device) -> Tensor<2> {
    let d = mean.len();
    let data: Vec<f32> = rows
        .iter()
        .flat_map(|r| (0..d).map(move |j| ((r[j] - mean[j]) / std[j]) as f32))
        .collect();
    Tensor::<2>::from_data(TensorData::new(data, [rows.len(), d]), device)
}

fn scalar(t: Tensor<1>) -> f64 {
    t.into_data()
        .try_to_vec::<f32>()
        .map(|v| v[0] as f64)
        .unwrap_or(f64::NAN)
}

/// `c / |c|` (`c` itself when its norm is zero or not finite).
fn unit_norm(c: Vec<f64>) -> Vec<f64> {
    let n = c.iter().map(|v| v * v).sum::<f64>().sqrt();
    if n > 0.0 && n.is_finite() {
        c.iter().map(|v| v / n).collect()
    } else {
        c
    }
}

/// The training set of the certified records: features, targets (unit
/// norm when asked) and the hinge rows of the init and flow losses.
struct TrainingSet {
    names: Vec<String>,
    basis: Vec<String>,
    xs: Vec<Vec<f64>>,
    ys: Vec<Vec<f64>>,
    hinge_rows: Vec<(Vec<f32>, f32)>,
    flow_rows: Vec<(Vec<f32>, f32)>,
}

fn training_set(
    spec: &Spec,
    problem: &Problem,
    records: &[Record],
    options: &TrainOptions,
) -> Result<TrainingSet, LearnError> {
    let names = feature_names(spec, problem);
    let model_ = BarrierModel::build(spec, problem);
    let basis: Vec<String> = model_.basis.iter().map(|m| m.to_string()).collect();
    let basis_fn = crate::exec::function::Interpreter::new(&crate::exec::function::FunctionSpec {
        outputs: model_.basis.clone(),
        x: model_.states.clone(),
        p: vec![],
    })?;
    let lie_fn = crate::exec::function::Interpreter::new(&crate::exec::function::FunctionSpec {
        outputs: model_.lie_basis.clone(),
        x: model_.states.clone(),
        p: model_
            .symbolic_inputs
            .iter()
            .map(|s| s.name.clone())
            .collect(),
    })?;
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    let mut hinge_rows: Vec<(Vec<f32>, f32)> = Vec::new();
    let mut flow_rows: Vec<(Vec<f32>, f32)> = Vec::new();
    for r in records.iter().filter(|r| r.certified) {
        let Some((initial, inputs)) = record_instance(spec, r) else {
            continue;
        };
        let Some(c) = r.certificate.as_ref() else {
            continue;
        };
        let c: Vec<f64> = c.coefficients.iter().map(Number::to_f64).collect();
        if c.len() != basis.len() {
            return Err(LearnError::Invalid(format!(
                "a record has {} coefficients, but the template has {}",
                c.len(),
                basis.len()
            )));
        }
        xs.push(features(&initial, &inputs, &names));
        // Every condition is invariant under B -> s·B for s > 0, so the
        // target's scale is free. The learner's |a_i| <= 1 fixes it at a
        // vertex of the LP, which jumps between neighbouring instances:
        // unit norm gives the network one smooth function to learn.
        let c = if options.unit_scale { unit_norm(c) } else { c };
        let box_: Vec<(f64, f64)> = initial
            .iter()
            .map(|(l, h)| (to_f64(l), to_f64(h)))
            .collect();
        if options.init_hinge > 0.0 {
            hinge_rows.push(init_hinge_rows(&basis_fn, &box_, &c));
        }
        if options.flow_hinge > 0.0 {
            let p: Vec<f64> = model_
                .symbolic_inputs
                .iter()
                .map(|s| {
                    inputs
                        .iter()
                        .find(|(n, _)| *n == s.name)
                        .map(|(_, v)| to_f64(v))
                        .unwrap_or(0.0)
                })
                .collect();
            let region = record_region(r, model_.states.len());
            flow_rows.push(flow_hinge_rows(&basis_fn, &lie_fn, &p, &box_, &region, &c));
        }
        ys.push(c);
    }
    if xs.len() < 4 {
        return Err(LearnError::Invalid(format!(
            "the dataset has {} certified records; at least 4 are needed",
            xs.len()
        )));
    }
    Ok(TrainingSet {
        names,
        basis,
        xs,
        ys,
        hinge_rows,
        flow_rows,
    })
}

/// Trains on the certified original records of a dataset. `progress` gets
/// (epoch, epochs, train loss, validation loss).
pub fn train(
    spec: &Spec,
    problem: &Problem,
    records: &[Record],
    options: &TrainOptions,
    progress: &mut dyn FnMut(usize, usize, f64, f64),
) -> Result<(MetaNet, Vec<EpochLoss>), LearnError> {
    // Long by design: one training loop: the split, the network, the optimizer and the
    // best epoch are state shared by every epoch.
    let TrainingSet {
        names,
        basis,
        xs,
        ys,
        hinge_rows,
        flow_rows,
    } = training_set(spec, problem, records, options)?;
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let mut order: Vec<usize> = (0..xs.len()).collect();
    order.shuffle(&mut rng);
    let n_val = ((xs.len() as f64 * options.validation).round() as usize).clamp(1, xs.len() - 1);
    let (val_idx, train_idx) = order.split_at(n_val);
    let pick =
        |rows: &[Vec<f64>], idx: &[usize]| idx.iter().map(|&i| rows[i].clone()).collect::<Vec<_>>();
    let (x_train, y_train) = (pick(&xs, train_idx), pick(&ys, train_idx));
    let (x_val, y_val) = (pick(&xs, val_idx), pick(&ys, val_idx));
    let (x_mean, x_std) = stats(&x_train);
    let (y_mean, y_std) = stats(&y_train);
    let device = options.accelerator.device()?.autodiff();
    device.seed(options.seed);
    let mut sizes = vec![names.len()];
    sizes.extend(options.hidden.iter().copied());
    sizes.push(basis.len());
    let mut model = Mlp::new(&sizes, &device);
    let mut optim = AdamConfig::new().init();
    let loss_fn = LpLossConfig::l1();
    let xv = tensor(&x_val, &x_mean, &x_std, &device);
    let yv = tensor(&y_val, &y_mean, &y_std, &device);
    // The hinge loss of a batch's output over the hinge rows of `rows`.
    let hinge_term = |out: Tensor<2>, hinge: &[(Vec<f32>, f32)], rows: &[usize]| {
        let rows: Vec<&(Vec<f32>, f32)> = rows.iter().map(|&i| &hinge[i]).collect();
        init_hinge_loss(out, &rows, &y_mean, &y_std, options.hinge_margin, &device)
    };
    let hinges = [
        (options.init_hinge, &hinge_rows[..]),
        (options.flow_hinge, &flow_rows[..]),
    ];
    let mut curve = Vec::new();
    let mut best: Option<(f64, f64, usize, Mlp)> = None;
    let mut since_best = 0;
    for epoch in 1..=options.epochs {
        let mut idx: Vec<usize> = (0..x_train.len()).collect();
        idx.shuffle(&mut rng);
        let mut total = 0.0;
        let mut batches = 0;
        for chunk in idx.chunks(options.batch.max(1)) {
            let xb = tensor(&pick(&x_train, chunk), &x_mean, &x_std, &device);
            let yb = tensor(&pick(&y_train, chunk), &y_mean, &y_std, &device);
            let out = model.forward(xb);
            let mut loss = loss_fn.forward(out.clone(), yb, Reduction::Mean);
            let rows: Vec<usize> = chunk.iter().map(|&i| train_idx[i]).collect();
            for (weight, hinge) in hinges {
                if weight > 0.0 {
                    loss = loss + hinge_term(out.clone(), hinge, &rows).mul_scalar(weight);
                }
            }
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            total += scalar(loss);
            batches += 1;
            model = optim.step(options.lr, model, grads);
        }
        let train_loss = total / batches as f64;
        let val_out = model.forward(xv.clone());
        let mut val_loss = scalar(loss_fn.forward(val_out.clone(), yv.clone(), Reduction::Mean));
        if options.stop_on_total {
            for (weight, hinge) in hinges {
                if weight > 0.0 {
                    val_loss += weight * scalar(hinge_term(val_out.clone(), hinge, val_idx));
                }
            }
        }
        curve.push(EpochLoss {
            epoch,
            train: train_loss,
            validation: val_loss,
        });
        progress(epoch, options.epochs, train_loss, val_loss);
        if best.as_ref().is_none_or(|b| val_loss < b.0) {
            best = Some((val_loss, train_loss, epoch, model.clone()));
            since_best = 0;
        } else {
            since_best += 1;
            if since_best >= options.patience {
                break;
            }
        }
    }
    let (val_loss, train_loss, epochs, model) =
        best.ok_or_else(|| LearnError::Invalid("no epoch ran".into()))?;
    let meta = ModelMeta {
        spec: spec.name.clone(),
        problem: problem.name.clone(),
        fingerprint: fingerprint(spec, problem),
        basis,
        features: names,
        sizes,
        x_mean,
        x_std,
        y_mean,
        y_std,
        epochs,
        train_loss,
        val_loss,
        members: Vec::new(),
    };
    Ok((MetaNet::from_mlp(model, meta), curve))
}

/// X0's vertices (the first 8 coordinates take both bounds, as in
/// [`fit_level`]) and its centre.
fn box_points(initial: &[(f64, f64)]) -> Vec<Vec<f64>> {
    let n = initial.len();
    let mut points: Vec<Vec<f64>> = (0..1u64 << n.min(8))
        .map(|mask| {
            initial
                .iter()
                .enumerate()
                .map(|(i, &(lo, hi))| if (mask >> i) & 1 == 1 { hi } else { lo })
                .collect()
        })
        .collect();
    points.push(initial.iter().map(|&(lo, hi)| 0.5 * (lo + hi)).collect());
    points
}

/// One record's hinge data: the template's monomials at [`box_points`]
/// (row-major, points × coefficients) and the scale `s` (the largest
/// `|B|` of the record's certificate `c` there).
fn init_hinge_rows(
    basis: &crate::exec::function::Interpreter,
    initial: &[(f64, f64)],
    c: &[f64],
) -> (Vec<f32>, f32) {
    let mut m = vec![0.0; c.len()];
    let mut rows = Vec::new();
    let mut scale = 0.0f64;
    for p in box_points(initial) {
        crate::exec::function::VectorFunction::eval(basis, &p, &[], &mut m);
        scale = scale.max(m.iter().zip(c).map(|(mi, ci)| mi * ci).sum::<f64>().abs());
        rows.extend(m.iter().map(|v| *v as f32));
    }
    (rows, scale.max(1e-12) as f32)
}

/// Rays from X0's centre along which the flow hinge looks for the zero
/// level set: the axes both ways, then the diagonals (at most this many).
pub const FLOW_RAYS: usize = 16;

/// A record's working region as `(normal, bound)` half-spaces
/// (`normal · x <= bound`); empty if it has none.
fn record_region(record: &Record, dim: usize) -> Vec<(Vec<f64>, f64)> {
    record
        .region
        .iter()
        .flatten()
        .filter(|c| c.normal.len() == dim)
        .map(|c| {
            (
                c.normal.iter().map(Number::to_f64).collect(),
                c.bound.to_f64(),
            )
        })
        .collect()
}

/// One record's flow-hinge data: the Lie derivative's monomials (held
/// inputs `p`) at the first zero of the record's certificate `c` along
/// each of [`FLOW_RAYS`] rays from X0's centre, cut at the working region
/// (rays with no zero inside it give zero rows, which add a constant to the
/// loss and nothing to its gradient), row-major, and the scale `s`.
fn flow_hinge_rows(
    basis: &crate::exec::function::Interpreter,
    lie: &crate::exec::function::Interpreter,
    p: &[f64],
    initial: &[(f64, f64)],
    region: &[(Vec<f64>, f64)],
    c: &[f64],
) -> (Vec<f32>, f32) {
    use crate::exec::function::VectorFunction;
    let n = initial.len();
    let d = c.len();
    let centre: Vec<f64> = initial.iter().map(|&(lo, hi)| 0.5 * (lo + hi)).collect();
    let mut dirs: Vec<Vec<f64>> = Vec::new();
    for i in 0..n {
        for sign in [1.0, -1.0] {
            let mut v = vec![0.0; n];
            v[i] = sign;
            dirs.push(v);
        }
    }
    for mask in 0..1u64 << n.min(8) {
        dirs.push(
            (0..n)
                .map(|i| if (mask >> i) & 1 == 1 { 1.0 } else { -1.0 })
                .collect(),
        );
    }
    dirs.truncate(FLOW_RAYS);
    let mut m = vec![0.0; d];
    let mut b = |x: &[f64]| {
        basis.eval(x, &[], &mut m);
        m.iter().zip(c).map(|(mi, ci)| mi * ci).sum::<f64>()
    };
    let mut rows = vec![0.0f32; FLOW_RAYS * d];
    let mut l = vec![0.0; d];
    let mut scale = 0.0f64;
    for (k, dir) in dirs.iter().enumerate() {
        // How far the ray stays in the region.
        let mut reach = f64::INFINITY;
        for (normal, bound) in region {
            let nd: f64 = normal.iter().zip(dir).map(|(a, b)| a * b).sum();
            let nc: f64 = normal.iter().zip(&centre).map(|(a, b)| a * b).sum();
            if nd > 0.0 {
                reach = reach.min((bound - nc) / nd);
            }
        }
        if !(reach.is_finite() && reach > 0.0) {
            continue;
        }
        let at = |s: f64| -> Vec<f64> { centre.iter().zip(dir).map(|(c, v)| c + s * v).collect() };
        if b(&centre) > 0.0 {
            continue;
        }
        // The first sign change on a grid of 64 steps, then bisection.
        let steps = 64;
        let Some(j) = (1..=steps).find(|j| b(&at(reach * *j as f64 / steps as f64)) > 0.0) else {
            continue;
        };
        let (mut lo, mut hi) = (
            reach * (j - 1) as f64 / steps as f64,
            reach * j as f64 / steps as f64,
        );
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            if b(&at(mid)) > 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let x = at(0.5 * (lo + hi));
        lie.eval(&x, p, &mut l);
        if l.iter().any(|v| !v.is_finite()) {
            continue;
        }
        scale = scale.max(l.iter().zip(c).map(|(li, ci)| li * ci).sum::<f64>().abs());
        for (r, v) in rows[k * d..(k + 1) * d].iter_mut().zip(&l) {
            *r = *v as f32;
        }
    }
    (rows, scale.max(1e-12) as f32)
}

/// The mean of `max(0, B_pred(p)/s + margin)` over a batch's records and
/// their points (rows of monomial values, of [`box_points`] or of
/// [`flow_hinge_rows`]), with `B_pred` from the standardised outputs `out`.
fn init_hinge_loss(
    out: Tensor<2>,
    rows: &[&(Vec<f32>, f32)],
    y_mean: &[f64],
    y_std: &[f64],
    margin: f64,
    device: &Device,
) -> Tensor<1> {
    let b = rows.len();
    let d = y_mean.len();
    let k = rows[0].0.len() / d;
    let m: Vec<f32> = rows.iter().flat_map(|r| r.0.iter().copied()).collect();
    let m = Tensor::<3>::from_data(TensorData::new(m, [b, k, d]), device);
    let inv: Vec<f32> = rows.iter().map(|r| 1.0 / r.1).collect();
    let inv = Tensor::<2>::from_data(TensorData::new(inv, [b, 1]), device);
    let row = |v: &[f64]| {
        let v: Vec<f32> = v.iter().map(|x| *x as f32).collect();
        Tensor::<2>::from_data(TensorData::new(v, [1, d]), device)
    };
    let a = out.mul(row(y_std)).add(row(y_mean));
    let values: Tensor<2> = m
        .mul(a.unsqueeze_dim::<3>(1))
        .sum_dims_squeeze::<2, _>(&[2]);
    values.mul(inv).add_scalar(margin).clamp_min(0.0).mean()
}

fn sidecar(path: &Path) -> PathBuf {
    path.with_extension("json")
}

fn weights(path: &Path) -> PathBuf {
    path.with_extension("bpk")
}

/// Weights of ensemble member `k >= 1`: `PATH.m<k>.bpk`.
fn member_weights(path: &Path, k: usize) -> PathBuf {
    path.with_extension(format!("m{k}.bpk"))
}

impl MetaNet {
    /// Predicts coefficients for one instance's features.
    /// For an ensemble, the mean of its members' predictions.
    pub fn predict(&self, features: &[f64]) -> Vec<f64> {
        let m = &self.meta;
        let one =
            |dense: &[Dense], x_mean: &[f64], x_std: &[f64], y_mean: &[f64], y_std: &[f64]| {
                let x: Vec<f32> = features
                    .iter()
                    .enumerate()
                    .map(|(j, v)| ((v - x_mean[j]) / x_std[j]) as f32)
                    .collect();
                forward_dense(dense, &x)
                    .iter()
                    .enumerate()
                    .map(|(j, v)| *v as f64 * y_std[j] + y_mean[j])
                    .collect::<Vec<f64>>()
            };
        let mut sum = one(&self.dense, &m.x_mean, &m.x_std, &m.y_mean, &m.y_std);
        for ((_, dense), mm) in self.members.iter().zip(&m.members) {
            let p = one(dense, &mm.x_mean, &mm.x_std, &mm.y_mean, &mm.y_std);
            for (s, v) in sum.iter_mut().zip(p) {
                *s += v;
            }
        }
        let n = self.size() as f64;
        sum.iter().map(|v| v / n).collect()
    }

    /// Saves atomically: `PATH.bpk` (weights) and `PATH.json` (metadata),
    /// each written under a temporary name and renamed, metadata last.
    pub fn save(&self, path: &Path) -> Result<(), LearnError> {
        let (w, j) = (weights(path), sidecar(path));
        if let Some(parent) = w.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(LearnError::io("create", parent))?;
        }
        let put = |mlp: &Mlp, w: &Path| -> Result<(), LearnError> {
            let w_tmp = w.with_extension("tmp.bpk");
            mlp.clone().save_file(&w_tmp).map_err(|e| {
                LearnError::io("write", &w_tmp)(std::io::Error::other(format!("{e:?}")))
            })?;
            std::fs::rename(&w_tmp, w).map_err(LearnError::io("rename", w))
        };
        put(&self.mlp, &w)?;
        for (k, (mlp, _)) in self.members.iter().enumerate() {
            put(mlp, &member_weights(path, k + 1))?;
        }
        let j_tmp = j.with_extension("tmp.json");
        // The metadata always serializes: plain numbers, strings and lists.
        let text = serde_json::to_string_pretty(&self.meta).expect("metadata serializes");
        std::fs::write(&j_tmp, text).map_err(LearnError::io("write", &j_tmp))?;
        std::fs::rename(&j_tmp, &j).map_err(LearnError::io("rename", &j))
    }

    /// Loads a model saved by [`MetaNet::save`] for use with `problem`;
    /// a model trained for another template or system is an error.
    pub fn load(path: &Path, spec: &Spec, problem: &Problem) -> Result<MetaNet, LearnError> {
        let (w, j) = (weights(path), sidecar(path));
        let text = std::fs::read_to_string(&j).map_err(LearnError::io("read", &j))?;
        let meta: ModelMeta = serde_json::from_str(&text)
            .map_err(|e| LearnError::Model(format!("{}: not a reachbc model: {e}", j.display())))?;
        meta.check_shapes()
            .map_err(|m| LearnError::Model(format!("{}: damaged model: {m}", j.display())))?;
        let basis: Vec<String> = BarrierModel::build(spec, problem)
            .basis
            .iter()
            .map(|m| m.to_string())
            .collect();
        if meta.basis != basis {
            return Err(LearnError::Model(format!(
                "{}: the model was trained for template basis [{}], but problem `{}` has [{}]",
                j.display(),
                meta.basis.join(", "),
                problem.name,
                basis.join(", ")
            )));
        }
        if meta.fingerprint != fingerprint(spec, problem)
            || meta.features != feature_names(spec, problem)
        {
            return Err(LearnError::Model(format!(
                "{}: the model was trained for `{}`/`{}`, whose states, dynamics or inputs differ from this problem's",
                j.display(),
                meta.spec,
                meta.problem
            )));
        }
        if !w.exists() {
            return Err(LearnError::Model(format!(
                "{}: missing weights file",
                w.display()
            )));
        }
        let device = Device::flex();
        let get = |w: &Path| {
            Mlp::new(&meta.sizes, &device)
                .try_load_file(w)
                .map_err(|e| LearnError::Model(format!("{}: {e:?}", w.display())))
        };
        let mlp = get(&w)?;
        let mut members = Vec::new();
        for k in 1..=meta.members.len() {
            let w = member_weights(path, k);
            if !w.exists() {
                return Err(LearnError::Model(format!(
                    "{}: missing weights of ensemble member {k}",
                    w.display()
                )));
            }
            let m = get(&w)?;
            let d = dense_layers(&m);
            members.push((m, d));
        }
        let mut net = MetaNet::from_mlp(mlp, meta);
        net.members = members;
        Ok(net)
    }
}

pub use super::certify::CertifyPath;

/// The prediction `coefficients` with its constant term lowered so that
/// `B <= 0` holds, with a margin, at the vertices and centre of the initial
/// box `initial` (a prediction's typical miss: the data's certificates are
/// the tightest ones, whose level set touches X0). Beyond 8 dimensions only
/// the first 8 coordinates take both bounds (256 vertices), the others
/// their lower bound. A candidate only: the verifier decides. `None`
/// without a constant monomial.
pub fn fit_level(
    model: &BarrierModel,
    coefficients: &[f64],
    initial: &[(f64, f64)],
) -> Option<Vec<f64>> {
    let one = crate::symbolic::expr::int(1);
    let constant = model.basis.iter().position(|m| *m == one)?;
    let basis = crate::exec::function::Interpreter::new(&crate::exec::function::FunctionSpec {
        outputs: model.basis.clone(),
        x: model.states.clone(),
        p: vec![],
    })
    .ok()?;
    let n = initial.len();
    let mut points: Vec<Vec<f64>> = (0..1u64 << n.min(8))
        .map(|mask| {
            initial
                .iter()
                .enumerate()
                .map(|(i, &(lo, hi))| if (mask >> i) & 1 == 1 { hi } else { lo })
                .collect()
        })
        .collect();
    points.push(initial.iter().map(|&(lo, hi)| 0.5 * (lo + hi)).collect());
    let mut m = vec![0.0; model.basis.len()];
    let values: Vec<f64> = points
        .iter()
        .map(|x| {
            crate::exec::function::VectorFunction::eval(&basis, x, &[], &mut m);
            m.iter().zip(coefficients).map(|(mi, ai)| mi * ai).sum()
        })
        .collect();
    let high = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let low = values.iter().copied().fold(f64::INFINITY, f64::min);
    let spread = (high - low).max(1e-9 * coefficients[constant].abs().max(1e-12));
    let mut fitted = coefficients.to_vec();
    fitted[constant] -= high.max(0.0) + 0.05 * spread;
    fitted.iter().all(|v| v.is_finite()).then_some(fitted)
}

/// Width factors of the wider-box queries tried after a failed prediction
/// (chosen by measurement, docs/design.md).
pub const INFLATIONS: [f64; 2] = [1.3, 1.8];

/// `features` with every `width:` feature (X0's widths) scaled by `factor`.
pub fn inflated_features(features: &[f64], names: &[String], factor: f64) -> Vec<f64> {
    features
        .iter()
        .zip(names)
        .map(|(v, name)| {
            if name.starts_with("width:") {
                v * factor
            } else {
                *v
            }
        })
        .collect()
}

/// Per-stage times of one online certification (seconds).
#[derive(Clone, Debug, Default, Serialize)]
pub struct CertifyTimes {
    /// MetaNN inference.
    pub predict: f64,
    /// Simulation and working region.
    pub simulate: f64,
    /// Verification of the prediction.
    pub verify: f64,
    /// Repair, if any.
    pub repair: f64,
}

/// The result of an online certification.
pub struct Certified {
    /// Which path succeeded.
    pub path: CertifyPath,
    /// When the prediction was not proved: the first condition not proved
    /// on the last bloat value tried, and its verdict (`"init invalid"`).
    pub prediction_failure: Option<String>,
    /// The network's prediction (template coefficients), whichever path
    /// succeeded.
    pub prediction: Vec<f64>,
    /// The synthesis-like result (coefficients, region, bloat...).
    pub synthesis: synth::Synthesis,
    /// Stage times.
    pub times: CertifyTimes,
}

/// Online certification settings.
#[derive(Clone, Debug)]
pub struct CertifyOptions {
    /// Total budget (prediction, verification and repair).
    pub timeout: Duration,
    /// Conditions.
    pub mode: Mode,
    /// Bloat values tried for the prediction, then for repair.
    pub bloats: Vec<Bloat>,
    /// Simulation settings.
    pub simulation: crate::sim::simulate::Settings,
    /// Certify on this working region (the problem's declared one) instead
    /// of the bloated hull of the simulation.
    pub region: Option<crate::sim::region::WorkingRegion>,
}

impl CertifyOptions {
    /// The problem's own settings (mode, bloats, horizon, samples, seed)
    /// with a total budget; the problem needs a horizon.
    pub fn for_problem(
        problem: &Problem,
        timeout: Duration,
    ) -> Result<CertifyOptions, crate::ir::NoHorizon> {
        let mut simulation = crate::sim::simulate::Settings::new(problem.horizon_seconds()?);
        simulation.samples = problem.simulation.samples.unwrap_or(32);
        simulation.seed = problem.simulation.seed.unwrap_or(0);
        Ok(CertifyOptions {
            timeout,
            mode: problem.mode,
            bloats: crate::synth::bloats_of(problem),
            simulation,
            region: None,
        })
    }
}

/// Predicts, verifies on each bloat value, and repairs when needed. The
/// instance (`spec`, `problem`) has its initial box and inputs fixed.
pub fn certify(
    net: &MetaNet,
    spec: &Spec,
    problem: &Problem,
    features: &[f64],
    options: &CertifyOptions,
) -> Result<Certified, LearnError> {
    let compiled = crate::sim::simulate::CompiledField::new(
        spec,
        problem,
        crate::sim::simulate::Backend::Jit,
    )?;
    let field = crate::sim::integrate::Field::new(compiled.function.as_ref(), vec![]);
    certify_with(net, spec, problem, features, &field, options)
}

/// [`certify`] with the instance's closed-loop field already compiled, so
/// that a loop over many instances compiles once (see [`evaluate`]).
pub fn certify_with(
    net: &MetaNet,
    spec: &Spec,
    problem: &Problem,
    features: &[f64],
    field: &crate::sim::integrate::Field<'_>,
    options: &CertifyOptions,
) -> Result<Certified, LearnError> {
    // Long by design: the online path in order (predict, simulate, prove the prediction
    // and its variants, else repair), each stage timing into one `CertifyTimes`.
    let start = Instant::now();
    let mut times = CertifyTimes::default();
    let prediction = net.predict(features);
    times.predict = start.elapsed().as_secs_f64();
    if prediction.iter().any(|v| !v.is_finite()) {
        return Err(LearnError::Model(
            "the model predicted a non-finite coefficient".into(),
        ));
    }
    let t = Instant::now();
    let initial = crate::sim::simulate::initial_box(spec, problem)?;
    let sim = crate::sim::simulate::simulate_initial(
        field,
        spec,
        problem,
        &initial,
        &options.simulation,
    )?;
    times.simulate = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let model = crate::model::BarrierModel::build(spec, problem);
    // A declared region is used as it is (bloat 0: each bound an ulp out).
    let declared_bloats = [Bloat::Absolute(0.0)];
    let bloats: &[Bloat] = match &options.region {
        Some(_) => &declared_bloats,
        None => &options.bloats,
    };
    let region = |bloat: Bloat| match &options.region {
        Some(r) => r.bloated(bloat),
        None => sim.region.bloated(bloat),
    };
    let variants = |prediction: &[f64], report: &verify::Report| -> Vec<Vec<f64>> {
        let mut out = Vec::new();
        // The prediction's level set misses part of X0: try the same shape
        // at the level that covers X0's samples.
        if first_failure(report).as_deref() == Some("init invalid")
            && let Some(fitted) = fit_level(&model, prediction, &initial)
        {
            out.push(fitted);
        }
        // A certificate for a wider X0 also covers this one if its
        // conditions hold here: query the network for wider boxes, at the
        // fitted level.
        for factor in INFLATIONS {
            let wider = net.predict(&inflated_features(features, &net.meta.features, factor));
            out.extend(fit_level(&model, &wider, &initial));
        }
        out
    };
    let policy = CertifyPolicy {
        bloats,
        region: &region,
        mode: options.mode,
        check_timeout: Duration::from_millis(500),
        deadline: start + options.timeout,
        variants: &variants,
        atoms: None,
    };
    let prediction_failure = match prove_prediction(spec, problem, &model, &prediction, &policy) {
        Ok(p) => {
            times.verify = t.elapsed().as_secs_f64();
            let synthesis = synth::Synthesis {
                certified: true,
                coefficients: p.coefficients,
                bloat: p.bloat,
                region: p.region,
                iterations: 0,
                seeded: true,
                stages: synth::StageTimes {
                    simulate: times.simulate,
                    learn: 0.0,
                    verify: times.verify,
                },
                seconds: start.elapsed().as_secs_f64(),
                simulation: sim,
                report: Some(p.report),
                failure: None,
                simulation_rules_out: false,
                no_bounded_invariant: false,
                basis: model.basis.clone(),
                learner: None,
                on_declared_set: false,
            };
            return Ok(Certified {
                path: p.path,
                prediction_failure: p.prediction_failure,
                prediction,
                synthesis,
                times,
            });
        }
        Err(not) => not.prediction_failure,
    };
    times.verify = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let left = (start + options.timeout).saturating_duration_since(Instant::now());
    let so = SynthOptions {
        seed_coefficients: Some(prediction.clone()),
        ..SynthOptions::new(
            left.max(Duration::from_millis(1)),
            options.mode,
            options.bloats.clone(),
            options.simulation.clone(),
        )
    };
    let synthesis = match &options.region {
        Some(r) => synth::synthesize_with_in(spec, problem, field, r.clone(), &so)?,
        None => synth::synthesize_with(spec, problem, field, &so)?,
    };
    times.repair = t.elapsed().as_secs_f64();
    let path = if synthesis.certified {
        CertifyPath::Repaired
    } else {
        CertifyPath::Failed
    };
    Ok(Certified {
        path,
        prediction_failure,
        prediction,
        synthesis,
        times,
    })
}

/// Evaluation figures.
#[derive(Clone, Debug, Serialize)]
pub struct Evaluation {
    /// Test instances.
    pub tests: usize,
    /// Fraction whose prediction verified as is.
    pub first_shot_valid: f64,
    /// Fraction whose prediction or one of its fitted variants
    /// ([`CertifyPath::Fitted`]) verified: no search involved.
    pub valid_without_search: f64,
    /// Fraction certified within the budget (prediction or repair).
    pub valid_after_repair: f64,
    /// Median milliseconds of predict + verify (first-shot path).
    pub median_ms: f64,
    /// 99th percentile of predict + verify.
    pub p99_ms: f64,
    /// Median milliseconds including simulation.
    pub median_with_simulation_ms: f64,
    /// The longest instance, from prediction to the end of any repair, in
    /// milliseconds: the per-instance budget bounds it.
    pub max_instance_ms: f64,
    /// Failed predictions by the first condition not proved and its
    /// verdict (see [`Certified::prediction_failure`]).
    pub first_shot_failures: std::collections::BTreeMap<String, usize>,
    /// The instances whose prediction failed, in test order: the features
    /// (by name) and the first condition not proved.
    pub failed_instances: Vec<FailedInstance>,
}

/// One test instance whose prediction was not proved as is.
#[derive(Clone, Debug, Serialize)]
pub struct FailedInstance {
    /// Test number (from 0).
    pub test: usize,
    /// The MetaNN features, by name.
    pub features: std::collections::BTreeMap<String, f64>,
    /// The first condition not proved, with its verdict.
    pub failure: String,
    /// How it was certified in the end.
    pub path: CertifyPath,
    /// The prediction that was not proved (template coefficients).
    pub prediction: Vec<f64>,
}

/// Certifies `tests` fresh random instances of the problem's family.
pub fn evaluate(
    net: &MetaNet,
    spec: &Spec,
    problem: &Problem,
    tests: usize,
    seed: u64,
    options: &CertifyOptions,
) -> Result<Evaluation, LearnError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // The family's field, compiled once: held inputs are its arguments.
    let compiled = crate::sim::simulate::CompiledField::new(
        spec,
        problem,
        crate::sim::simulate::Backend::Jit,
    )?;
    let (mut first, mut fitted, mut after) = (0usize, 0usize, 0usize);
    let mut pv = Vec::new();
    let mut with_sim = Vec::new();
    let mut failures = std::collections::BTreeMap::new();
    let mut failed_instances = Vec::new();
    let mut max_instance_ms = 0.0;
    for test in 0..tests {
        let point = crate::learn::dataset::random_point(spec, problem, &mut rng)?;
        let (ispec, iproblem) = Instance::of(spec, problem)
            .with_initial(&point.initial)
            .with_inputs(&point.inputs)
            .into_parts();
        let f = features(&point.initial, &point.inputs, &net.meta.features);
        let mut o = options.clone();
        o.simulation.seed = rng.random();
        let p: Vec<f64> = compiled
            .inputs
            .iter()
            .map(|name| {
                point
                    .inputs
                    .iter()
                    .find(|(n, _)| n == name)
                    .map(|(_, v)| to_f64(v))
                    .ok_or_else(|| {
                        LearnError::Invalid(format!("the family gives no value for input `{name}`"))
                    })
            })
            .collect::<Result<_, _>>()?;
        let field = crate::sim::integrate::Field::new(compiled.function.as_ref(), p);
        let started = std::time::Instant::now();
        let c = certify_with(net, &ispec, &iproblem, &f, &field, &o)?;
        max_instance_ms = f64::max(max_instance_ms, 1e3 * started.elapsed().as_secs_f64());
        if let Some(why) = &c.prediction_failure {
            *failures.entry(why.clone()).or_insert(0) += 1;
            failed_instances.push(FailedInstance {
                test,
                features: net
                    .meta
                    .features
                    .iter()
                    .cloned()
                    .zip(f.iter().copied())
                    .collect(),
                failure: why.clone(),
                path: c.path,
                prediction: c.prediction.clone(),
            });
        }
        match c.path {
            CertifyPath::Predicted => {
                first += 1;
                after += 1;
            }
            CertifyPath::Fitted => {
                fitted += 1;
                after += 1;
            }
            CertifyPath::Repaired => after += 1,
            CertifyPath::Failed => {}
        }
        pv.push(1e3 * (c.times.predict + c.times.verify));
        with_sim.push(1e3 * (c.times.predict + c.times.simulate + c.times.verify));
    }
    let (pv, with_sim) = (crate::stats::sorted(pv), crate::stats::sorted(with_sim));
    let q = |v: &[f64], p: f64| crate::stats::quantile(v, p);
    Ok(Evaluation {
        tests,
        first_shot_valid: first as f64 / tests as f64,
        valid_without_search: (first + fitted) as f64 / tests as f64,
        valid_after_repair: after as f64 / tests as f64,
        median_ms: q(&pv, 0.5),
        p99_ms: q(&pv, 0.99),
        median_with_simulation_ms: q(&with_sim, 0.5),
        max_instance_ms,
        first_shot_failures: failures,
        failed_instances,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wider_queries_scale_only_the_widths() {
        let names: Vec<String> = ["center:x", "width:x", "width:y", "input:v"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let f = [0.5, 0.2, 0.4, 3.0];
        assert_eq!(
            inflated_features(&f, &names, 1.5),
            vec![0.5, 0.2 * 1.5, 0.4 * 1.5, 3.0]
        );
    }

    #[test]
    fn plain_layers_match_the_burn_forward_pass() {
        let device = Device::flex();
        let mlp = Mlp::new(&[4, 16, 16, 3], &device);
        let net = MetaNet::from_mlp(
            mlp.clone(),
            ModelMeta {
                spec: String::new(),
                problem: String::new(),
                fingerprint: String::new(),
                basis: vec![],
                features: vec![],
                sizes: vec![4, 16, 16, 3],
                x_mean: vec![0.0; 4],
                x_std: vec![1.0; 4],
                y_mean: vec![0.0; 3],
                y_std: vec![1.0; 3],
                epochs: 0,
                train_loss: 0.0,
                val_loss: 0.0,
                members: vec![],
            },
        );
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..50 {
            let x: Vec<f32> = (0..4).map(|_| rng.random_range(-3.0..3.0)).collect();
            let t = Tensor::<2>::from_data(TensorData::new(x.clone(), [1, 4]), &device);
            let want: Vec<f32> = mlp.forward(t).into_data().try_to_vec::<f32>().unwrap();
            let got = forward_dense(&net.dense, &x);
            for (g, w) in got.iter().zip(&want) {
                assert!(
                    (g - w).abs() <= 1e-5 * (1.0 + w.abs()),
                    "{got:?} vs {want:?}"
                );
            }
        }
    }

    #[test]
    fn an_ensemble_predicts_the_mean_of_its_members() {
        let device = Device::flex();
        let meta = |shift: f64| ModelMeta {
            spec: String::new(),
            problem: String::new(),
            fingerprint: String::new(),
            basis: vec!["1".into(), "x".into()],
            features: vec!["center:x".into(), "width:x".into()],
            sizes: vec![2, 8, 2],
            x_mean: vec![shift, 0.0],
            x_std: vec![1.0, 2.0],
            y_mean: vec![0.0, shift],
            y_std: vec![1.0, 3.0],
            epochs: 0,
            train_loss: 0.0,
            val_loss: 0.0,
            members: vec![],
        };
        let nets: Vec<MetaNet> = (0..3)
            .map(|k| MetaNet::from_mlp(Mlp::new(&[2, 8, 2], &device), meta(k as f64)))
            .collect();
        let f = [0.3, 0.7];
        let each: Vec<Vec<f64>> = nets.iter().map(|n| n.predict(&f)).collect();
        let ens = MetaNet::ensemble(nets, &[1, 2, 3]).unwrap();
        assert_eq!(ens.size(), 3);
        assert_eq!(ens.meta.members.len(), 2);
        assert_eq!(ens.meta.members[1].seed, 3);
        let got = ens.predict(&f);
        for j in 0..2 {
            let want = (each[0][j] + each[1][j] + each[2][j]) / 3.0;
            assert!((got[j] - want).abs() < 1e-12, "{got:?} vs {each:?}");
        }
        // Members must agree on their layers.
        let a = MetaNet::from_mlp(Mlp::new(&[2, 8, 2], &device), meta(0.0));
        let mut m = meta(0.0);
        m.sizes = vec![2, 4, 2];
        let b = MetaNet::from_mlp(Mlp::new(&[2, 4, 2], &device), m);
        assert!(MetaNet::ensemble(vec![a, b], &[0, 1]).is_err());
    }

    /// The linear_complex spec with its Lyapunov certificate
    /// `3.5x² + 5xy + 15y² - 1.75` (dB/dt = -(x² + y²)), in basis order.
    fn spiral() -> (Spec, Problem, Vec<f64>) {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/spec/linear_complex.yaml"
        ))
        .unwrap();
        let spec = crate::front::parse_spec(&text, "linear_complex.yaml").unwrap();
        let problem = spec.problem("reach").unwrap().clone();
        let model = BarrierModel::build(&spec, &problem);
        let names: Vec<String> = model.basis.iter().map(|m| m.to_string()).collect();
        assert_eq!(names, ["1", "x", "y", "x^2", "x*y", "y^2"]);
        (spec, problem, vec![-1.75, 0.0, 0.0, 3.5, 5.0, 15.0])
    }

    fn interpreter(
        outputs: Vec<crate::symbolic::expr::Expr>,
        model: &BarrierModel,
    ) -> crate::exec::function::Interpreter {
        crate::exec::function::Interpreter::new(&crate::exec::function::FunctionSpec {
            outputs,
            x: model.states.clone(),
            p: vec![],
        })
        .unwrap()
    }

    #[test]
    fn the_init_hinge_is_zero_with_margin_and_positive_without() {
        let (spec, problem, c) = spiral();
        let model = BarrierModel::build(&spec, &problem);
        let basis = interpreter(model.basis.clone(), &model);
        let initial = [(0.4, 0.6), (-0.1, 0.1)];
        let rows = init_hinge_rows(&basis, &initial, &c);
        assert_eq!(rows.0.len(), 5 * 6); // 4 vertices and the centre
        let device = Device::flex();
        // Outputs standardised with mean 0 and std 1: the coefficients as is.
        let loss = |c: &[f64], margin: f64| {
            let out = Tensor::<2>::from_data(
                TensorData::new(c.iter().map(|v| *v as f32).collect::<Vec<_>>(), [1, 6]),
                &device,
            );
            scalar(init_hinge_loss(
                out,
                &[&rows],
                &[0.0; 6],
                &[1.0; 6],
                margin,
                &device,
            ))
        };
        // On X0's vertices and centre B is at most -0.04 (at (0.6, 0.1)) and
        // the scale, the largest |B|, is 1.24 (at (0.4, -0.1)): a relative
        // margin of 0.032. No hinge at 2%; one point charged at 5%.
        assert_eq!(loss(&c, 0.02), 0.0);
        let want = (0.05 - 0.04 / 1.24) / 5.0;
        assert!((loss(&c, 0.05) - want).abs() < 1e-5, "{}", loss(&c, 0.05));
        // Raising the level by 1.5 puts the far vertices above zero.
        let mut up = c.clone();
        up[0] += 1.5;
        assert!(loss(&up, 0.05) > 0.1);
    }

    #[test]
    fn flow_hinge_points_lie_on_the_zero_set_where_the_flow_enters() {
        let (spec, problem, c) = spiral();
        let model = BarrierModel::build(&spec, &problem);
        let basis = interpreter(model.basis.clone(), &model);
        let lie = interpreter(model.lie_basis.clone(), &model);
        let initial = [(0.4, 0.6), (-0.1, 0.1)];
        // A box region [-3, 3]^2 contains the whole level set {B = 0}.
        let region: Vec<(Vec<f64>, f64)> = vec![
            (vec![1.0, 0.0], 3.0),
            (vec![-1.0, 0.0], 3.0),
            (vec![0.0, 1.0], 3.0),
            (vec![0.0, -1.0], 3.0),
        ];
        let (rows, scale) = flow_hinge_rows(&basis, &lie, &[], &initial, &region, &c);
        let d = c.len();
        // 2 dimensions: 4 axis rays and 4 diagonals, each with a zero.
        let values: Vec<f64> = rows
            .chunks(d)
            .filter(|r| r.iter().any(|v| *v != 0.0))
            .map(|r| r.iter().zip(&c).map(|(l, a)| *l as f64 * a).sum())
            .collect();
        assert_eq!(values.len(), 8);
        // dB/dt = -(x^2 + y^2) < 0 there, and the scale is the largest |dB/dt|.
        assert!(values.iter().all(|v| *v < 0.0), "{values:?}");
        let top = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!((top - scale as f64).abs() <= 1e-4 * top);
        // A region that stops short of the level set gives no rows (along
        // the axes B = 0 at |x| = 0.71 and |y| = 0.34, along the diagonals
        // at 0.27 and 0.36 from the origin).
        let small: Vec<(Vec<f64>, f64)> = region.iter().map(|(n, _)| (n.clone(), 0.25)).collect();
        let centred = [(-0.05, 0.05), (-0.05, 0.05)];
        let (rows, _) = flow_hinge_rows(&basis, &lie, &[], &centred, &small, &c);
        assert!(rows.iter().all(|v| *v == 0.0));
    }
}
