//! One full SAC update (two critics with targets, actor through both critics, temperature,
//! Polyak averaging; 256-256 networks with LayerNorm+tanh after layer 1; obs 24, act 6 unless
//! `--obs-dim`/`--act-dim` say otherwise) in this engine, PyTorch and JAX-jit, timed in one
//! invocation. Prints a table and, as the last line,
//! `{"batch_256": {"ours_ms": .., "torch_ms": .., "jax_ms": ..}, "batch_1024": {...}}` (medians).
//!
//! `--mode sac_eo` times this engine alone (the peers have no SAC-EO) with the learner's default
//! SAC-EO configuration instead: each update with its expert term (and the second actor), and
//! the trajectory start (model epochs over a full D^m, the paper's 1e5 transitions, and the
//! trust pass over D^e) amortized over `--episode-length` env steps, and the sampled action of
//! one observation; `ours_ms` is their sum per env step, and the JSON adds each phase
//! (`update_ms`, `act_ms`, `trajectory_start_ms`, of it `trust_ms` and `model_epochs_ms`).
//!
//! Python: `$SAC_EO_PYTHON`, else the repository venv (`.venv/bin/python`); the scripts are
//! nodes/sac_eo/bench/{torch,jax}_update.py.

use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Parser;
use sac_eo::{ExpertWeighting, SacEo, SacEoConfig, Transition};

#[derive(Parser)]
#[command(about = "Time one full SAC update: this engine vs PyTorch vs JAX-jit")]
struct Args {
    /// Print the final JSON line (always printed; kept for the documented invocation).
    #[arg(long)]
    json: bool,
    /// Batch sizes to time (comma-separated).
    #[arg(
        long,
        alias = "batch",
        value_delimiter = ',',
        default_value = "256,1024"
    )]
    batches: Vec<usize>,
    /// Observation dimension.
    #[arg(long, default_value_t = 24)]
    obs_dim: usize,
    /// Action dimension.
    #[arg(long, default_value_t = 6)]
    act_dim: usize,
    /// Timed updates per engine and batch size (after the warm-up), over all rounds.
    #[arg(long, default_value_t = 150)]
    iters: usize,
    /// Untimed updates before each round's timed ones.
    #[arg(long, default_value_t = 20)]
    warmup: usize,
    /// The engines take turns this many times per batch size, so a change in the machine's
    /// load (it is shared) hits all of them alike; medians are over all rounds' updates.
    #[arg(long, default_value_t = 3)]
    rounds: usize,
    /// Threads for every engine.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Skip PyTorch and JAX (time this engine only).
    #[arg(long)]
    ours_only: bool,
    /// Which update: plain SAC (against the peers) or SAC-EO per env step (this engine only).
    #[arg(long, value_enum, default_value_t = Mode::Sac)]
    mode: Mode,
    /// SAC-EO: env steps per trajectory, over which a trajectory start's model training counts.
    #[arg(long, default_value_t = 1000)]
    episode_length: usize,
    /// SAC-EO: transitions in D^m when the models train (its capacity in the learner's default).
    #[arg(long, default_value_t = 100_000)]
    model_buffer: usize,
    /// SAC-EO: timed trajectory starts per batch size.
    #[arg(long, default_value_t = 2)]
    trajectory_starts: usize,
    /// SAC-EO: expert states in D^e (the paper's N, 4e3).
    #[arg(long, default_value_t = 4000)]
    expert_states: usize,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Mode {
    Sac,
    #[value(name = "sac_eo")]
    SacEo,
}

/// Per-update times of one engine over all rounds, and each round's median.
#[derive(Default)]
struct Samples {
    times_ms: Vec<f64>,
    round_medians_ms: Vec<f64>,
}

#[derive(Clone, Copy)]
struct Timing {
    median_ms: f64,
    p10_ms: f64,
    p90_ms: f64,
    /// Slowest round median / fastest round median.
    round_spread: f64,
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    let k = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[k]
}

impl Samples {
    /// This engine's round medians over `other`'s, round by round (the two ran one after the
    /// other, so a change of the shared machine's load mostly hits both of a pair): the median
    /// ratio, and the smallest and largest.
    fn round_ratios(&self, other: &Samples) -> Option<(f64, f64, f64)> {
        let mut ratios: Vec<f64> = self
            .round_medians_ms
            .iter()
            .zip(&other.round_medians_ms)
            .map(|(ours, theirs)| ours / theirs)
            .collect();
        ratios.sort_by(f64::total_cmp);
        let (&min, &max) = (ratios.first()?, ratios.last()?);
        Some((percentile(&ratios, 0.5), min, max))
    }

    fn add_round(&mut self, mut times: Vec<f64>) {
        times.sort_by(f64::total_cmp);
        self.round_medians_ms.push(percentile(&times, 0.5));
        self.times_ms.extend(times);
    }

    fn timing(mut self) -> Timing {
        self.times_ms.sort_by(f64::total_cmp);
        self.round_medians_ms.sort_by(f64::total_cmp);
        let rounds = &self.round_medians_ms;
        Timing {
            median_ms: percentile(&self.times_ms, 0.5),
            p10_ms: percentile(&self.times_ms, 0.1),
            p90_ms: percentile(&self.times_ms, 0.9),
            round_spread: rounds[rounds.len() - 1] / rounds[0],
        }
    }
}

/// An agent of `config` with `transitions` random ones stored (so in D and in D^m).
fn filled_agent(config: SacEoConfig, transitions: usize, args: &Args) -> Result<SacEo> {
    let mut agent = SacEo::new(config, args.obs_dim, args.act_dim)?;
    let mut rng = nn_engine::rng::Rng::seed_from(1);
    let mut obs = vec![0.0; args.obs_dim];
    let mut next = vec![0.0; args.obs_dim];
    let mut action = vec![0.0; args.act_dim];
    for _ in 0..transitions {
        rng.fill_normal(&mut obs);
        rng.fill_normal(&mut next);
        for a in &mut action {
            *a = rng.symmetric(1.0);
        }
        agent.store_transition(&Transition {
            observation: &obs,
            action: &action,
            reward: rng.symmetric(1.0),
            next_observation: &next,
            terminal: false,
        })?;
    }
    Ok(agent)
}

/// Per-update times (ms) of `agent`: `iters` after `args.warmup` untimed ones.
fn time_updates(agent: &mut SacEo, iters: usize, args: &Args) -> Vec<f64> {
    let mut times = Vec::with_capacity(iters);
    for i in 0..args.warmup + iters {
        let start = Instant::now();
        agent.update();
        if i >= args.warmup {
            times.push(start.elapsed().as_secs_f64() * 1e3);
        }
    }
    times
}

fn time_ours(batch: usize, iters: usize, args: &Args) -> Result<Vec<f64>> {
    let config = SacEoConfig {
        batch_size: batch,
        expert_weighting: ExpertWeighting::Sac,
        learning_starts: 1,
        replay_capacity: 4 * batch,
        model_buffer_capacity: 1,
        threads: args.threads,
        ..Default::default()
    };
    let mut agent = filled_agent(config, 4 * batch, args)?;
    agent.start_trajectory();
    Ok(time_updates(&mut agent, iters, args))
}

/// Medians (ms) of SAC-EO's phases, as the learner runs them.
struct SacEoPhases {
    /// One update (expert term, both actors).
    update_ms: f64,
    /// A trajectory start: model epochs over D^m, then the trust pass over D^e and D^e_b.
    trajectory_start_ms: f64,
    /// A trajectory start with `model_epochs` 0: the trust pass (delta_max, d_ref, w(s)) and
    /// D^e_b alone; the model epochs are the rest.
    trust_ms: f64,
    /// Sampled actions for one observation (the learner acts every env step).
    act_ms: f64,
}

/// SAC-EO's phases with D^m full (`--model-buffer` transitions) and `--expert-states` in D^e.
fn time_sac_eo(batch: usize, iters: usize, args: &Args) -> Result<SacEoPhases> {
    let config = SacEoConfig {
        batch_size: batch,
        learning_starts: 1,
        replay_capacity: args.model_buffer,
        model_buffer_capacity: args.model_buffer,
        threads: args.threads,
        ..Default::default()
    };
    let mut rng = nn_engine::rng::Rng::seed_from(2);
    let expert: Vec<Vec<f32>> = (0..args.expert_states)
        .map(|_| {
            let mut state = vec![0.0; args.obs_dim];
            rng.fill_normal(&mut state);
            state
        })
        .collect();
    let trajectory_starts = |config: SacEoConfig, then_update: bool| -> Result<_> {
        let mut agent = filled_agent(config, args.model_buffer, args)?;
        agent.add_expert_trajectory(&expert)?;
        let (mut starts, mut updates) = (Vec::new(), Vec::new());
        for _ in 0..args.trajectory_starts.max(1) {
            let start = Instant::now();
            agent.start_trajectory();
            starts.push(start.elapsed().as_secs_f64() * 1e3);
            if then_update {
                updates.extend(time_updates(&mut agent, iters, args));
            }
        }
        Ok((agent, median(starts), updates))
    };
    let (mut agent, trajectory_start_ms, updates) = trajectory_starts(config.clone(), true)?;
    let (_, trust_ms, _) = trajectory_starts(
        SacEoConfig {
            model_epochs: 0,
            ..config
        },
        false,
    )?;
    let observation = vec![0.1; args.obs_dim];
    let mut action = vec![0.0; args.act_dim];
    let mut acts = Vec::with_capacity(iters);
    for _ in 0..args.warmup + iters {
        let start = Instant::now();
        agent.act(&observation, false, &mut action)?;
        acts.push(start.elapsed().as_secs_f64() * 1e3);
    }
    Ok(SacEoPhases {
        update_ms: median(updates),
        trajectory_start_ms,
        trust_ms,
        act_ms: median(acts[args.warmup..].to_vec()),
    })
}

/// Floating-point operations of one trajectory start's model epochs: per model and D^m sample,
/// the forward pass of [s, a] -> hidden -> hidden -> (mean, log-variance) and the backward pass
/// (every layer's weight gradient, the input gradients of all layers but the first), two per
/// multiply-add; the element-wise passes are left out (a lower bound).
fn model_epochs_flops(args: &Args) -> f64 {
    let config = SacEoConfig::default();
    let (input, hidden, output) = (args.obs_dim + args.act_dim, config.hidden, 2 * args.obs_dim);
    let forward = input * hidden + hidden * hidden + hidden * output;
    let backward = forward + hidden * output + hidden * hidden;
    let samples = config.model_epochs * args.model_buffer * 2;
    2.0 * (forward + backward) as f64 * samples as f64
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    percentile(&values, 0.5)
}

/// `--mode sac_eo`: a table of this engine's SAC-EO costs and the JSON line.
fn report_sac_eo(args: &Args, iters: usize) -> Result<()> {
    println!(
        "SAC-EO per env step (the learner's default config), obs {}, act {}, {} threads, D^m {} \
         transitions, D^e {} states, a trajectory start's cost over {} env steps; medians",
        args.obs_dim,
        args.act_dim,
        args.threads,
        args.model_buffer,
        args.expert_states,
        args.episode_length
    );
    let flops = model_epochs_flops(args);
    println!(
        "model epochs: {:.1} GFLOP per trajectory start (10 epochs, both models; the products \
         only)",
        flops / 1e9
    );
    println!(
        "{:>6} | {:>10} | {:>8} | {:>21} | {:>15} | {:>17} | {:>16}",
        "batch",
        "update ms",
        "act ms",
        "trajectory start ms",
        "of it: trust ms",
        "epochs GFLOP/s",
        "per env step ms"
    );
    let mut summary = serde_json::Map::new();
    for &batch in &args.batches {
        let phases = time_sac_eo(batch, iters, args)?;
        let per_step_ms = phases.update_ms
            + phases.act_ms
            + phases.trajectory_start_ms / args.episode_length as f64;
        let epochs_ms = phases.trajectory_start_ms - phases.trust_ms;
        println!(
            "{batch:>6} | {:>10.2} | {:>8.3} | {:>21.1} | {:>15.1} | {:>17.1} | {per_step_ms:>16.2}",
            phases.update_ms,
            phases.act_ms,
            phases.trajectory_start_ms,
            phases.trust_ms,
            flops / epochs_ms / 1e6
        );
        summary.insert(
            format!("batch_{batch}"),
            serde_json::json!({
                "ours_ms": per_step_ms,
                "update_ms": phases.update_ms,
                "act_ms": phases.act_ms,
                "trajectory_start_ms": phases.trajectory_start_ms,
                "trust_ms": phases.trust_ms,
                "model_epochs_ms": epochs_ms,
                "model_epochs_gflop": flops / 1e9,
            }),
        );
    }
    println!("{}", serde_json::Value::Object(summary));
    Ok(())
}

fn python() -> PathBuf {
    std::env::var_os("SAC_EO_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python"))
}

fn time_python(script: &str, batch: usize, iters: usize, args: &Args) -> Result<Vec<f64>> {
    let bench_dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("bench");
    let python = python();
    let output = Command::new(&python)
        .arg(bench_dir.join(script))
        .args(["--batch", &batch.to_string()])
        .args(["--obs", &args.obs_dim.to_string()])
        .args(["--act", &args.act_dim.to_string()])
        .args(["--iters", &iters.to_string()])
        .args(["--warmup", &args.warmup.to_string()])
        .args(["--threads", &args.threads.to_string()])
        .env("PYTHONPATH", &bench_dir)
        .env("OMP_NUM_THREADS", args.threads.to_string())
        .output()
        .with_context(|| {
            format!(
                "running {} {script} (set SAC_EO_PYTHON to another interpreter)",
                python.display()
            )
        })?;
    if !output.status.success() {
        bail!(
            "{script} failed ({}): {}",
            output.status,
            String::from_utf8_lossy(&output.stderr)
        );
    }
    let stdout = String::from_utf8_lossy(&output.stdout);
    let line = stdout.lines().last().context("no output")?;
    let value: serde_json::Value =
        serde_json::from_str(line).with_context(|| format!("{script} printed {line:?}"))?;
    value["times_ms"]
        .as_array()
        .and_then(|times| {
            times
                .iter()
                .map(|t| t.as_f64())
                .collect::<Option<Vec<f64>>>()
        })
        .with_context(|| format!("{script}: no times_ms list in {line}"))
}

fn main() -> Result<()> {
    let args = Args::parse();
    let rounds = args.rounds.max(1);
    let iters = args.iters.div_ceil(rounds);
    if args.mode == Mode::SacEo {
        return report_sac_eo(&args, iters);
    }
    let mut summary = serde_json::Map::new();
    println!(
        "full SAC update, obs {}, act {}, 256-256 LayerNorm+tanh, {} threads, {} rounds x {iters} timed updates",
        args.obs_dim, args.act_dim, args.threads, rounds
    );
    println!("median [p10, p90] ms over all rounds; spread = slowest / fastest round median;");
    println!("by round: median [min-max] over rounds of ours / theirs within the round");
    println!(
        "{:>6} | {:>29} | {:>29} | {:>29} | {:>8} | {:>10} | {:>18} | {:>18}",
        "batch",
        "ours",
        "pytorch",
        "jax-jit",
        "ours/jax",
        "ours/torch",
        "by round ours/jax",
        "by round ours/torch"
    );
    for &batch in &args.batches {
        let (mut ours, mut torch, mut jax) =
            (Samples::default(), Samples::default(), Samples::default());
        for _ in 0..rounds {
            ours.add_round(time_ours(batch, iters, &args)?);
            if !args.ours_only {
                torch.add_round(time_python("torch_update.py", batch, iters, &args)?);
                jax.add_round(time_python("jax_update.py", batch, iters, &args)?);
            }
        }
        let by_round = |other: &Samples| {
            ours.round_ratios(other)
                .map(|(median, min, max)| format!("{median:.2} [{min:.2}-{max:.2}]"))
                .unwrap_or_else(|| "-".into())
        };
        let (jax_by_round, torch_by_round) = (by_round(&jax), by_round(&torch));
        let ours = ours.timing();
        let (torch, jax) = if args.ours_only {
            (None, None)
        } else {
            (Some(torch.timing()), Some(jax.timing()))
        };
        let cell = |t: &Option<Timing>| {
            t.as_ref()
                .map(|t| {
                    format!(
                        "{:.2} [{:.2}, {:.2}] x{:.2}",
                        t.median_ms, t.p10_ms, t.p90_ms, t.round_spread
                    )
                })
                .unwrap_or_else(|| "-".into())
        };
        let ratio = |t: &Option<Timing>| {
            t.as_ref()
                .map(|t| format!("{:.2}", ours.median_ms / t.median_ms))
                .unwrap_or_else(|| "-".into())
        };
        println!(
            "{batch:>6} | {:>29} | {:>29} | {:>29} | {:>8} | {:>10} | {:>18} | {:>18}",
            cell(&Some(ours)),
            cell(&torch),
            cell(&jax),
            ratio(&jax),
            ratio(&torch),
            jax_by_round,
            torch_by_round
        );
        let ms = |t: &Option<Timing>| {
            t.as_ref()
                .map(|t| serde_json::json!(t.median_ms))
                .unwrap_or(serde_json::Value::Null)
        };
        summary.insert(
            format!("batch_{batch}"),
            serde_json::json!({"ours_ms": ours.median_ms, "torch_ms": ms(&torch), "jax_ms": ms(&jax)}),
        );
    }
    println!("{}", serde_json::Value::Object(summary));
    Ok(())
}
