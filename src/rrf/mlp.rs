//! A small multilayer perceptron (tanh hidden layers, linear output) and its training by
//! Levenberg–Marquardt, as Ren et al. 2013 use: for a few hundred weights the Gauss–Newton
//! step (JᵀJ + λ·diag(JᵀJ)) δ = −Jᵀr converges in tens of iterations where gradient descent
//! needs thousands. nalgebra does the heavy algebra: JᵀJ by its blocked matrix product and
//! the Cholesky solve.

use crate::rng::Rng;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Layer sizes `[inputs, hidden..., outputs]` and the weights, layer by layer: the row-major
/// matrix (outputs × inputs), then the biases.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Mlp {
    pub sizes: Vec<usize>,
    pub weights: Vec<f64>,
    /// The weights in f32 for rendering, made on first use.
    #[serde(skip)]
    w32: std::sync::OnceLock<Vec<f32>>,
}

impl PartialEq for Mlp {
    fn eq(&self, o: &Mlp) -> bool {
        self.sizes == o.sizes && self.weights == o.weights
    }
}

/// Number of weights of an MLP with these layer sizes.
pub fn weight_count(sizes: &[usize]) -> usize {
    sizes.windows(2).map(|w| w[1] * (w[0] + 1)).sum()
}

/// e^x to ~2e-7 relative for |x| < 87: 2^round(y) from the exponent bits times a degree-6
/// polynomial for 2^f, |f| ≤ 1/2. Inline and branch-free, so the layer loop vectorises
/// (libm's expf is a call per unit).
#[inline(always)]
fn fast_exp(x: f32) -> f32 {
    let y = (x * std::f32::consts::LOG2_E).clamp(-126.0, 126.0);
    // Round to nearest by the 1.5·2²³ trick: f32::round is a libm call without SSE4.1.
    let n = (y + 12_582_912.0) - 12_582_912.0;
    let f = y - n;
    let p = 1.0
        + f * (std::f32::consts::LN_2
            + f * (0.240_226_5 + f * (0.055_504_11 + f * (0.009_618_129 + f * (0.001_333_356 + f * 0.000_154_035_3)))));
    f32::from_bits(((n as i32 + 127) << 23) as u32) * p
}

/// tanh from one fast exp: within 1e-6 of tanh.
#[inline(always)]
fn fast_tanh(x: f32) -> f32 {
    let e = fast_exp(2.0 * x.clamp(-9.0, 9.0));
    (e - 1.0) / (e + 1.0)
}

impl Mlp {
    /// Random weights: uniform in ±sqrt(6 / (fan_in + fan_out)) (Glorot), biases zero.
    pub fn new(sizes: &[usize], rng: &mut Rng) -> Mlp {
        let mut weights = Vec::with_capacity(weight_count(sizes));
        for w in sizes.windows(2) {
            let r = (6.0 / (w[0] + w[1]) as f64).sqrt();
            weights.extend((0..w[0] * w[1]).map(|_| (2.0 * rng.next_f32() as f64 - 1.0) * r));
            weights.extend(std::iter::repeat_n(0.0, w[1]));
        }
        Mlp { sizes: sizes.to_vec(), weights, w32: Default::default() }
    }

    /// The outputs in f32 (rendering): the network's error is percent, far above f32's.
    /// Weights are kept transposed (a column of outputs per input) so the inner loop runs
    /// over a layer's units and vectorises.
    #[inline]
    pub fn eval_f32(&self, x: &[f32], out: &mut [f32]) {
        const MAX: usize = 32;
        let w = self.w32.get_or_init(|| {
            let mut t = Vec::with_capacity(self.weights.len());
            let mut off = 0;
            for s in self.sizes.windows(2) {
                let (n_in, n_out) = (s[0], s[1]);
                for i in 0..n_in {
                    t.extend((0..n_out).map(|j| self.weights[off + j * n_in + i] as f32));
                }
                t.extend(self.weights[off + n_in * n_out..off + n_out * (n_in + 1)].iter().map(|&b| b as f32));
                off += n_out * (n_in + 1);
            }
            t
        });
        let mut a = [0.0f32; MAX];
        a[..x.len()].copy_from_slice(x);
        let mut off = 0;
        let last = self.sizes.len() - 2;
        for (l, s) in self.sizes.windows(2).enumerate() {
            let (n_in, n_out) = (s[0], s[1]);
            let mut z = [0.0f32; MAX];
            z[..n_out].copy_from_slice(&w[off + n_in * n_out..off + n_out * (n_in + 1)]);
            for (i, &ai) in a[..n_in].iter().enumerate() {
                let col = &w[off + i * n_out..off + (i + 1) * n_out];
                for (zj, wj) in z[..n_out].iter_mut().zip(col) {
                    *zj += ai * wj;
                }
            }
            if l != last {
                for zj in &mut z[..n_out] {
                    *zj = fast_tanh(*zj);
                }
            }
            a = z;
            off += n_out * (n_in + 1);
        }
        out.copy_from_slice(&a[..out.len()]);
    }

    pub fn inputs(&self) -> usize {
        self.sizes[0]
    }

    pub fn outputs(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// The outputs for input `x`; `acts` receives every layer's activations (input first).
    fn forward_into(&self, x: &[f64], acts: &mut Vec<Vec<f64>>) {
        acts.clear();
        acts.push(x.to_vec());
        let mut off = 0;
        let last = self.sizes.len() - 2;
        for (l, w) in self.sizes.windows(2).enumerate() {
            let (n_in, n_out) = (w[0], w[1]);
            let (m, b) = (&self.weights[off..off + n_in * n_out], &self.weights[off + n_in * n_out..]);
            let a = &acts[l];
            let out: Vec<f64> = (0..n_out)
                .map(|j| {
                    let z = b[j] + m[j * n_in..(j + 1) * n_in].iter().zip(a).map(|(w, x)| w * x).sum::<f64>();
                    if l == last {
                        z
                    } else {
                        z.tanh()
                    }
                })
                .collect();
            acts.push(out);
            off += n_out * (n_in + 1);
        }
    }

    /// The outputs for input `x` into `out`, without allocating (layers of at most 32 units).
    pub fn eval_into(&self, x: &[f64], out: &mut [f64]) {
        const MAX: usize = 32;
        debug_assert!(self.sizes.iter().all(|&s| s <= MAX));
        let (mut a, mut b) = ([0.0f64; MAX], [0.0f64; MAX]);
        a[..x.len()].copy_from_slice(x);
        let mut off = 0;
        let last = self.sizes.len() - 2;
        for (l, w) in self.sizes.windows(2).enumerate() {
            let (n_in, n_out) = (w[0], w[1]);
            let m = &self.weights[off..off + n_in * n_out];
            let bias = &self.weights[off + n_in * n_out..off + n_out * (n_in + 1)];
            for j in 0..n_out {
                let z = bias[j] + m[j * n_in..(j + 1) * n_in].iter().zip(&a[..n_in]).map(|(w, x)| w * x).sum::<f64>();
                b[j] = if l == last { z } else { z.tanh() };
            }
            std::mem::swap(&mut a, &mut b);
            off += n_out * (n_in + 1);
        }
        out.copy_from_slice(&a[..out.len()]);
    }

    pub fn eval(&self, x: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; self.outputs()];
        self.eval_into(x, &mut y);
        y
    }

    /// The outputs and, for each output k, its gradient with respect to every weight,
    /// written to `jac[k * P .. (k + 1) * P]`.
    fn jacobian(&self, x: &[f64], acts: &mut Vec<Vec<f64>>, jac: &mut [f64]) -> Vec<f64> {
        self.forward_into(x, acts);
        let p = self.weights.len();
        let layers = self.sizes.len() - 1;
        let offsets: Vec<usize> =
            self.sizes.windows(2).scan(0, |o, w| Some(std::mem::replace(o, *o + w[1] * (w[0] + 1)))).collect();
        for k in 0..self.outputs() {
            let g = &mut jac[k * p..(k + 1) * p];
            g.fill(0.0);
            // δ of the output layer: 1 for output k (linear).
            let mut delta: Vec<f64> = (0..self.outputs()).map(|j| f64::from(j == k)).collect();
            for l in (0..layers).rev() {
                let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
                let off = offsets[l];
                let a = &acts[l];
                for j in 0..n_out {
                    if delta[j] == 0.0 {
                        continue;
                    }
                    for i in 0..n_in {
                        g[off + j * n_in + i] = delta[j] * a[i];
                    }
                    g[off + n_in * n_out + j] = delta[j];
                }
                if l > 0 {
                    let m = &self.weights[off..off + n_in * n_out];
                    delta = (0..n_in)
                        .map(|i| {
                            let s: f64 = (0..n_out).map(|j| m[j * n_in + i] * delta[j]).sum();
                            s * (1.0 - a[i] * a[i])
                        })
                        .collect();
                }
            }
        }
        acts[layers].clone()
    }

    /// Mean squared error over `(inputs, targets)`.
    pub fn mse(&self, xs: &[Vec<f64>], ys: &[Vec<f64>]) -> f64 {
        let mut f = vec![0.0; self.outputs()];
        let mut se = 0.0;
        for (x, y) in xs.iter().zip(ys) {
            self.eval_into(x, &mut f);
            se += f.iter().zip(y).map(|(f, t)| (f - t) * (f - t)).sum::<f64>();
        }
        se / (xs.len() * self.outputs()).max(1) as f64
    }
}

/// How a training run went.
#[derive(Clone, Copy, Debug)]
pub struct TrainReport {
    pub iterations: usize,
    pub train_mse: f64,
    pub validation_mse: f64,
}

/// Levenberg–Marquardt on the training set, keeping the weights with the lowest validation
/// error (early stopping: it ends after `patience` iterations without improving on it, or when
/// the damping runs away, or after `max_iter`).
pub fn train_lm(
    net: &mut Mlp,
    train: (&[Vec<f64>], &[Vec<f64>]),
    val: (&[Vec<f64>], &[Vec<f64>]),
    max_iter: usize,
) -> TrainReport {
    let (xs, ys) = train;
    let p = net.weights.len();
    let m = net.outputs();
    let rows = xs.len() * m;
    let mut lambda = 1e-2;
    let patience = 8;
    let mut best = (net.val_or_train(val, train), net.weights.clone());
    let mut since_best = 0;
    let mut train_mse = net.mse(xs, ys);
    let mut iterations = 0;
    let mut acts = Vec::new();
    let mut jac = vec![0.0; m * p];
    let mut j = DMatrix::<f64>::zeros(rows, p);
    let mut r = DVector::<f64>::zeros(rows);
    while iterations < max_iter {
        iterations += 1;
        for (s, (x, y)) in xs.iter().zip(ys).enumerate() {
            let f = net.jacobian(x, &mut acts, &mut jac);
            for k in 0..m {
                let row = s * m + k;
                r[row] = f[k] - y[k];
                for c in 0..p {
                    j[(row, c)] = jac[k * p + c];
                }
            }
        }
        let jt = j.transpose();
        let jtj = &jt * &j;
        let g = &jt * &r;
        // Try steps of growing damping until one lowers the training error.
        let mut improved = false;
        while lambda < 1e10 {
            let mut a = jtj.clone();
            for d in 0..p {
                a[(d, d)] += lambda * jtj[(d, d)].max(1e-9);
            }
            let Some(chol) = a.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let delta = chol.solve(&g);
            let old = std::mem::take(&mut net.weights);
            net.weights = old.iter().zip(delta.iter()).map(|(w, d)| w - d).collect();
            let e = net.mse(xs, ys);
            if e.is_finite() && e < train_mse {
                train_mse = e;
                lambda = (lambda / 10.0).max(1e-12);
                improved = true;
                break;
            }
            net.weights = old;
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
        let v = net.val_or_train(val, train);
        if v < best.0 {
            best = (v, net.weights.clone());
            since_best = 0;
        } else {
            since_best += 1;
            if since_best >= patience {
                break;
            }
        }
    }
    net.weights = best.1;
    TrainReport { iterations, train_mse: net.mse(xs, ys), validation_mse: best.0 }
}

impl Mlp {
    fn val_or_train(&self, val: (&[Vec<f64>], &[Vec<f64>]), train: (&[Vec<f64>], &[Vec<f64>])) -> f64 {
        if val.0.is_empty() {
            self.mse(train.0, train.1)
        } else {
            self.mse(val.0, val.1)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f32_forward_matches_f64() {
        let net = Mlp::new(&[4, 20, 10, 3], &mut Rng::for_stream(5, 0, 0));
        for x in [[0.1, -0.5, 0.9, 0.0], [1.0, 1.0, -1.0, -1.0], [5.0, -7.0, 3.0, 0.2]] {
            let mut y = [0.0f32; 3];
            net.eval_f32(&x.map(|v| v as f32), &mut y);
            let want = net.eval(&x);
            for k in 0..3 {
                assert!((y[k] as f64 - want[k]).abs() < 1e-5 * (1.0 + want[k].abs()), "{y:?} vs {want:?}");
            }
        }
        for x in [-20.0f32, -3.0, -0.3, 0.0, 1e-4, 0.7, 2.5, 100.0] {
            assert!((fast_tanh(x) - x.tanh()).abs() < 1e-6, "tanh({x}): {} vs {}", fast_tanh(x), x.tanh());
        }
    }

    #[test]
    fn backprop_jacobian_matches_finite_differences() {
        let mut rng = Rng::for_stream(1, 0, 0);
        let net = Mlp::new(&[3, 5, 4, 2], &mut rng);
        let x = [0.3, -0.7, 0.9];
        let p = net.weights.len();
        let mut jac = vec![0.0; 2 * p];
        net.jacobian(&x, &mut Vec::new(), &mut jac);
        for c in 0..p {
            let h = 1e-6;
            let (mut a, mut b) = (net.clone(), net.clone());
            a.weights[c] += h;
            b.weights[c] -= h;
            let (fa, fb) = (a.eval(&x), b.eval(&x));
            for k in 0..2 {
                let fd = (fa[k] - fb[k]) / (2.0 * h);
                assert!((fd - jac[k * p + c]).abs() < 1e-6, "weight {c} output {k}: {fd} vs {}", jac[k * p + c]);
            }
        }
    }

    #[test]
    fn levenberg_marquardt_recovers_a_smooth_function() {
        // y = (sin(2x₀)·x₁, x₀² − x₁) on [−1, 1]²: a 2-10-5-2 net must fit it to 1% RMS.
        let mut rng = Rng::for_stream(2, 0, 0);
        let f = |x: &[f64]| vec![(2.0 * x[0]).sin() * x[1], x[0] * x[0] - x[1]];
        let mut data = |n: usize| {
            let xs: Vec<Vec<f64>> =
                (0..n).map(|_| vec![2.0 * rng.next_f32() as f64 - 1.0, 2.0 * rng.next_f32() as f64 - 1.0]).collect();
            let ys: Vec<Vec<f64>> = xs.iter().map(|x| f(x)).collect();
            (xs, ys)
        };
        let (tx, ty) = data(800);
        let (vx, vy) = data(300);
        let (hx, hy) = data(1000);
        let mut net = Mlp::new(&[2, 10, 5, 2], &mut Rng::for_stream(3, 0, 0));
        let before = net.mse(&hx, &hy);
        let rep = train_lm(&mut net, (&tx, &ty), (&vx, &vy), 200);
        let signal = hy.iter().flatten().map(|y| y * y).sum::<f64>() / (2 * hy.len()) as f64;
        let held_out = net.mse(&hx, &hy);
        assert!(held_out < 1e-4 * signal, "held-out MSE {held_out:.3e} of signal {signal:.3e} ({rep:?})");
        assert!(held_out < before * 1e-3);
    }
}
