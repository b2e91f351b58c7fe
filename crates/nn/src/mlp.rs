//! Fully connected network: ReLU hidden layers, linear output, as the
//! original's `mlp_model` built from TF1 `layers.fully_connected`.
//!
//! All parameters live in one flat vector (per layer: weights, then biases),
//! so Adam, clipping and soft updates are single passes over slices and a
//! gradient vector has exactly the same layout as the parameters.

use std::ops::Range;

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::LearnError;
use crate::linalg::{self, MatMut, MatRef};

#[derive(Clone, Copy, Debug, PartialEq)]
struct Layer {
    fan_in: usize,
    fan_out: usize,
    w: usize,
    b: usize,
}

impl Layer {
    fn w_range(&self) -> Range<usize> {
        self.w..self.w + self.fan_in * self.fan_out
    }
    fn b_range(&self) -> Range<usize> {
        self.b..self.b + self.fan_out
    }
}

/// A dense network with sizes `[in, hidden.., out]`.
///
/// Layer `l`'s weight is stored column-major as `fan_out x fan_in`, which is
/// byte-for-byte TF's row-major `[fan_in, fan_out]` kernel: that is the shape
/// the named tensors report, so `y = x · W + b` as in the original.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "MlpData", into = "MlpData")]
pub struct Mlp {
    sizes: Vec<usize>,
    params: Vec<f32>,
    layers: Vec<Layer>,
}

#[derive(Serialize, Deserialize)]
struct MlpData {
    sizes: Vec<usize>,
    params: Vec<f32>,
}

impl From<Mlp> for MlpData {
    fn from(m: Mlp) -> Self {
        MlpData {
            sizes: m.sizes,
            params: m.params,
        }
    }
}

impl TryFrom<MlpData> for Mlp {
    type Error = LearnError;
    fn try_from(d: MlpData) -> Result<Self, LearnError> {
        // Checked before allocating: the sizes come from a file.
        let want = Mlp::param_count(&d.sizes);
        if want != Some(d.params.len()) {
            return Err(LearnError::Checkpoint(format!(
                "network with sizes {:?} needs {} parameters, the checkpoint has {}",
                d.sizes,
                want.map_or("more".to_string(), |n| n.to_string()),
                d.params.len()
            )));
        }
        let mut m = Mlp::zeros(&d.sizes).map_err(|e| LearnError::Checkpoint(e.to_string()))?;
        if let Some(i) = d.params.iter().position(|v| !v.is_finite()) {
            return Err(LearnError::Checkpoint(format!(
                "parameter {i} of the network with sizes {:?} is {}; the checkpoint is corrupt or training diverged",
                d.sizes, d.params[i]
            )));
        }
        m.params = d.params;
        Ok(m)
    }
}

/// A named, shaped, read-only view of one parameter tensor.
#[derive(Clone, Debug, PartialEq)]
pub struct TensorRef<'a> {
    /// `fc{l}.weight` or `fc{l}.bias`.
    pub name: String,
    /// Row-major shape: `[fan_in, fan_out]` for weights, `[fan_out]` for biases.
    pub shape: Vec<usize>,
    /// The values in row-major order of `shape`.
    pub data: &'a [f32],
}

/// A named, shaped, mutable view of one parameter tensor.
#[derive(Debug, PartialEq)]
pub struct TensorMut<'a> {
    /// `fc{l}.weight` or `fc{l}.bias`.
    pub name: String,
    /// Row-major shape: `[fan_in, fan_out]` for weights, `[fan_out]` for biases.
    pub shape: Vec<usize>,
    /// The values in row-major order of `shape`.
    pub data: &'a mut [f32],
}

impl Mlp {
    /// All-zero network; the sizes must be at least `[in, out]`, all positive.
    pub fn zeros(sizes: &[usize]) -> Result<Self, LearnError> {
        if sizes.len() < 2 {
            return Err(LearnError::Config(format!(
                "a network needs at least an input and an output size, got {sizes:?}"
            )));
        }
        if sizes.contains(&0) {
            return Err(LearnError::Config(format!(
                "every layer size must be positive, got {sizes:?}"
            )));
        }
        let count = Self::param_count(sizes).ok_or_else(|| {
            LearnError::Config(format!(
                "a network of sizes {sizes:?} has more parameters than this machine can address"
            ))
        })?;
        let mut layers = Vec::with_capacity(sizes.len() - 1);
        let mut off = 0;
        for win in sizes.windows(2) {
            let (fan_in, fan_out) = (win[0], win[1]);
            layers.push(Layer {
                fan_in,
                fan_out,
                w: off,
                b: off + fan_in * fan_out,
            });
            off += fan_in * fan_out + fan_out;
        }
        debug_assert_eq!(off, count);
        Ok(Self {
            sizes: sizes.to_vec(),
            params: vec![0.0; count],
            layers,
        })
    }

    /// Parameters of a network of `sizes` (per layer `fan_in * fan_out + fan_out`), or
    /// `None` when that overflows.
    pub fn param_count(sizes: &[usize]) -> Option<usize> {
        sizes.windows(2).try_fold(0usize, |n, w| {
            n.checked_add(w[0].checked_mul(w[1])?.checked_add(w[1])?)
        })
    }

    /// Network initialised as TF1 `fully_connected`: Glorot-uniform weights, zero biases.
    pub fn new(sizes: &[usize], rng: &mut impl Rng) -> Result<Self, LearnError> {
        let mut m = Self::zeros(sizes)?;
        for l in 0..m.layers.len() {
            let layer = m.layers[l];
            let limit = (6.0 / (layer.fan_in + layer.fan_out) as f64).sqrt() as f32;
            for w in &mut m.params[layer.w_range()] {
                *w = rng.random_range(-limit..limit);
            }
        }
        Ok(m)
    }

    /// Layer sizes `[in, hidden.., out]`.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// Number of input features.
    pub fn input_dim(&self) -> usize {
        self.sizes[0]
    }

    /// Number of outputs.
    pub fn output_dim(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// Number of weight layers.
    pub fn num_layers(&self) -> usize {
        self.layers.len()
    }

    /// All parameters, flat (per layer: weights column-major `fan_out x fan_in`, then biases).
    pub fn params(&self) -> &[f32] {
        &self.params
    }

    /// All parameters, flat and mutable.
    pub fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }

    /// Number of parameters (the length a gradient vector must have).
    pub fn num_params(&self) -> usize {
        self.params.len()
    }

    /// Ranges of each tensor in the flat vector, in order w0, b0, w1, b1, ...
    pub fn tensor_ranges(&self) -> impl Iterator<Item = Range<usize>> + '_ {
        self.layers.iter().flat_map(|l| [l.w_range(), l.b_range()])
    }

    /// Layer `l`'s weight matrix (fan_out x fan_in).
    pub fn weight(&self, l: usize) -> MatRef<'_> {
        let layer = &self.layers[l];
        MatRef::from_parts(
            &self.params[layer.w_range()],
            layer.fan_out,
            layer.fan_in,
            layer.fan_out,
        )
    }

    fn bias(&self, l: usize) -> &[f32] {
        &self.params[self.layers[l].b_range()]
    }

    fn tensor_meta(&self) -> impl Iterator<Item = (String, Vec<usize>, Range<usize>)> + '_ {
        self.layers.iter().enumerate().flat_map(|(i, l)| {
            [
                (
                    format!("fc{i}.weight"),
                    vec![l.fan_in, l.fan_out],
                    l.w_range(),
                ),
                (format!("fc{i}.bias"), vec![l.fan_out], l.b_range()),
            ]
        })
    }

    /// Names of all tensors in order.
    pub fn tensor_names(&self) -> Vec<String> {
        self.tensor_meta().map(|(n, _, _)| n).collect()
    }

    /// All tensors as named, shaped read-only views (for safetensors, messages, checkpoints).
    pub fn tensors(&self) -> Vec<TensorRef<'_>> {
        self.tensor_meta()
            .map(|(name, shape, r)| TensorRef {
                name,
                shape,
                data: &self.params[r],
            })
            .collect()
    }

    /// All tensors as named, shaped mutable views.
    pub fn tensors_mut(&mut self) -> Vec<TensorMut<'_>> {
        let meta: Vec<_> = self.tensor_meta().collect();
        let mut rest: &mut [f32] = &mut self.params;
        let mut out = Vec::with_capacity(meta.len());
        for (name, shape, r) in meta {
            let (head, tail) = std::mem::take(&mut rest).split_at_mut(r.len());
            out.push(TensorMut {
                name,
                shape,
                data: head,
            });
            rest = tail;
        }
        out
    }

    /// Overwrites one tensor; the name must exist and the shape must match exactly.
    pub fn set_tensor(
        &mut self,
        name: &str,
        shape: &[usize],
        data: &[f32],
    ) -> Result<(), LearnError> {
        let Some((_, want, r)) = self.tensor_meta().find(|(n, _, _)| n == name) else {
            return Err(LearnError::Shape(format!(
                "no tensor named {name:?}; this network has {:?}",
                self.tensor_names()
            )));
        };
        if want != shape {
            return Err(LearnError::Shape(format!(
                "tensor {name:?} has shape {want:?} but the weights given have shape {shape:?}"
            )));
        }
        if data.len() != r.len() {
            return Err(LearnError::Shape(format!(
                "tensor {name:?} of shape {shape:?} needs {} values, {} were given",
                r.len(),
                data.len()
            )));
        }
        if let Some(i) = data.iter().position(|v| !v.is_finite()) {
            return Err(LearnError::Input(format!(
                "value {i} for tensor {name:?} is {}; weights must be finite",
                data[i]
            )));
        }
        self.params[r].copy_from_slice(data);
        Ok(())
    }

    /// Copies all weights from a network of identical sizes.
    pub fn copy_from(&mut self, other: &Mlp) -> Result<(), LearnError> {
        if self.sizes != other.sizes {
            return Err(LearnError::Shape(format!(
                "cannot load weights of a network with sizes {:?} into one with sizes {:?}",
                other.sizes, self.sizes
            )));
        }
        self.params.copy_from_slice(&other.params);
        Ok(())
    }

    fn check_input(&self, input: &MatRef<'_>, ws: &MlpWorkspace) -> Result<(), LearnError> {
        if input.rows() != self.input_dim() {
            return Err(LearnError::Shape(format!(
                "network input has {} rows but the network takes {} features",
                input.rows(),
                self.input_dim()
            )));
        }
        if input.cols() > ws.capacity {
            return Err(LearnError::Shape(format!(
                "batch of {} samples exceeds the workspace capacity {}; build a larger MlpWorkspace",
                input.cols(),
                ws.capacity
            )));
        }
        if !ws.fits(self) {
            return Err(LearnError::Shape(format!(
                "workspace was built for layer outputs {:?}, the network has sizes {:?}",
                ws.outs, self.sizes
            )));
        }
        Ok(())
    }

    /// Forward pass over a batch (one sample per column); the result is `ws.output()`.
    pub fn forward(&self, input: MatRef<'_>, ws: &mut MlpWorkspace) -> Result<(), LearnError> {
        self.check_input(&input, ws)?;
        self.forward_unchecked(input, ws);
        Ok(())
    }

    pub fn forward_unchecked(&self, input: MatRef<'_>, ws: &mut MlpWorkspace) {
        debug_assert!(self.check_input(&input, ws).is_ok());
        let n = input.cols();
        ws.batch = n;
        let last = self.layers.len() - 1;
        for l in 0..self.layers.len() {
            let fan_out = self.layers[l].fan_out;
            let (done, rest) = ws.acts.split_at_mut(l);
            let x = if l == 0 {
                input
            } else {
                MatRef::from_parts(
                    &done[l - 1][..],
                    self.layers[l].fan_in,
                    n,
                    self.layers[l].fan_in,
                )
            };
            let out = MatMut::from_parts(&mut rest[0][..fan_out * n], fan_out, n, fan_out);
            if l < last {
                linalg::affine_relu(self.weight(l), self.bias(l), x, out, &mut ws.scratch);
            } else {
                linalg::affine(self.weight(l), self.bias(l), x, out, &mut ws.scratch);
            }
        }
    }

    /// Backward pass for the batch of the last `forward`, starting from the
    /// gradient the caller wrote into `ws.output_grad_mut()`.
    ///
    /// `grads` (length `num_params()`) is overwritten with the parameter
    /// gradient; `input_grad = Some((first_row, out))` writes the gradient with
    /// respect to input rows `first_row..first_row + out.rows()` into `out`.
    /// Must be given the same `input` as the forward pass.
    pub fn backward(
        &self,
        input: MatRef<'_>,
        ws: &mut MlpWorkspace,
        grads: Option<&mut [f32]>,
        input_grad: Option<(usize, MatMut<'_>)>,
    ) -> Result<(), LearnError> {
        self.check_input(&input, ws)?;
        if input.cols() != ws.batch {
            return Err(LearnError::Shape(format!(
                "backward got {} samples but the last forward pass had {}",
                input.cols(),
                ws.batch
            )));
        }
        if let Some(g) = grads.as_deref().filter(|g| g.len() != self.num_params()) {
            return Err(LearnError::Shape(format!(
                "gradient buffer has {} values, the network has {} parameters",
                g.len(),
                self.num_params()
            )));
        }
        if let Some((r0, out)) = input_grad
            .as_ref()
            .filter(|(r0, out)| r0 + out.rows() > self.input_dim() || out.cols() != ws.batch)
        {
            return Err(LearnError::Shape(format!(
                "input-gradient block of rows {r0}..{} x {} columns does not fit an input of {} rows x {} samples",
                r0 + out.rows(),
                out.cols(),
                self.input_dim(),
                ws.batch
            )));
        }
        self.backward_unchecked(input, ws, grads, input_grad);
        Ok(())
    }

    pub fn backward_unchecked(
        &self,
        input: MatRef<'_>,
        ws: &mut MlpWorkspace,
        mut grads: Option<&mut [f32]>,
        input_grad: Option<(usize, MatMut<'_>)>,
    ) {
        let n = ws.batch;
        debug_assert_eq!(input.cols(), n);
        for l in (0..self.layers.len()).rev() {
            let layer = self.layers[l];
            let (lower, upper) = ws.deltas.split_at_mut(l);
            let dz = MatRef::from_parts(
                &upper[0][..layer.fan_out * n],
                layer.fan_out,
                n,
                layer.fan_out,
            );
            let x = if l == 0 {
                input
            } else {
                MatRef::from_parts(
                    &ws.acts[l - 1][..layer.fan_in * n],
                    layer.fan_in,
                    n,
                    layer.fan_in,
                )
            };
            if let Some(g) = grads.as_deref_mut() {
                let (dw, db) = g[layer.w..layer.b + layer.fan_out].split_at_mut(layer.b - layer.w);
                linalg::grad_weights(
                    dz,
                    x,
                    MatMut::from_parts(dw, layer.fan_out, layer.fan_in, layer.fan_out),
                    db,
                    &mut ws.scratch,
                );
            }
            if l > 0 {
                let dx = &mut lower[l - 1][..layer.fan_in * n];
                linalg::grad_input(
                    self.weight(l),
                    dz,
                    MatMut::from_parts(dx, layer.fan_in, n, layer.fan_in),
                    &mut ws.scratch,
                );
                // ReLU passes gradient only where its output was positive.
                // Written as a select, not a conditional store: half the
                // units are off at random, so a branch mispredicts constantly.
                for (d, &a) in dx.iter_mut().zip(&ws.acts[l - 1][..layer.fan_in * n]) {
                    *d = if a > 0.0 { *d } else { 0.0 };
                }
            }
        }
        if let Some((r0, out)) = input_grad {
            let layer = self.layers[0];
            let rows = out.rows();
            // Columns r0.. of W0 are the weights reading input rows r0..; they are contiguous.
            let w = MatRef::from_parts(
                &self.params[layer.w + r0 * layer.fan_out..layer.w + (r0 + rows) * layer.fan_out],
                layer.fan_out,
                rows,
                layer.fan_out,
            );
            let dz = MatRef::from_parts(
                &ws.deltas[0][..layer.fan_out * n],
                layer.fan_out,
                n,
                layer.fan_out,
            );
            linalg::grad_input(w, dz, out, &mut ws.scratch);
        }
    }
}

/// Preallocated activations and gradients for forward/backward passes of up
/// to `capacity` samples; built once, reused every update.
#[derive(Clone, Debug)]
pub struct MlpWorkspace {
    capacity: usize,
    batch: usize,
    outs: Vec<usize>,
    acts: Vec<Vec<f32>>,
    deltas: Vec<Vec<f32>>,
    scratch: Vec<f32>,
}

impl MlpWorkspace {
    /// Workspace for `net` and batches of up to `capacity` samples.
    pub fn new(net: &Mlp, capacity: usize) -> Self {
        Self::for_nets(&[net], capacity)
    }

    /// One workspace shared by networks whose layer outputs agree (inputs may
    /// differ): e.g. all actors, or all critics.
    pub fn for_nets(nets: &[&Mlp], capacity: usize) -> Self {
        let outs: Vec<usize> = nets[0].sizes[1..].to_vec();
        debug_assert!(nets.iter().all(|n| n.sizes[1..] == outs[..]));
        let scratch = nets
            .iter()
            .flat_map(|n| {
                n.layers
                    .iter()
                    .map(|l| linalg::scratch_len(l.fan_out, l.fan_in))
            })
            .max()
            .unwrap_or(0);
        Self {
            capacity,
            batch: 0,
            acts: outs.iter().map(|&o| vec![0.0; o * capacity]).collect(),
            deltas: outs.iter().map(|&o| vec![0.0; o * capacity]).collect(),
            outs,
            scratch: vec![0.0; scratch],
        }
    }

    /// Whether this workspace can serve `net`.
    pub fn fits(&self, net: &Mlp) -> bool {
        net.sizes[1..] == self.outs[..]
            && net
                .layers
                .iter()
                .all(|l| linalg::scratch_len(l.fan_out, l.fan_in) <= self.scratch.len())
    }

    /// Largest batch this workspace holds.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Samples in the last forward pass.
    pub fn batch(&self) -> usize {
        self.batch
    }

    /// Network output of the last forward pass (out x batch).
    pub fn output(&self) -> MatRef<'_> {
        let o = self.outs[self.outs.len() - 1];
        MatRef::from_parts(
            &self.acts[self.acts.len() - 1][..o * self.batch],
            o,
            self.batch,
            o,
        )
    }

    /// Output of layer `l` (after ReLU for hidden layers) of the last forward pass.
    pub fn activation(&self, l: usize) -> MatRef<'_> {
        let o = self.outs[l];
        MatRef::from_parts(&self.acts[l][..o * self.batch], o, self.batch, o)
    }

    /// Where the caller writes dLoss/dOutput (out x batch) before `backward`.
    pub fn output_grad_mut(&mut self) -> MatMut<'_> {
        let o = self.outs[self.outs.len() - 1];
        let last = self.deltas.len() - 1;
        MatMut::from_parts(&mut self.deltas[last][..o * self.batch], o, self.batch, o)
    }

    /// Output of the last forward pass and the output-gradient buffer together,
    /// so a loss can read one while writing the other.
    pub fn output_and_grad(&mut self) -> (MatRef<'_>, MatMut<'_>) {
        let o = self.outs[self.outs.len() - 1];
        let last = self.acts.len() - 1;
        let n = self.batch;
        (
            MatRef::from_parts(&self.acts[last][..o * n], o, n, o),
            MatMut::from_parts(&mut self.deltas[last][..o * n], o, n, o),
        )
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::gradcheck::{forward_f64, grad_close};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn check_mlp(sizes: &[usize], batch: usize, seed: u64) -> Result<(), String> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut net = Mlp::new(sizes, &mut rng).unwrap();
        // Non-zero biases so the bias gradients are exercised at a generic point.
        for r in net.tensor_ranges().skip(1).step_by(2).collect::<Vec<_>>() {
            for v in &mut net.params[r] {
                *v = rng.random_range(-0.3..0.3);
            }
        }
        let (din, dout) = (net.input_dim(), net.output_dim());
        let x: Vec<f32> = (0..din * batch)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let c: Vec<f32> = (0..dout * batch)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let mut ws = MlpWorkspace::new(&net, batch);
        let xin = MatRef::dense(&x, din, batch).unwrap();
        net.forward(xin, &mut ws).unwrap();
        // Loss = sum(c ⊙ out), so dL/dout = c.
        ws.output_grad_mut().data_mut().copy_from_slice(&c);
        let mut grads = vec![0.0; net.num_params()];
        let mut gx = vec![0.0; din * batch];
        net.backward(
            xin,
            &mut ws,
            Some(&mut grads),
            Some((0, MatMut::dense(&mut gx, din, batch).unwrap())),
        )
        .unwrap();

        let p64: Vec<f64> = net.params.iter().map(|&v| f64::from(v)).collect();
        let x64: Vec<f64> = x.iter().map(|&v| f64::from(v)).collect();
        let loss = |p: &[f64], xs: &[f64]| -> f64 {
            (0..batch)
                .map(|j| {
                    let out = forward_f64(sizes, p, &xs[j * din..(j + 1) * din]);
                    out.iter()
                        .zip(&c[j * dout..(j + 1) * dout])
                        .map(|(o, &cc)| o * f64::from(cc))
                        .sum::<f64>()
                })
                .sum()
        };
        // The batched f32 forward must agree with the reference before gradients mean anything.
        for j in 0..batch {
            let out = forward_f64(sizes, &p64, &x64[j * din..(j + 1) * din]);
            for (o, &v) in out.iter().enumerate() {
                if (ws.output().get(o, j) as f64 - v).abs() > 1e-4 {
                    return Err(format!("forward mismatch at ({o},{j})"));
                }
            }
        }
        central_differences("param", &p64, &grads, |p| loss(p, &x64))?;
        central_differences("input", &x64, &gx, |xs| loss(&p64, xs))
    }

    /// Checks each `analytic[i]` against the central difference of `loss` in `at[i]`; the
    /// first that is off, as "`what` i: analytic .. numeric ..".
    fn central_differences(
        what: &str,
        at: &[f64],
        analytic: &[f32],
        loss: impl Fn(&[f64]) -> f64,
    ) -> Result<(), String> {
        let h = 1e-6;
        for i in 0..at.len() {
            let mut p = at.to_vec();
            p[i] += h;
            let lp = loss(&p);
            p[i] -= 2.0 * h;
            let lm = loss(&p);
            let num = (lp - lm) / (2.0 * h);
            if !grad_close(f64::from(analytic[i]), num) {
                return Err(format!(
                    "{what} {i}: analytic {} numeric {num}",
                    analytic[i]
                ));
            }
        }
        Ok(())
    }

    // Shapes chosen to run every product path: small output (5, 1), small
    // input (4), gemm (>5 everywhere), and batch both above and below 6.
    #[test]
    fn mlp_backward_matches_finite_differences() {
        check_mlp(&[4, 8, 7, 5], 9, 1).unwrap();
        check_mlp(&[9, 8, 7, 1], 9, 2).unwrap();
        check_mlp(&[6, 7, 2], 3, 3).unwrap();
        check_mlp(&[3, 2], 4, 4).unwrap();
    }

    // The checker must be able to fail: a wrong gradient is caught.
    #[test]
    fn gradient_checker_detects_wrong_gradient() {
        assert!(grad_close(1.0, 1.0005));
        assert!(!grad_close(1.0, 1.01));
        assert!(!grad_close(0.0, 1e-3));
    }

    #[test]
    fn input_grad_of_a_row_block() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let net = Mlp::new(&[10, 8, 8, 1], &mut rng).unwrap();
        let n = 7;
        let x: Vec<f32> = (0..10 * n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let xin = MatRef::dense(&x, 10, n).unwrap();
        let mut ws = MlpWorkspace::new(&net, n);
        net.forward(xin, &mut ws).unwrap();
        ws.output_grad_mut().data_mut().fill(1.0);
        // The input gradient of `rows` rows from `first` on.
        let mut input_grad = |first: usize, rows: usize| {
            let mut g = vec![0.0; rows * n];
            let block = MatMut::dense(&mut g, rows, n).unwrap();
            net.backward(xin, &mut ws, None, Some((first, block)))
                .unwrap();
            g
        };
        let full = input_grad(0, 10);
        let part = input_grad(6, 2);
        for j in 0..n {
            for r in 0..2 {
                assert!((part[j * 2 + r] - full[j * 10 + 6 + r]).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn glorot_limits_and_zero_biases() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let net = Mlp::new(&[34, 64, 64, 5], &mut rng).unwrap();
        for t in net.tensors() {
            if t.name.ends_with("bias") {
                assert!(t.data.iter().all(|&v| v == 0.0));
            } else {
                let limit = (6.0 / (t.shape[0] + t.shape[1]) as f32).sqrt();
                assert!(t.data.iter().all(|&v| v.abs() <= limit));
                let max = t.data.iter().fold(0.0f32, |a, &v| a.max(v.abs()));
                assert!(max > 0.9 * limit, "{}: uniform over the full range", t.name);
            }
        }
        assert_eq!(net.num_params(), 34 * 64 + 64 + 64 * 64 + 64 + 64 * 5 + 5);
    }

    #[test]
    fn tensors_round_trip_and_shape_errors() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let a = Mlp::new(&[3, 4, 2], &mut rng).unwrap();
        let mut b = Mlp::zeros(&[3, 4, 2]).unwrap();
        for t in a.tensors() {
            b.set_tensor(&t.name, &t.shape, t.data).unwrap();
        }
        assert_eq!(a, b);
        // TF kernel layout: element [i][o] of fc0.weight is W(o, i).
        let t = &a.tensors()[0];
        assert_eq!(t.shape, vec![3, 4]);
        assert_eq!(t.data[4 + 2], a.weight(0).get(2, 1));
        let err = b
            .set_tensor("fc0.weight", &[4, 3], &[0.0; 12])
            .unwrap_err()
            .to_string();
        assert!(err.contains("[3, 4]") && err.contains("[4, 3]"), "{err}");
        let err = b
            .copy_from(&Mlp::zeros(&[3, 5, 2]).unwrap())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("[3, 5, 2]") && err.contains("[3, 4, 2]"),
            "{err}"
        );
        assert!(b.set_tensor("fc9.bias", &[2], &[0.0; 2]).is_err());
        for t in b.tensors_mut() {
            t.data.fill(1.0);
        }
        assert!(b.params().iter().all(|&v| v == 1.0));
    }

    #[test]
    fn forward_rejects_wrong_input_rows() {
        let net = Mlp::zeros(&[3, 4, 2]).unwrap();
        let mut ws = MlpWorkspace::new(&net, 2);
        let x = [0.0f32; 8];
        assert!(
            net.forward(MatRef::dense(&x, 4, 2).unwrap(), &mut ws)
                .is_err()
        );
        assert!(
            net.forward(MatRef::dense(&x[..6], 3, 2).unwrap(), &mut ws)
                .is_ok()
        );
    }
}
