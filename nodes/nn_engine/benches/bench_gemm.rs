//! The matrix products of one MLP layer (`Y = X W + b`, `dX = dY W^T`, `dW = X^T dY`) on every
//! instruction set this CPU has, single-threaded. Prints GFLOP/s of the fastest of `--reps`
//! repetitions (the fastest is the least disturbed on a shared machine) and of the median.

use std::time::Instant;

use anyhow::Result;
use clap::Parser;
use nn_engine::gemm::{Dims, Epilogue, Isa, Operand, Workspace};
use nn_engine::rng::Rng;

#[derive(Parser)]
#[command(about = "GFLOP/s of the MLP layer products per instruction set")]
struct Args {
    /// Rows of the batch (m of the forward product).
    #[arg(long, value_delimiter = ',', default_value = "128,256,512,1024")]
    rows: Vec<usize>,
    /// Layer width (fan-in = fan-out).
    #[arg(long, default_value_t = 256)]
    width: usize,
    /// Timed repetitions per product.
    #[arg(long, default_value_t = 50)]
    reps: usize,
    /// Passed by `cargo bench` to every bench target; ignored.
    #[arg(long, hide = true)]
    bench: bool,
}

fn main() -> Result<()> {
    let args = Args::parse();
    let mut rng = Rng::seed_from(1);
    let w = args.width;
    let isas: Vec<Isa> = [Isa::Avx512, Isa::Avx2Fma, Isa::Portable]
        .into_iter()
        .filter(|isa| isa.is_available())
        .collect();
    println!(
        "GFLOP/s, single thread, width {w}: best [median] of {} repetitions",
        args.reps
    );
    println!(
        "{:>6} | {:>9} | {:>17} | {:>17} | {:>17}",
        "rows", "isa", "Y = XW + b", "dX = dY W^T", "dW = X^T dY"
    );
    for &rows in &args.rows {
        let mut random =
            |len: usize| -> Vec<f32> { (0..len).map(|_| rng.symmetric(1.0)).collect() };
        let (x, weights, bias, dy) = (random(rows * w), random(w * w), random(w), random(rows * w));
        let mut out_rows = vec![0.0; rows * w];
        let mut out_weights = vec![0.0; w * w];
        for &isa in &isas {
            let mut ws = Workspace::with_isa(isa, w);
            let flops = 2.0 * (rows * w * w) as f64;
            let mut time = |run: &mut dyn FnMut(&mut Workspace)| -> String {
                run(&mut ws);
                let mut times: Vec<f64> = (0..args.reps)
                    .map(|_| {
                        let start = Instant::now();
                        run(&mut ws);
                        start.elapsed().as_secs_f64()
                    })
                    .collect();
                times.sort_by(f64::total_cmp);
                let gflops = |t: f64| flops / t / 1e9;
                format!(
                    "{:.1} [{:.1}]",
                    gflops(times[0]),
                    gflops(times[times.len() / 2])
                )
            };
            let forward = time(&mut |ws| {
                ws.gemm(
                    Dims {
                        m: rows,
                        k: w,
                        n: w,
                    },
                    Operand::Rows(&x),
                    Operand::Rows(&weights),
                    &mut out_rows,
                    Epilogue::Bias(&bias),
                )
            });
            let input_grad = time(&mut |ws| {
                ws.gemm(
                    Dims {
                        m: rows,
                        k: w,
                        n: w,
                    },
                    Operand::Rows(&dy),
                    Operand::Transposed(&weights),
                    &mut out_rows,
                    Epilogue::Overwrite,
                )
            });
            let weight_grad = time(&mut |ws| {
                ws.gemm(
                    Dims {
                        m: w,
                        k: rows,
                        n: w,
                    },
                    Operand::Transposed(&x),
                    Operand::Rows(&dy),
                    &mut out_weights,
                    Epilogue::Overwrite,
                )
            });
            println!(
                "{rows:>6} | {:>9} | {forward:>17} | {input_grad:>17} | {weight_grad:>17}",
                format!("{isa:?}")
            );
        }
    }
    Ok(())
}
