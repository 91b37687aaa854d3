//! The small MLP engine: exactly the network of the paper's Appendix, f32, row-major batches,
//! manual backpropagation, and buffers that are allocated once and reused by every update.
//!
//! Architecture (policy, critics and models alike):
//! `x -> Linear -> LayerNorm -> tanh -> Linear -> ReLU -> Linear -> out`.
//! All parameters of one network live in one flat vector (so Adam, Polyak averaging and
//! checkpoints are one loop each); [`MlpShape::tensors`] names the pieces.

use crate::gemm::{dot, sum_map, Dims, Epilogue, FinishRows, Isa, Operand, Workspace};
use crate::rng::Rng;

const LAYER_NORM_EPS: f32 = 1e-5;

/// The kept slots of a [`Workspace`] (see [`Workspace::keep`]) that hold W2 packed for the
/// forward pass and W2 transposed for the backward pass.
const KEPT_W2: usize = 0;
const KEPT_W2_TRANSPOSED: usize = 1;

/// tanh as a clamped rational function (the odd 13/even 6 minimax form XLA and Eigen use for
/// f32): branch-free, so the compiler vectorizes the loops that call it, and within a few ulp
/// of the exact value. libm's scalar tanhf was most of the update's time.
///
/// The polynomials are evaluated in Estrin's scheme with fused multiply-adds (Rust fuses
/// nothing by itself): a dependency chain of 5 operations instead of Horner's 12, so more rows'
/// elements are in flight; the LayerNorm+tanh pass took 20 % less. `mul_add` is one correctly
/// rounded operation everywhere (an instruction on AVX2 and AVX-512, libm's `fmaf` elsewhere),
/// so every build still gives the same bits.
#[inline(always)]
#[allow(clippy::excessive_precision)] // the published coefficients, digit for digit
pub fn fast_tanh(x: f32) -> f32 {
    const CLAMP: f32 = 7.905_311;
    let x = x.clamp(-CLAMP, CLAMP);
    let x2 = x * x;
    let x4 = x2 * x2;
    let x8 = x4 * x4;
    // p(x2) = c0 + c1 x2 + ... + c6 x2^6, q(x2) = d0 + d1 x2 + d2 x2^2 + d3 x2^3.
    let c01 = x2.mul_add(6.372_619_3e-4, 4.893_524_6e-3);
    let c23 = x2.mul_add(5.122_297e-8, 1.485_722_4e-5);
    let c45 = x2.mul_add(2.000_187_9e-13, -8.604_671_5e-11);
    let c456 = x4.mul_add(-2.760_768_5e-16, c45);
    let p = x8.mul_add(c456, x4.mul_add(c23, c01));
    let d01 = x2.mul_add(2.268_434_6e-3, 4.893_525e-3);
    let d23 = x2.mul_add(1.198_258_4e-6, 1.185_347_1e-4);
    let q = x4.mul_add(d23, d01);
    x * p / q
}

// The hot loops outside the matrix products are compiled for AVX-512 and for AVX2+FMA too, and
// picked at run time (`Isa::detect`, cached by std; `Isa::compiled_for`, crate::isa). Every
// build gives the same bits: Rust fuses or reorders no floating-point operation, and the
// reductions have a fixed lane count.
/// Adds the column sums of `rows×cols` matrix `m` to `out` (or writes them).
#[inline(always)]
fn column_sums(m: &[f32], cols: usize, out: &mut [f32], accumulate: bool) {
    if !accumulate {
        out.fill(0.0);
    }
    for row in m.chunks_exact(cols) {
        for (o, &v) in out.iter_mut().zip(row) {
            *o += v;
        }
    }
}

/// LayerNorm of each row of a layer's output in place (leaving x-hat, and 1/std in `rstd`),
/// then `tanh(gain x-hat + bias)` into `out`: the pass after the first layer, run on each block
/// of rows as the product finishes it.
struct LayerNormTanh<'a> {
    rstd: &'a mut [f32],
    out: &'a mut [f32],
    gain: &'a [f32],
    bias: &'a [f32],
}

impl FinishRows for LayerNormTanh<'_> {
    #[inline(always)]
    fn finish(&mut self, first_row: usize, z: &mut [f32]) {
        let (gain, bias) = (self.gain, self.bias);
        let h = gain.len();
        let rows = first_row..first_row + z.len() / h;
        let ahead = rows.end * h..(2 * rows.end - rows.start).min(self.rstd.len()) * h;
        crate::gemm::prefetch_rows(&self.out[ahead]);
        for ((row, rstd), out) in z
            .chunks_exact_mut(h)
            .zip(&mut self.rstd[rows.clone()])
            .zip(self.out[rows.start * h..rows.end * h].chunks_exact_mut(h))
        {
            // Two-pass statistics (the mean, then the squares about it), without storing the
            // centred row in between: x-hat is stored once, on the last pass.
            let mean = sum_map(row, |v| v) / h as f32;
            let variance = sum_map(row, |v| (v - mean) * (v - mean)) / h as f32;
            let r = 1.0 / (variance + LAYER_NORM_EPS).sqrt();
            *rstd = r;
            for (((v, y), &g), &b) in row.iter_mut().zip(out.iter_mut()).zip(gain).zip(bias) {
                let xhat = (*v - mean) * r;
                *v = xhat;
                *y = fast_tanh(g * xhat + b);
            }
        }
    }
}

/// Gradients of the first layer's bias and the LayerNorm's gain and bias, summed over rows.
struct FirstLayerGrads<'a> {
    b1: &'a mut [f32],
    gain: &'a mut [f32],
    bias: &'a mut [f32],
}

/// The forward values a backward pass reads: row k of the pass is row k of the forward pass,
/// or row `rows[k]` (a pass over some of the rows, reading them in place).
#[derive(Clone, Copy)]
struct Saved<'a> {
    xhat: &'a [f32],
    rstd: &'a [f32],
    h1: &'a [f32],
    h2: &'a [f32],
    rows: Option<&'a [usize]>,
}

impl Saved<'_> {
    #[inline(always)]
    fn row(&self, k: usize) -> usize {
        self.rows.map_or(k, |rows| rows[k])
    }

    #[inline(always)]
    fn h2_row(&self, k: usize, h: usize) -> &[f32] {
        let row = self.row(k);
        &self.h2[row * h..(row + 1) * h]
    }
}

/// The buffers of one backward pass over `rows` rows.
struct BackwardPass<'a> {
    rows: usize,
    saved: Saved<'a>,
    d_h2: &'a mut [f32],
    d_h1: &'a mut [f32],
    ws: &'a mut Workspace,
}

impl<'a> BackwardPass<'a> {
    /// The backward pass of every row of `view`'s forward pass.
    fn of(view: ActView<'a>) -> Self {
        BackwardPass {
            rows: view.rows,
            saved: Saved {
                xhat: view.xhat,
                rstd: view.rstd,
                h1: view.h1,
                h2: view.h2,
                rows: None,
            },
            d_h2: view.d_h2,
            d_h1: view.d_h1,
            ws: &mut view.gemm_workspaces[0],
        }
    }
}

/// A backward pass over listed rows of the last forward pass (see
/// [`Activations::rows_backward`]).
pub struct RowsBackward<'a>(BackwardPass<'a>);

/// Back through tanh and LayerNorm, one row at a time (it stays in L1), on blocks of d h1 as
/// the product that makes them finishes them: d h1 becomes d y (pre-tanh), feeding the gain
/// and bias gradients, then d z1 in place, feeding b1's gradient.
struct TanhLayerNormBackward<'a> {
    saved: Saved<'a>,
    gain: &'a [f32],
    grads: Option<FirstLayerGrads<'a>>,
}

impl FinishRows for TanhLayerNormBackward<'_> {
    #[inline(always)]
    fn finish(&mut self, first_row: usize, d_h1: &mut [f32]) {
        let h = self.gain.len();
        for (k, dy) in d_h1.chunks_exact_mut(h).enumerate() {
            let row = self.saved.row(first_row + k);
            let (h1_row, xhat) = (
                &self.saved.h1[row * h..(row + 1) * h],
                &self.saved.xhat[row * h..(row + 1) * h],
            );
            let rstd = self.saved.rstd[row];
            for (d, &a) in dy.iter_mut().zip(h1_row) {
                *d *= 1.0 - a * a;
            }
            if let Some(grads) = self.grads.as_mut() {
                for ((gg, bg), (&d, &x)) in grads
                    .gain
                    .iter_mut()
                    .zip(grads.bias.iter_mut())
                    .zip(dy.iter().zip(xhat))
                {
                    *gg += d * x;
                    *bg += d;
                }
            }
            for (d, g) in dy.iter_mut().zip(self.gain) {
                *d *= g;
            }
            let mean_d = sum_map(dy, |d| d) / h as f32;
            let mean_dx = dot(dy, xhat) / h as f32;
            for (d, &x) in dy.iter_mut().zip(xhat) {
                *d = rstd * (*d - mean_d - x * mean_dx);
            }
            if let Some(grads) = self.grads.as_mut() {
                for (b, &d) in grads.b1.iter_mut().zip(dy.iter()) {
                    *b += d;
                }
            }
        }
    }
}

/// Layer sizes of one network.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct MlpShape {
    pub input: usize,
    pub hidden: usize,
    pub output: usize,
}

/// Where each parameter tensor sits in the flat parameter vector.
#[derive(Clone, Copy, Debug)]
struct Offsets {
    w1: usize,
    b1: usize,
    ln_gain: usize,
    ln_bias: usize,
    w2: usize,
    b2: usize,
    w3: usize,
    b3: usize,
    end: usize,
}

impl MlpShape {
    fn offsets(&self) -> Offsets {
        let (i, h, o) = (self.input, self.hidden, self.output);
        let w1 = 0;
        let b1 = w1 + i * h;
        let ln_gain = b1 + h;
        let ln_bias = ln_gain + h;
        let w2 = ln_bias + h;
        let b2 = w2 + h * h;
        let w3 = b2 + h;
        let b3 = w3 + h * o;
        Offsets {
            w1,
            b1,
            ln_gain,
            ln_bias,
            w2,
            b2,
            w3,
            b3,
            end: b3 + o,
        }
    }

    pub fn param_count(&self) -> usize {
        self.offsets().end
    }

    /// (name, shape, range in the flat vector) of every tensor, in storage order. Weights are
    /// stored `[fan_in, fan_out]` (so a forward pass is `x·W`).
    pub fn tensors(&self) -> Vec<(&'static str, Vec<usize>, std::ops::Range<usize>)> {
        let o = self.offsets();
        let (i, h, out) = (self.input, self.hidden, self.output);
        vec![
            ("w1", vec![i, h], o.w1..o.b1),
            ("b1", vec![h], o.b1..o.ln_gain),
            ("ln_gain", vec![h], o.ln_gain..o.ln_bias),
            ("ln_bias", vec![h], o.ln_bias..o.w2),
            ("w2", vec![h, h], o.w2..o.b2),
            ("b2", vec![h], o.b2..o.w3),
            ("w3", vec![h, out], o.w3..o.b3),
            ("b3", vec![out], o.b3..o.end),
        ]
    }
}

/// One network's parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Mlp {
    pub shape: MlpShape,
    pub params: Vec<f32>,
}

/// Per-row intermediate values of a forward pass, kept for the backward pass, the backward
/// pass's scratch, and the matrix products' packing buffers (one per thread of a split batch).
/// Allocated once for a maximum row count.
#[derive(Clone, Debug)]
pub struct Activations {
    hidden: usize,
    output: usize,
    capacity: usize,
    /// x-hat, h1, h2, d h2, d h1 (`capacity x hidden` each), out and 1/std, in one allocation
    /// that can sit in huge pages (see [`crate::memory`]), [`SKEW`] floats apart.
    storage: Vec<f32>,
    /// Where the buffers start in `storage` (a huge-page boundary).
    start: usize,
    gemm_workspaces: Vec<Workspace>,
}

/// Floats between two buffers of an [`Activations`] (17 cache lines): in huge pages, buffers
/// a multiple of 64 KiB apart would map their rows to the same sets of the L2 cache.
const SKEW: usize = 17 * 16;

/// The buffers of an [`Activations`], borrowed together.
struct Buffers<'a> {
    xhat: &'a mut [f32],
    rstd: &'a mut [f32],
    h1: &'a mut [f32],
    h2: &'a mut [f32],
    out: &'a mut [f32],
    d_h2: &'a mut [f32],
    d_h1: &'a mut [f32],
}

impl<'a> Buffers<'a> {
    /// The buffers of `storage`, laid out as [`Activations::new`] sized it.
    fn of(storage: &'a mut [f32], capacity: usize, hidden: usize, output: usize) -> Self {
        let rest = &mut &mut storage[..];
        let (c, h) = (capacity, hidden);
        Buffers {
            xhat: take(rest, c * h),
            h1: take(rest, c * h),
            h2: take(rest, c * h),
            d_h2: take(rest, c * h),
            d_h1: take(rest, c * h),
            out: take(rest, c * output),
            rstd: take(rest, c),
        }
    }
}

/// The first `len` floats of `rest`, leaving `rest` after them and the skew.
fn take<'a>(rest: &mut &'a mut [f32], len: usize) -> &'a mut [f32] {
    let (buffer, after) = std::mem::take(rest).split_at_mut(len);
    let skew = SKEW.min(after.len());
    *rest = &mut after[skew..];
    buffer
}

/// The first `rows` rows of an [`Activations`], or a block of them (see [`ActView::split_at`]).
pub struct ActView<'a> {
    pub rows: usize,
    hidden: usize,
    output: usize,
    xhat: &'a mut [f32],
    rstd: &'a mut [f32],
    h1: &'a mut [f32],
    h2: &'a mut [f32],
    pub out: &'a mut [f32],
    d_h2: &'a mut [f32],
    d_h1: &'a mut [f32],
    gemm_workspaces: &'a mut [Workspace],
}

/// Threads one [`ActView`] can be split over (see [`ActView::split_at`]).
const SPLITS: usize = 2;

impl Activations {
    pub fn new(shape: MlpShape, capacity: usize) -> Self {
        let h = shape.hidden;
        let widest = h.max(shape.input).max(shape.output);
        let len = 5 * capacity * h + capacity * shape.output + capacity + 6 * SKEW;
        let (storage, start) = crate::memory::huge_page_zeros(len);
        Activations {
            hidden: h,
            output: shape.output,
            capacity,
            storage,
            start,
            gemm_workspaces: (0..SPLITS).map(|_| Workspace::new(widest)).collect(),
        }
    }

    pub fn view(&mut self, rows: usize) -> ActView<'_> {
        assert!(
            rows <= self.capacity,
            "{rows} rows > capacity {}",
            self.capacity
        );
        let (h, o) = (self.hidden, self.output);
        let b = Buffers::of(&mut self.storage[self.start..], self.capacity, h, o);
        ActView {
            rows,
            hidden: h,
            output: o,
            xhat: &mut b.xhat[..rows * h],
            rstd: &mut b.rstd[..rows],
            h1: &mut b.h1[..rows * h],
            h2: &mut b.h2[..rows * h],
            out: &mut b.out[..rows * o],
            d_h2: &mut b.d_h2[..rows * h],
            d_h1: &mut b.d_h1[..rows * h],
            gemm_workspaces: &mut self.gemm_workspaces,
        }
    }

    /// Output of the last forward pass over `rows` rows.
    pub fn output(&self, rows: usize) -> &[f32] {
        // After the five buffers of `hidden` columns.
        let start = self.start + 5 * (self.capacity * self.hidden + SKEW);
        &self.storage[start..start + rows * self.output]
    }

    /// Two backward passes (for two threads) over the rows `first` and `second` of the last
    /// forward pass, which they read in place; each has its own scratch and packing buffer.
    pub fn rows_backward<'a>(
        &'a mut self,
        first: &'a [usize],
        second: &'a [usize],
    ) -> (RowsBackward<'a>, RowsBackward<'a>) {
        let h = self.hidden;
        let (n1, n2) = (first.len(), second.len());
        assert!(
            n1 + n2 <= self.capacity && first.iter().chain(second).all(|&r| r < self.capacity),
            "rows beyond the capacity of {}",
            self.capacity
        );
        let b = Buffers::of(
            &mut self.storage[self.start..],
            self.capacity,
            h,
            self.output,
        );
        let (d_h2_first, d_h2_second) = b.d_h2[..(n1 + n2) * h].split_at_mut(n1 * h);
        let (d_h1_first, d_h1_second) = b.d_h1[..(n1 + n2) * h].split_at_mut(n1 * h);
        let (xhat, rstd, h1, h2) = (&*b.xhat, &*b.rstd, &*b.h1, &*b.h2);
        let [ws_first, ws_second] = &mut self.gemm_workspaces[..] else {
            unreachable!("{SPLITS} workspaces")
        };
        let saved = |rows| Saved {
            xhat,
            rstd,
            h1,
            h2,
            rows: Some(rows),
        };
        (
            RowsBackward(BackwardPass {
                rows: n1,
                saved: saved(first),
                d_h2: d_h2_first,
                d_h1: d_h1_first,
                ws: ws_first,
            }),
            RowsBackward(BackwardPass {
                rows: n2,
                saved: saved(second),
                d_h2: d_h2_second,
                d_h1: d_h1_second,
                ws: ws_second,
            }),
        )
    }
}

impl<'a> ActView<'a> {
    /// The same rows, borrowed for a pass that consumes its view (so `out` can be read after).
    pub fn reborrow(&mut self) -> ActView<'_> {
        ActView {
            rows: self.rows,
            hidden: self.hidden,
            output: self.output,
            xhat: self.xhat,
            rstd: self.rstd,
            h1: self.h1,
            h2: self.h2,
            out: self.out,
            d_h2: self.d_h2,
            d_h1: self.d_h1,
            gemm_workspaces: self.gemm_workspaces,
        }
    }

    /// Rows `start..start + rows` of `out`, with the first `rows` rows of every other buffer
    /// for their intermediate values: a pass in blocks keeps those in L2 (3 KB per row at
    /// width 256) instead of writing all rows' out to memory. In an update such stores miss the
    /// cache: a first layer that wrote every row's LayerNorm and tanh took about three times
    /// its time alone, and a whole critic forward pass ~20 % more.
    fn block(&mut self, start: usize, rows: usize) -> ActView<'_> {
        let (h, o) = (self.hidden, self.output);
        ActView {
            rows,
            hidden: h,
            output: o,
            xhat: &mut self.xhat[..rows * h],
            rstd: &mut self.rstd[..rows],
            h1: &mut self.h1[..rows * h],
            h2: &mut self.h2[..rows * h],
            out: &mut self.out[start * o..(start + rows) * o],
            d_h2: &mut self.d_h2[..rows * h],
            d_h1: &mut self.d_h1[..rows * h],
            gemm_workspaces: self.gemm_workspaces,
        }
    }

    /// Rows `..at` and `at..`, so two threads can work on the two halves of one batch. Each
    /// half gets its own packing buffers; a half cannot be split again.
    pub fn split_at(self, at: usize) -> (ActView<'a>, ActView<'a>) {
        assert!(
            self.gemm_workspaces.len() >= 2,
            "a half batch cannot be split"
        );
        let (h, o) = (self.hidden, self.output);
        let (xhat_a, xhat_b) = self.xhat.split_at_mut(at * h);
        let (rstd_a, rstd_b) = self.rstd.split_at_mut(at);
        let (h1_a, h1_b) = self.h1.split_at_mut(at * h);
        let (h2_a, h2_b) = self.h2.split_at_mut(at * h);
        let (out_a, out_b) = self.out.split_at_mut(at * o);
        let (dh2_a, dh2_b) = self.d_h2.split_at_mut(at * h);
        let (dh1_a, dh1_b) = self.d_h1.split_at_mut(at * h);
        let (ws_a, ws_b) = self.gemm_workspaces.split_at_mut(1);
        (
            ActView {
                rows: at,
                hidden: h,
                output: o,
                xhat: xhat_a,
                rstd: rstd_a,
                h1: h1_a,
                h2: h2_a,
                out: out_a,
                d_h2: dh2_a,
                d_h1: dh1_a,
                gemm_workspaces: ws_a,
            },
            ActView {
                rows: self.rows - at,
                hidden: h,
                output: o,
                xhat: xhat_b,
                rstd: rstd_b,
                h1: h1_b,
                h2: h2_b,
                out: out_b,
                d_h2: dh2_b,
                d_h1: dh1_b,
                gemm_workspaces: ws_b,
            },
        )
    }
}

/// Rows per block of the passes that go through all layers block by block
/// ([`Mlp::forward_output_only`], [`Mlp::forward_backward`]): a multiple of the widest kernel's
/// 12-row tile, small enough that a block's intermediate values and gradients (5 KB per row
/// at width 256) stay in L2 beside W2 and its packed transpose.
pub const BLOCK_ROWS: usize = 96;

/// Where a backward pass writes the gradient with respect to its input: columns
/// `first_column..input` of every row, as a dense `rows × (input - first_column)` matrix.
pub struct InputGrad<'a> {
    pub first_column: usize,
    pub out: &'a mut [f32],
}

impl Mlp {
    /// PyTorch's default initialization: weights and biases uniform in ±1/sqrt(fan_in);
    /// LayerNorm gain 1, bias 0.
    pub fn new(shape: MlpShape, rng: &mut Rng) -> Self {
        let mut params = vec![0.0; shape.param_count()];
        let o = shape.offsets();
        let mut init = |range: std::ops::Range<usize>, fan_in: usize| {
            let bound = 1.0 / (fan_in as f32).sqrt();
            for p in &mut params[range] {
                *p = rng.symmetric(bound);
            }
        };
        init(o.w1..o.ln_gain, shape.input);
        init(o.w2..o.w3, shape.hidden);
        init(o.w3..o.end, shape.hidden);
        params[o.ln_gain..o.ln_bias].fill(1.0);
        Mlp { shape, params }
    }

    /// [`Mlp::forward`] for a pass that no backward pass follows (a target network, a sample of
    /// the policy that is not differentiated): the same `view.out`, bit for bit, but the rows go
    /// through all layers in blocks of [`BLOCK_ROWS`] whose intermediate values reuse the first
    /// rows of `view`'s buffers (see [`ActView::block`]).
    pub fn forward_output_only(&self, x: &[f32], mut view: ActView<'_>) {
        let input = self.shape.input;
        self.keep_w2(&mut view.gemm_workspaces[0]);
        for start in (0..view.rows).step_by(BLOCK_ROWS) {
            let rows = BLOCK_ROWS.min(view.rows - start);
            self.forward_kept(
                &x[start * input..(start + rows) * input],
                view.block(start, rows),
            );
        }
    }

    /// W2 packed once for the forward passes that follow (of one or many blocks of rows).
    fn keep_w2(&self, ws: &mut Workspace) {
        let (h, o) = (self.shape.hidden, self.shape.offsets());
        ws.keep(KEPT_W2, h, h, Operand::Rows(&self.params[o.w2..o.b2]));
    }

    /// W2 transposed, packed once for the backward passes that follow.
    fn keep_w2_transposed(&self, ws: &mut Workspace) {
        let (h, o) = (self.shape.hidden, self.shape.offsets());
        ws.keep(
            KEPT_W2_TRANSPOSED,
            h,
            h,
            Operand::Transposed(&self.params[o.w2..o.b2]),
        );
    }

    /// A forward pass, then the backward pass of a loss on its outputs, for the parameter
    /// gradients (overwritten in `grads`) only: a critic's step. `loss(first_row, out, d_out)`
    /// is given the outputs of rows `first_row..` and writes d loss / d out for them into
    /// `d_out` (rows × output). The rows go in blocks of [`BLOCK_ROWS`], forward and backward,
    /// like [`Mlp::forward_output_only`]: the gradients are bit for bit those of one forward
    /// and one backward pass over all rows (every sum over rows, the products' included, goes
    /// on in row order from block to block), and `view.out` holds every row's output.
    pub fn forward_backward(
        &self,
        x: &[f32],
        mut view: ActView<'_>,
        d_out: &mut [f32],
        grads: &mut [f32],
        mut loss: impl FnMut(usize, &[f32], &mut [f32]),
    ) {
        let (input, output) = (self.shape.input, self.shape.output);
        self.keep_w2(&mut view.gemm_workspaces[0]);
        self.keep_w2_transposed(&mut view.gemm_workspaces[0]);
        for start in (0..view.rows).step_by(BLOCK_ROWS) {
            let rows = BLOCK_ROWS.min(view.rows - start);
            let x = &x[start * input..(start + rows) * input];
            let d_out = &mut d_out[start * output..(start + rows) * output];
            let mut block = view.block(start, rows);
            self.forward_kept(x, block.reborrow());
            loss(start, block.out, d_out);
            let grads = Some((&mut *grads, start > 0));
            self.backward_pass(x, BackwardPass::of(block), d_out, grads, None);
        }
    }

    /// Forward pass of `view.rows` rows of `x` (`rows × input`); the result is in `view.out`.
    pub fn forward(&self, x: &[f32], view: ActView<'_>) {
        self.keep_w2(&mut view.gemm_workspaces[0]);
        self.forward_kept(x, view)
    }

    /// [`Mlp::forward`] with W2 already kept.
    fn forward_kept(&self, x: &[f32], view: ActView<'_>) {
        Isa::detect().compiled_for(
            #[inline(always)]
            || self.forward_impl(x, view),
        )
    }

    #[inline(always)]
    fn forward_impl(&self, x: &[f32], view: ActView<'_>) {
        let (i, h, out_dim) = (self.shape.input, self.shape.hidden, self.shape.output);
        let rows = view.rows;
        let o = self.shape.offsets();
        let p = &self.params;
        let ws = &mut view.gemm_workspaces[0];
        // Layer 1 (with its bias) into xhat, then LayerNorm in place and tanh into h1, on each
        // block of rows as the product finishes it (while it is in L1).
        let gain = &p[o.ln_gain..o.ln_bias];
        let bias = &p[o.ln_bias..o.w2];
        let (rstd, h1) = (&mut *view.rstd, &mut *view.h1);
        ws.gemm_then(
            Dims {
                m: rows,
                k: i,
                n: h,
            },
            Operand::Rows(x),
            Operand::Rows(&p[o.w1..o.b1]),
            view.xhat,
            Epilogue::Bias(&p[o.b1..o.ln_gain]),
            LayerNormTanh {
                rstd,
                out: h1,
                gain,
                bias,
            },
        );
        // Layer 2 (W2 kept) + bias + ReLU, and the output layer.
        ws.gemm_kept_then(
            KEPT_W2,
            Dims {
                m: rows,
                k: h,
                n: h,
            },
            Operand::Rows(view.h1),
            view.h2,
            Epilogue::BiasRelu(&p[o.b2..o.w3]),
            (),
        );
        ws.gemm(
            Dims {
                m: rows,
                k: h,
                n: out_dim,
            },
            Operand::Rows(view.h2),
            Operand::Rows(&p[o.w3..o.b3]),
            view.out,
            Epilogue::Bias(&p[o.b3..o.end]),
        );
    }

    /// Backward pass for the forward pass recorded in `view` (on the same `x`; `x` is read for
    /// the parameter gradients only), given d loss / d out. Writes parameter gradients into
    /// `grads` (overwriting them, or adding to them when `accumulate`), and the input gradient
    /// where `input_grad` says. Either may be skipped: a critic differentiated only with
    /// respect to its action input needs no parameter gradients.
    pub fn backward(
        &self,
        x: &[f32],
        view: ActView<'_>,
        d_out: &[f32],
        grads: Option<(&mut [f32], bool)>,
        input_grad: Option<InputGrad<'_>>,
    ) {
        let pass = BackwardPass::of(view);
        self.keep_w2_transposed(pass.ws);
        self.backward_pass(x, pass, d_out, grads, input_grad)
    }

    /// The input gradient only (no parameter gradients), for the rows of the last forward
    /// pass that `part` lists (see [`Activations::rows_backward`]), read where they are.
    pub fn backward_rows(&self, part: RowsBackward<'_>, d_out: &[f32], input_grad: InputGrad<'_>) {
        self.keep_w2_transposed(part.0.ws);
        self.backward_pass(&[], part.0, d_out, None, Some(input_grad))
    }

    /// A backward pass with W2 transposed already kept in `pass.ws`.
    fn backward_pass(
        &self,
        x: &[f32],
        pass: BackwardPass<'_>,
        d_out: &[f32],
        grads: Option<(&mut [f32], bool)>,
        input_grad: Option<InputGrad<'_>>,
    ) {
        assert!(
            grads.is_none() || pass.saved.rows.is_none(),
            "parameter gradients need every row of the forward pass"
        );
        Isa::detect().compiled_for(
            #[inline(always)]
            || self.backward_impl(x, pass, d_out, grads, input_grad),
        )
    }

    #[inline(always)]
    fn backward_impl(
        &self,
        x: &[f32],
        pass: BackwardPass<'_>,
        d_out: &[f32],
        grads: Option<(&mut [f32], bool)>,
        input_grad: Option<InputGrad<'_>>,
    ) {
        let (i, h, out_dim) = (self.shape.input, self.shape.hidden, self.shape.output);
        let BackwardPass {
            rows,
            saved,
            d_h2,
            d_h1,
            ws,
        } = pass;
        let o = self.shape.offsets();
        let p = &self.params;
        assert!(d_out.len() >= rows * out_dim);
        let d_out = &d_out[..rows * out_dim];
        let mut grads = grads;
        let accumulate = grads.as_ref().is_some_and(|(_, acc)| *acc);
        let grad_epilogue = if accumulate {
            Epilogue::Accumulate
        } else {
            Epilogue::Overwrite
        };
        // Output layer, then the ReLU mask with b2's gradient (column sums) in the same pass.
        let w3 = &p[o.w3..o.b3];
        let mut w3_b2_grads = grads.as_mut().map(|(g, acc)| {
            column_sums(d_out, out_dim, &mut g[o.b3..o.end], *acc);
            let (b2_grad, w3_grad) = g[o.b2..o.b3].split_at_mut(h);
            (w3_grad, b2_grad)
        });
        if out_dim == 1 {
            // A single output (a critic's Q): d h2 = d_out w3^T is an outer product and w3's
            // gradient a matrix-vector product, so one pass over h2 does both with the mask,
            // instead of k = 1 and n = 1 products that are all loads and stores. Same bits: each
            // element of d h2 is a chain of one multiply-add started from +0 (hence `+ 0.0`).
            if let (Some((w3_grad, b2_grad)), false) = (w3_b2_grads.as_mut(), accumulate) {
                w3_grad.fill(0.0);
                b2_grad.fill(0.0);
            }
            for (k, (d_row, &d)) in d_h2.chunks_exact_mut(h).zip(d_out).enumerate() {
                let a_row = saved.h2_row(k, h);
                match w3_b2_grads.as_mut() {
                    Some((w3_grad, b2_grad)) => {
                        for ((((dh, &a), &w), wg), bg) in d_row
                            .iter_mut()
                            .zip(a_row)
                            .zip(w3)
                            .zip(w3_grad.iter_mut())
                            .zip(b2_grad.iter_mut())
                        {
                            *wg += a * d;
                            *dh = if a > 0.0 { d * w + 0.0 } else { 0.0 };
                            *bg += *dh;
                        }
                    }
                    None => {
                        for ((dh, &a), &w) in d_row.iter_mut().zip(a_row).zip(w3) {
                            *dh = if a > 0.0 { d * w + 0.0 } else { 0.0 };
                        }
                    }
                }
            }
        } else {
            if let Some((w3_grad, _)) = w3_b2_grads.as_mut() {
                ws.gemm(
                    Dims {
                        m: h,
                        k: rows,
                        n: out_dim,
                    },
                    Operand::Transposed(saved.h2),
                    Operand::Rows(d_out),
                    w3_grad,
                    grad_epilogue,
                );
            }
            ws.gemm(
                Dims {
                    m: rows,
                    k: out_dim,
                    n: h,
                },
                Operand::Rows(d_out),
                Operand::Transposed(w3),
                d_h2,
                Epilogue::Overwrite,
            );
            if let (Some((_, b2_grad)), false) = (w3_b2_grads.as_mut(), accumulate) {
                b2_grad.fill(0.0);
            }
            for (k, d_row) in d_h2.chunks_exact_mut(h).enumerate() {
                let a_row = saved.h2_row(k, h);
                for (d, &a) in d_row.iter_mut().zip(a_row) {
                    *d = if a > 0.0 { *d } else { 0.0 };
                }
                if let Some((_, b2_grad)) = w3_b2_grads.as_mut() {
                    for (b, &d) in b2_grad.iter_mut().zip(d_row.iter()) {
                        *b += d;
                    }
                }
            }
        }
        // Layer 2.
        if let Some((g, _)) = grads.as_mut() {
            ws.gemm(
                Dims {
                    m: h,
                    k: rows,
                    n: h,
                },
                Operand::Transposed(saved.h1),
                Operand::Rows(d_h2),
                &mut g[o.w2..o.b2],
                grad_epilogue,
            );
        }
        // Layer 2's input gradient, then back through tanh and LayerNorm on each block of rows
        // as the product finishes it (see `TanhLayerNormBackward`).
        let first_layer_grads = grads.as_mut().map(|(g, _)| {
            let (b1_grad, rest) = g[o.b1..o.w2].split_at_mut(h);
            let (gain_grad, bias_grad) = rest.split_at_mut(h);
            if !accumulate {
                b1_grad.fill(0.0);
                gain_grad.fill(0.0);
                bias_grad.fill(0.0);
            }
            FirstLayerGrads {
                b1: b1_grad,
                gain: gain_grad,
                bias: bias_grad,
            }
        });
        ws.gemm_kept_then(
            KEPT_W2_TRANSPOSED,
            Dims {
                m: rows,
                k: h,
                n: h,
            },
            Operand::Rows(d_h2),
            d_h1,
            Epilogue::Overwrite,
            TanhLayerNormBackward {
                saved,
                gain: &p[o.ln_gain..o.ln_bias],
                grads: first_layer_grads,
            },
        );
        let d_z1 = &*d_h1;
        if let Some((g, _)) = grads.as_mut() {
            ws.gemm(
                Dims {
                    m: i,
                    k: rows,
                    n: h,
                },
                Operand::Transposed(&x[..rows * i]),
                Operand::Rows(d_z1),
                &mut g[o.w1..o.b1],
                grad_epilogue,
            );
        }
        if let Some(ig) = input_grad {
            let cols = i - ig.first_column;
            ws.gemm(
                Dims {
                    m: rows,
                    k: h,
                    n: cols,
                },
                Operand::Rows(d_z1),
                Operand::Transposed(&p[o.w1 + ig.first_column * h..o.b1]),
                ig.out,
                Epilogue::Overwrite,
            );
        }
    }
}

/// Adam (Kingma and Ba) with bias correction, over one flat parameter vector.
#[derive(Clone, Debug, PartialEq)]
pub struct Adam {
    pub lr: f32,
    pub beta1: f32,
    pub beta2: f32,
    pub eps: f32,
    pub step: u64,
    pub m: Vec<f32>,
    pub v: Vec<f32>,
}

impl Adam {
    pub fn new(len: usize, lr: f32) -> Self {
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            step: 0,
            m: vec![0.0; len],
            v: vec![0.0; len],
        }
    }

    /// One Adam step; a long vector is updated in two halves on two threads (element-wise,
    /// so the bits are the same).
    pub fn apply(&mut self, params: &mut [f32], grads: &[f32]) {
        assert!(params.len() == self.m.len() && grads.len() == self.m.len());
        self.step += 1;
        let t = self.step as i32;
        let step = AdamStep {
            b1: self.beta1,
            b2: self.beta2,
            step_size: self.lr / (1.0 - self.beta1.powi(t)),
            v_correction: 1.0 / (1.0 - self.beta2.powi(t)),
            eps: self.eps,
        };
        if params.len() < PARALLEL_MIN_PARAMS {
            return step.run(params, grads, &mut self.m, &mut self.v);
        }
        let half = params.len() / 2;
        let (p_first, p_second) = params.split_at_mut(half);
        let (g_first, g_second) = grads.split_at(half);
        let (m_first, m_second) = self.m.split_at_mut(half);
        let (v_first, v_second) = self.v.split_at_mut(half);
        rayon::join(
            || step.run(p_first, g_first, m_first, v_first),
            || step.run(p_second, g_second, m_second, v_second),
        );
    }
}

/// Below this many parameters one thread does a whole Adam step.
const PARALLEL_MIN_PARAMS: usize = 16_384;

/// The coefficients of one Adam step.
#[derive(Clone, Copy)]
struct AdamStep {
    b1: f32,
    b2: f32,
    step_size: f32,
    v_correction: f32,
    eps: f32,
}

impl AdamStep {
    fn run(self, params: &mut [f32], grads: &[f32], m: &mut [f32], v: &mut [f32]) {
        Isa::detect().compiled_for(
            #[inline(always)]
            || self.run_impl(params, grads, m, v),
        )
    }

    #[inline(always)]
    fn run_impl(self, params: &mut [f32], grads: &[f32], m: &mut [f32], v: &mut [f32]) {
        let AdamStep {
            b1,
            b2,
            step_size,
            v_correction,
            eps,
        } = self;
        for (((p, &g), m), v) in params.iter_mut().zip(grads).zip(m).zip(v) {
            *m = b1 * *m + (1.0 - b1) * g;
            *v = b2 * *v + (1.0 - b2) * g * g;
            *p -= step_size * *m / ((*v * v_correction).sqrt() + eps);
        }
    }
}

/// `target <- tau * source + (1 - tau) * target`.
pub fn polyak(target: &mut [f32], source: &[f32], tau: f32) {
    for (t, &s) in target.iter_mut().zip(source) {
        *t = tau * s + (1.0 - tau) * *t;
    }
}

/// `low + (high - low) * sigmoid(raw + offset)`: a smooth map of a network output into
/// [low, high], used for the policy's log-std and the models' log-variance.
#[derive(Clone, Copy, Debug)]
pub struct Bounded {
    pub low: f32,
    pub high: f32,
    pub offset: f32,
}

impl Bounded {
    /// Bounds whose value at raw = 0 is `at_zero`.
    pub fn centred(low: f32, high: f32, at_zero: f32) -> Self {
        let fraction = ((at_zero - low) / (high - low)).clamp(1e-6, 1.0 - 1e-6);
        Bounded {
            low,
            high,
            offset: (fraction / (1.0 - fraction)).ln(),
        }
    }

    #[inline(always)]
    pub fn value(&self, raw: f32) -> f32 {
        let s = 1.0 / (1.0 + fast_exp(-(raw + self.offset)));
        self.low + (self.high - self.low) * s
    }

    /// d value / d raw, from the value itself.
    pub fn slope(&self, value: f32) -> f32 {
        (value - self.low) * (self.high - value) / (self.high - self.low)
    }
}

/// log(1 - tanh(u)^2), computed without cancellation for large |u|.
#[inline(always)]
fn log_one_minus_tanh_squared(u: f32) -> f32 {
    let softplus = |x: f32| x.max(0.0) + log1p_unit(fast_exp(-x.abs()));
    2.0 * (std::f32::consts::LN_2 - u - softplus(-2.0 * u))
}

/// e^x (Cephes' expf: x = n ln 2 + r, a degree-7 polynomial in r, times 2^n), within 2 ulp
/// for x in [-87, 88] (clamped there). Branch-free plain arithmetic, so the loops that call it
/// vectorize, and every instruction set gives the same bits; libm's scalar expf was, with
/// log1pf, most of the policy head's time.
#[inline(always)]
#[allow(clippy::excessive_precision)] // the published coefficients, digit for digit
pub fn fast_exp(x: f32) -> f32 {
    // Adding 1.5 * 2^23 rounds to an integer (to nearest even) in the low mantissa bits.
    const ROUND: f32 = 12_582_912.0;
    let x = x.clamp(-87.0, 88.0);
    let t = x * std::f32::consts::LOG2_E + ROUND;
    let n = t - ROUND;
    let r = x - n * 0.693_359_375 - n * -2.121_944_4e-4;
    let p = 1.987_569_1e-4 * r + 1.398_199_9e-3;
    let p = p * r + 8.333_452e-3;
    let p = p * r + 4.166_579_6e-2;
    let p = p * r + 1.666_666_5e-1;
    let p = p * r + 5.000_000_1e-1;
    let y = p * r * r + r + 1.0;
    let exponent = (t.to_bits() as i32 - ROUND.to_bits() as i32 + 127) << 23;
    y * f32::from_bits(exponent as u32)
}

/// ln(1 + y) for y in [0, 1] (Cephes' logf polynomial on 1 + y = 2^e (1 + x), e in {0, 1}),
/// within 2 ulp; branch-free like [`fast_exp`].
#[inline(always)]
#[allow(clippy::excessive_precision)] // the published coefficients, digit for digit
fn log1p_unit(y: f32) -> f32 {
    let above = y > std::f32::consts::SQRT_2 - 1.0;
    let (x, e) = if above {
        ((y - 1.0) * 0.5, 1.0)
    } else {
        (y, 0.0)
    };
    let z = x * x;
    let p = 7.037_683_6e-2 * x - 1.151_461_0e-1;
    let p = p * x + 1.167_699_9e-1;
    let p = p * x - 1.242_014_1e-1;
    let p = p * x + 1.424_932_3e-1;
    let p = p * x - 1.666_805_8e-1;
    let p = p * x + 2.000_071_5e-1;
    let p = p * x - 2.499_999_4e-1;
    let p = p * x + 3.333_333_1e-1;
    let r = p * x * z + e * -2.121_944_4e-4 - 0.5 * z;
    x + r + e * 0.693_359_375
}

const HALF_LN_TAU: f32 = 0.918_938_5; // 0.5 * ln(2 pi)

/// Samples of the tanh-squashed diagonal Gaussian policy for a batch, with what the backward
/// pass needs. Network output rows are `[mean (A), raw log-std (A)]`.
#[derive(Clone, Debug)]
pub struct SquashedGaussian {
    pub act_dim: usize,
    pub log_std: Bounded,
    pub action: Vec<f32>,
    pub log_prob: Vec<f32>,
    noise: Vec<f32>,
    log_std_value: Vec<f32>,
    /// Each element's term of log pi, summed per row after the element-wise pass.
    log_prob_terms: Vec<f32>,
}

impl SquashedGaussian {
    pub fn new(act_dim: usize, capacity: usize, log_std: Bounded) -> Self {
        SquashedGaussian {
            act_dim,
            log_std,
            action: vec![0.0; capacity * act_dim],
            log_prob: vec![0.0; capacity],
            noise: vec![0.0; capacity * act_dim],
            log_std_value: vec![0.0; capacity * act_dim],
            log_prob_terms: vec![0.0; capacity * act_dim],
        }
    }

    /// a = tanh(mean + std * noise) (the reparameterized sample) and log pi(a | s) with the
    /// tanh change-of-variables correction, for the first `rows` rows.
    pub fn sample(&mut self, net_out: &[f32], noise: &[f32], rows: usize) {
        self.rows(rows).sample(net_out, noise);
    }

    /// The per-row buffers of the first `rows` rows.
    pub fn rows(&mut self, rows: usize) -> SampleRows<'_> {
        let a = self.act_dim;
        SampleRows {
            act_dim: a,
            log_std: self.log_std,
            action: &mut self.action[..rows * a],
            log_prob: &mut self.log_prob[..rows],
            noise: &mut self.noise[..rows * a],
            log_std_value: &mut self.log_std_value[..rows * a],
            log_prob_terms: &mut self.log_prob_terms[..rows * a],
        }
    }

    /// d loss / d net_out for rows `rows`, given d loss / d action and d loss / d log pi.
    pub fn backward(
        &self,
        rows: std::ops::Range<usize>,
        d_action: &[f32],
        d_log_prob: &[f32],
        d_net_out: &mut [f32],
    ) {
        let a = self.act_dim;
        for (k, r) in rows.enumerate() {
            let d_out = &mut d_net_out[k * 2 * a..(k + 1) * 2 * a];
            let dlp = d_log_prob[k];
            for j in 0..a {
                let idx = r * a + j;
                let act = self.action[idx];
                let ls = self.log_std_value[idx];
                // d log pi / d u = 2 tanh(u): the derivative of -log(1 - tanh(u)^2).
                let d_u = d_action[k * a + j] * (1.0 - act * act) + dlp * 2.0 * act;
                let d_ls = d_u * fast_exp(ls) * self.noise[idx] - dlp;
                d_out[j] = d_u;
                d_out[a + j] = d_ls * self.log_std.slope(ls);
            }
        }
    }

    /// The deterministic action tanh(mean).
    pub fn mean_action(net_out: &[f32], act_dim: usize, out: &mut [f32]) {
        for (row, o) in net_out
            .chunks_exact(2 * act_dim)
            .zip(out.chunks_exact_mut(act_dim))
        {
            for j in 0..act_dim {
                o[j] = row[j].tanh();
            }
        }
    }
}

/// The per-row buffers of a block of rows of a [`SquashedGaussian`], so two threads can sample
/// the two halves of a batch.
pub struct SampleRows<'a> {
    act_dim: usize,
    log_std: Bounded,
    action: &'a mut [f32],
    log_prob: &'a mut [f32],
    noise: &'a mut [f32],
    log_std_value: &'a mut [f32],
    log_prob_terms: &'a mut [f32],
}

impl<'a> SampleRows<'a> {
    /// Rows `..at` and `at..`.
    pub fn split_at(self, at: usize) -> (SampleRows<'a>, SampleRows<'a>) {
        let a = self.act_dim;
        let (action_a, action_b) = self.action.split_at_mut(at * a);
        let (log_prob_a, log_prob_b) = self.log_prob.split_at_mut(at);
        let (noise_a, noise_b) = self.noise.split_at_mut(at * a);
        let (ls_a, ls_b) = self.log_std_value.split_at_mut(at * a);
        let (terms_a, terms_b) = self.log_prob_terms.split_at_mut(at * a);
        let rows = |action, log_prob, noise, log_std_value, log_prob_terms| SampleRows {
            act_dim: a,
            log_std: self.log_std,
            action,
            log_prob,
            noise,
            log_std_value,
            log_prob_terms,
        };
        (
            rows(action_a, log_prob_a, noise_a, ls_a, terms_a),
            rows(action_b, log_prob_b, noise_b, ls_b, terms_b),
        )
    }

    /// [`SquashedGaussian::sample`] of these rows, from their network outputs and noise.
    pub fn sample(self, net_out: &[f32], noise: &[f32]) {
        Isa::detect().compiled_for(
            #[inline(always)]
            || self.sample_impl(net_out, noise),
        )
    }

    #[inline(always)]
    fn sample_impl(self, net_out: &[f32], noise: &[f32]) {
        let a = self.act_dim;
        let rows = self.log_prob.len();
        self.noise.copy_from_slice(&noise[..rows * a]);
        // Means into `action` and raw log-stds into `log_std_value`, so the element-wise pass
        // below runs over contiguous arrays (and vectorizes across rows).
        for ((out, mean), raw) in net_out
            .chunks_exact(2 * a)
            .zip(self.action.chunks_exact_mut(a))
            .zip(self.log_std_value.chunks_exact_mut(a))
        {
            mean.copy_from_slice(&out[..a]);
            raw.copy_from_slice(&out[a..]);
        }
        for (((action, ls), &eps), term) in self
            .action
            .iter_mut()
            .zip(self.log_std_value.iter_mut())
            .zip(self.noise.iter())
            .zip(self.log_prob_terms.iter_mut())
        {
            *ls = self.log_std.value(*ls);
            let u = *action + fast_exp(*ls) * eps;
            *action = fast_tanh(u);
            *term = -0.5 * eps * eps - *ls - HALF_LN_TAU - log_one_minus_tanh_squared(u);
        }
        for (log_prob, terms) in self
            .log_prob
            .iter_mut()
            .zip(self.log_prob_terms.chunks_exact(a))
        {
            *log_prob = terms.iter().fold(0.0, |sum, &t| sum + t);
        }
    }
}

/// Gaussian negative log-likelihood with bounded log-variance, averaged over rows and summed
/// over dimensions. Network output rows are `[mean (D), raw log-variance (D)]`. Writes
/// d loss / d net_out into `d_net_out` and returns the loss.
pub fn gaussian_nll(
    net_out: &[f32],
    target: &[f32],
    dim: usize,
    log_var: Bounded,
    d_net_out: &mut [f32],
) -> f32 {
    let rows = target.len() / dim;
    let scale = 1.0 / rows as f32;
    let mut total = 0.0f64;
    for r in 0..rows {
        let out = &net_out[r * 2 * dim..(r + 1) * 2 * dim];
        let d_out = &mut d_net_out[r * 2 * dim..(r + 1) * 2 * dim];
        for j in 0..dim {
            let lv = log_var.value(out[dim + j]);
            let err = out[j] - target[r * dim + j];
            let inv_var = (-lv).exp();
            total += (0.5 * (err * err * inv_var + lv) + HALF_LN_TAU) as f64;
            d_out[j] = err * inv_var * scale;
            d_out[dim + j] = 0.5 * (1.0 - err * err * inv_var) * scale * log_var.slope(lv);
        }
    }
    (total * scale as f64) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random_vec(rng: &mut Rng, len: usize, scale: f32) -> Vec<f32> {
        (0..len).map(|_| rng.symmetric(scale)).collect()
    }

    /// f64 reference of the same network, for finite differences without f32 noise.
    fn forward_f64(shape: MlpShape, p: &[f64], x: &[f64], rows: usize) -> Vec<f64> {
        let (i, h, o) = (shape.input, shape.hidden, shape.output);
        let off = shape.offsets();
        let mut out = vec![0.0; rows * o];
        for r in 0..rows {
            let xr = &x[r * i..(r + 1) * i];
            let z1: Vec<f64> = (0..h)
                .map(|j| p[off.b1 + j] + (0..i).map(|k| xr[k] * p[off.w1 + k * h + j]).sum::<f64>())
                .collect();
            let mean = z1.iter().sum::<f64>() / h as f64;
            let var = z1.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / h as f64;
            let h1: Vec<f64> = (0..h)
                .map(|j| {
                    let xhat = (z1[j] - mean) / (var + LAYER_NORM_EPS as f64).sqrt();
                    (p[off.ln_gain + j] * xhat + p[off.ln_bias + j]).tanh()
                })
                .collect();
            let h2: Vec<f64> = (0..h)
                .map(|j| {
                    (p[off.b2 + j] + (0..h).map(|k| h1[k] * p[off.w2 + k * h + j]).sum::<f64>())
                        .max(0.0)
                })
                .collect();
            for j in 0..o {
                out[r * o + j] =
                    p[off.b3 + j] + (0..h).map(|k| h2[k] * p[off.w3 + k * o + j]).sum::<f64>();
            }
        }
        out
    }

    #[test]
    fn passes_in_blocks_give_the_bits_of_whole_passes() {
        let mut rng = Rng::seed_from(12);
        for (shape, rows) in [
            (
                MlpShape {
                    input: 30,
                    hidden: 64,
                    output: 1,
                },
                250,
            ),
            (
                MlpShape {
                    input: 24,
                    hidden: 64,
                    output: 12,
                },
                2 * BLOCK_ROWS,
            ),
            (
                MlpShape {
                    input: 7,
                    hidden: 40,
                    output: 3,
                },
                13,
            ),
        ] {
            let mut net = Mlp::new(shape, &mut rng);
            // Non-trivial LayerNorm parameters, so a wrong row of x-hat or tanh shows.
            let o = shape.offsets();
            for p in &mut net.params[o.ln_gain..o.w2] {
                *p = rng.symmetric(1.5);
            }
            let x = random_vec(&mut rng, rows * shape.input, 2.0);
            let y = random_vec(&mut rng, rows * shape.output, 1.0);
            let loss_grad = |first_row: usize, out: &[f32], d_out: &mut [f32]| {
                for (k, (d, &v)) in d_out.iter_mut().zip(out).enumerate() {
                    *d = (v - y[first_row * shape.output + k]) / rows as f32;
                }
            };
            let mut whole = Activations::new(shape, rows);
            net.forward(&x, whole.view(rows));
            let out = whole.output(rows).to_vec();
            let mut d_out = vec![0.0; rows * shape.output];
            loss_grad(0, &out, &mut d_out);
            let mut grads = vec![0.0; shape.param_count()];
            net.backward(
                &x,
                whole.view(rows),
                &d_out,
                Some((&mut grads, false)),
                None,
            );

            let mut blocks = Activations::new(shape, rows);
            net.forward_output_only(&x, blocks.view(rows));
            assert_eq!(blocks.output(rows), &out[..], "{shape:?}: output only");
            let mut block_grads = vec![7.0; shape.param_count()];
            let mut block_d_out = vec![0.0; rows * shape.output];
            net.forward_backward(
                &x,
                blocks.view(rows),
                &mut block_d_out,
                &mut block_grads,
                loss_grad,
            );
            assert_eq!(
                blocks.output(rows),
                &out[..],
                "{shape:?}: forward_backward out"
            );
            assert_eq!(block_d_out, d_out, "{shape:?}: d_out");
            assert_eq!(block_grads, grads, "{shape:?}: gradients");
        }
    }

    #[test]
    fn mlp_gradients_match_finite_differences() {
        let mut rng = Rng::seed_from(1);
        let shape = MlpShape {
            input: 5,
            hidden: 8,
            output: 3,
        };
        let mut net = Mlp::new(shape, &mut rng);
        // Non-trivial LayerNorm parameters, so their gradients are exercised.
        let o = shape.offsets();
        for p in &mut net.params[o.ln_gain..o.w2] {
            *p += rng.symmetric(0.5);
        }
        let rows = 4;
        let x = random_vec(&mut rng, rows * shape.input, 1.0);
        let weights = random_vec(&mut rng, rows * shape.output, 1.0);
        // loss = sum(weights * out)
        let mut acts = Activations::new(shape, rows);
        net.forward(&x, acts.view(rows));
        let mut grads = vec![0.0; shape.param_count()];
        let mut dx = vec![0.0; rows * (shape.input - 2)];
        net.backward(
            &x,
            acts.view(rows),
            &weights,
            Some((&mut grads, false)),
            Some(InputGrad {
                first_column: 2,
                out: &mut dx,
            }),
        );
        let loss = |p: &[f64], x: &[f64]| -> f64 {
            forward_f64(shape, p, x, rows)
                .iter()
                .zip(&weights)
                .map(|(a, &w)| a * w as f64)
                .sum()
        };
        let p64: Vec<f64> = net.params.iter().map(|&v| v as f64).collect();
        let x64: Vec<f64> = x.iter().map(|&v| v as f64).collect();
        let h = 1e-6;
        for (k, &g) in grads.iter().enumerate() {
            let mut plus = p64.clone();
            plus[k] += h;
            let mut minus = p64.clone();
            minus[k] -= h;
            let fd = (loss(&plus, &x64) - loss(&minus, &x64)) / (2.0 * h);
            assert!(
                (fd - g as f64).abs() < 1e-3 * (1.0 + fd.abs()),
                "param {k}: fd {fd} vs {g}"
            );
        }
        for r in 0..rows {
            for c in 2..shape.input {
                let k = r * shape.input + c;
                let mut plus = x64.clone();
                plus[k] += h;
                let mut minus = x64.clone();
                minus[k] -= h;
                let fd = (loss(&p64, &plus) - loss(&p64, &minus)) / (2.0 * h);
                let g = dx[r * (shape.input - 2) + c - 2] as f64;
                assert!(
                    (fd - g).abs() < 1e-3 * (1.0 + fd.abs()),
                    "input {k}: fd {fd} vs {g}"
                );
            }
        }
        // Split rows, accumulate: same gradients as the whole batch.
        let mut split_grads = vec![0.0; shape.param_count()];
        let (first, second) = acts.view(rows).split_at(1);
        net.forward(&x, first);
        net.forward(&x[shape.input..], second);
        let (first, second) = acts.view(rows).split_at(1);
        net.backward(&x, first, &weights, Some((&mut split_grads, false)), None);
        net.backward(
            &x[shape.input..],
            second,
            &weights[shape.output..],
            Some((&mut split_grads, true)),
            None,
        );
        for (a, b) in grads.iter().zip(&split_grads) {
            assert!((a - b).abs() < 1e-5);
        }
    }

    #[test]
    fn squashed_gaussian_gradients_match_finite_differences() {
        let mut rng = Rng::seed_from(2);
        let act_dim = 3;
        let rows = 4;
        let bounds = Bounded::centred(-5.0, 2.0, 0.3f32.ln());
        let net_out = random_vec(&mut rng, rows * 2 * act_dim, 1.5);
        let mut noise = vec![0.0; rows * act_dim];
        rng.fill_normal(&mut noise);
        let w_act = random_vec(&mut rng, rows * act_dim, 1.0);
        let w_lp = random_vec(&mut rng, rows, 1.0);
        let loss = |out: &[f32]| -> f64 {
            let mut s = SquashedGaussian::new(act_dim, rows, bounds);
            s.sample(out, &noise, rows);
            s.action
                .iter()
                .zip(&w_act)
                .map(|(a, w)| (a * w) as f64)
                .sum::<f64>()
                + s.log_prob
                    .iter()
                    .zip(&w_lp)
                    .map(|(a, w)| (a * w) as f64)
                    .sum::<f64>()
        };
        let mut s = SquashedGaussian::new(act_dim, rows, bounds);
        s.sample(&net_out, &noise, rows);
        let mut d = vec![0.0; rows * 2 * act_dim];
        s.backward(0..rows, &w_act, &w_lp, &mut d);
        let h = 1e-2f32;
        for k in 0..net_out.len() {
            let mut plus = net_out.clone();
            plus[k] += h;
            let mut minus = net_out.clone();
            minus[k] -= h;
            let fd = (loss(&plus) - loss(&minus)) / (2.0 * h as f64);
            assert!(
                (fd - d[k] as f64).abs() < 2e-3 * (1.0 + fd.abs()),
                "out {k}: fd {fd} vs {}",
                d[k]
            );
        }
        // The density matches an independent f64 evaluation.
        for r in 0..rows {
            let mut lp = 0.0f64;
            for j in 0..act_dim {
                let ls = bounds.value(net_out[r * 2 * act_dim + act_dim + j]) as f64;
                let u =
                    net_out[r * 2 * act_dim + j] as f64 + ls.exp() * noise[r * act_dim + j] as f64;
                let eps = noise[r * act_dim + j] as f64;
                lp += -0.5 * eps * eps
                    - ls
                    - 0.5 * (2.0 * std::f64::consts::PI).ln()
                    - (1.0 - u.tanh().powi(2)).ln();
            }
            assert!((lp - s.log_prob[r] as f64).abs() < 1e-4 * (1.0 + lp.abs()));
        }
        assert!((bounds.value(0.0) - 0.3f32.ln()).abs() < 1e-6);
    }

    #[test]
    fn gaussian_nll_gradients_match_finite_differences_and_variance_is_bounded() {
        let mut rng = Rng::seed_from(3);
        let dim = 3;
        let rows = 5;
        let bounds = Bounded::centred(-8.0, 1.0, 0.0);
        let out = random_vec(&mut rng, rows * 2 * dim, 1.0);
        let target = random_vec(&mut rng, rows * dim, 1.0);
        let mut d = vec![0.0; out.len()];
        gaussian_nll(&out, &target, dim, bounds, &mut d);
        let mut scratch = vec![0.0; out.len()];
        let h = 1e-2f32;
        for k in 0..out.len() {
            let mut plus = out.clone();
            plus[k] += h;
            let mut minus = out.clone();
            minus[k] -= h;
            let fd = (gaussian_nll(&plus, &target, dim, bounds, &mut scratch) as f64
                - gaussian_nll(&minus, &target, dim, bounds, &mut scratch) as f64)
                / (2.0 * h as f64);
            assert!(
                (fd - d[k] as f64).abs() < 2e-3 * (1.0 + fd.abs()),
                "out {k}: fd {fd} vs {}",
                d[k]
            );
        }
        assert_eq!(bounds.value(1e9), 1.0);
        assert_eq!(bounds.value(-1e9), -8.0);
    }

    #[test]
    fn fast_exp_and_log1p_are_within_a_few_ulp_and_saturate() {
        let ulps = |got: f32, want: f64| (got as f64 - want) / (want.abs() * f32::EPSILON as f64);
        for k in 0..=200_000 {
            let x = -87.0 + 175.0 * k as f32 / 200_000.0;
            let e = ulps(fast_exp(x), (x as f64).exp());
            assert!(e.abs() <= 3.0, "exp({x}): {e} ulp");
            let y = k as f32 / 200_000.0;
            let want = (y as f64).ln_1p();
            let got = log1p_unit(y);
            assert!(
                (got as f64 - want).abs()
                    <= 3.0 * f32::EPSILON as f64 * want.max(f32::MIN_POSITIVE as f64),
                "log1p({y}) = {got}, expected {want}"
            );
        }
        assert_eq!(fast_exp(0.0), 1.0);
        assert_eq!(log1p_unit(0.0), 0.0);
        assert!(fast_exp(-1e9) > 0.0 && fast_exp(-1e9) < 1e-37);
        assert!(fast_exp(1e9).is_finite() && fast_exp(1e9) > 1e38);
        assert!(fast_exp(f32::NAN).is_nan());
    }

    #[test]
    fn fast_tanh_is_within_a_few_ulp_odd_and_saturates() {
        let mut worst = 0.0f64;
        for k in 0..=400_000 {
            let x = -10.0 + 20.0 * k as f32 / 400_000.0;
            let want = (x as f64).tanh();
            let got = fast_tanh(x);
            let ulp = (got as f64 - want).abs() / (want.abs().max(1e-30) * f32::EPSILON as f64);
            worst = worst.max(ulp);
            assert_eq!(fast_tanh(-x), -got, "tanh is odd at {x}");
        }
        assert!(worst <= 3.0, "worst error {worst} ulp");
        assert_eq!(fast_tanh(0.0), 0.0);
        assert_eq!(fast_tanh(1e9), fast_tanh(7.905_311));
        assert!(1.0 - fast_tanh(1e9) <= 2.0 * f32::EPSILON);
        assert!(fast_tanh(f32::NAN).is_nan());
    }

    #[test]
    fn adam_and_polyak_follow_their_formulas() {
        let mut adam = Adam::new(1, 0.1);
        let mut p = [1.0f32];
        adam.apply(&mut p, &[2.0]);
        // First Adam step moves by lr * sign(g) (up to eps).
        assert!((p[0] - 0.9).abs() < 1e-6);
        adam.apply(&mut p, &[-1.0]);
        let m = 0.9 * 0.2 - 0.1;
        let v = 0.999 * 0.004 + 0.001 * 1.0;
        let expected = 0.9 - 0.1 * (m / (1.0 - 0.81)) / ((v / (1.0 - 0.998001f32)).sqrt() + 1e-8);
        assert!((p[0] - expected).abs() < 1e-6);
        let mut target = [1.0f32, 2.0];
        polyak(&mut target, &[3.0, 4.0], 0.25);
        assert_eq!(target, [1.5, 2.5]);
    }
}
