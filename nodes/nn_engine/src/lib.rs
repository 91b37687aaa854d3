//! A small, exact f32 engine for multilayer perceptrons: the matrix products (`gemm`, with
//! AVX-512, AVX2+FMA and portable kernels picked at run time), the layers with manual
//! backpropagation, the tanh-squashed Gaussian head and Gaussian NLL kernels, Adam and Polyak
//! averaging (`nn`), huge-page buffers (`memory`) and the seeded generator (`rng`).
//!
//! Every buffer is allocated when a network is built, so a training step allocates nothing,
//! and every instruction set gives the same bits. All of the project's `unsafe` outside
//! third_party lives here (the kernels, their dispatch, `madvise`, the counting allocator that
//! tests use to show it). See README.md.
//!
//! ```
//! use nn_engine::nn::{Activations, Adam, Mlp, MlpShape};
//! use nn_engine::rng::Rng;
//!
//! let shape = MlpShape { input: 3, hidden: 16, output: 1 };
//! let mut rng = Rng::seed_from(0);
//! let mut net = Mlp::new(shape, &mut rng);
//! let mut acts = Activations::new(shape, 8); // buffers for up to 8 rows, allocated once
//! let mut grads = vec![0.0; shape.param_count()];
//! let mut adam = Adam::new(shape.param_count(), 1e-3);
//!
//! let rows = 4;
//! let x = vec![0.5; rows * shape.input]; // row-major
//! net.forward(&x, acts.view(rows));
//! let d_out: Vec<f32> = acts.output(rows).iter().map(|y| 2.0 * y).collect(); // d(y^2)/dy
//! net.backward(&x, acts.view(rows), &d_out, Some((&mut grads, false)), None);
//! adam.apply(&mut net.params, &grads);
//! ```
pub mod counting_alloc;
pub mod gemm;
mod isa;
pub mod memory;
pub mod nn;
pub mod rng;

pub use isa::Isa;
