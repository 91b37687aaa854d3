//! Benchmark (not a test): write N messages of Header + float64[24] to an uncompressed MCAP bag,
//! then read + decode them with this crate and with rosbags on the same file, and print msgs/s.
//!
//! `cargo run --release -p bags --bin bag_bench -- [--messages 1000000]`; the Python is
//! $SAC_EO_PYTHON or the repository's .venv/bin/python.

use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use bags::{
    decode, decode_into, parse_definition, Array, Bag, BagWriter, Compression, Message,
    MessageFilter, Qos, Value, WriterOptions,
};
use clap::Parser;

#[derive(Parser)]
struct Args {
    #[arg(long, default_value_t = 1_000_000)]
    messages: u64,
    /// Where to write the bag (default: a temporary folder, removed afterwards).
    #[arg(long)]
    dir: Option<PathBuf>,
    /// Skip the rosbags run.
    #[arg(long)]
    no_rosbags: bool,
}

const DEFINITION: &str = "std_msgs/Header header\nfloat64[24] data\n";

fn main() -> Result<()> {
    let args = Args::parse();
    let tmp = tempfile::tempdir()?;
    let dir = args
        .dir
        .clone()
        .unwrap_or_else(|| tmp.path().join("bench_bag"));
    let ty = parse_definition("bench_msgs/msg/Sample", DEFINITION)?;

    let start = Instant::now();
    let options = WriterOptions {
        compression: Compression::None,
        ..WriterOptions::default()
    };
    let mut writer = BagWriter::create(&dir, options)?;
    let topic = writer.add_topic_type("/bench", &ty, &[Qos::reliable(10)])?;
    let mut msg = Message::default_for(&ty);
    for i in 0..args.messages {
        let data: Vec<f64> = (0..24).map(|k| (i + k) as f64 * 0.5).collect();
        msg.set("data", Value::Array(Array::F64(data)))?;
        writer.write(topic, 1_000_000_000 + i * 1000, &msg)?;
    }
    writer.finish()?;
    let write_s = start.elapsed().as_secs_f64();
    let size: u64 = std::fs::read_dir(&dir)?
        .filter_map(|e| e.ok()?.metadata().ok())
        .map(|m| m.len())
        .sum();

    let start = Instant::now();
    let bag = Bag::open(&dir)?;
    let open_s = start.elapsed().as_secs_f64();
    let resolved = bag.message_type(0)?;
    let mut checksum = 0.0;
    let mut count = 0u64;
    for m in bag.messages(&MessageFilter::default()) {
        let msg = decode(&resolved.ty, m.data)?;
        if let Some(Value::Array(Array::F64(d))) = msg.fields.get(1) {
            checksum += d[23];
        }
        count += 1;
    }
    let read_s = start.elapsed().as_secs_f64();
    if count != args.messages {
        bail!("read {count} messages, wrote {}", args.messages);
    }
    let ours = count as f64 / read_s;

    // The same, decoding into one reused message (no allocation per message).
    let start = Instant::now();
    let bag = Bag::open(&dir)?;
    let resolved = bag.message_type(0)?;
    let mut reused = Message::unfilled(&resolved.ty);
    let mut checksum_reused = 0.0;
    for m in bag.messages(&MessageFilter::default()) {
        decode_into(&resolved.ty, m.data, &mut reused)?;
        if let Some(Value::Array(Array::F64(d))) = reused.fields.get(1) {
            checksum_reused += d[23];
        }
    }
    let reuse_s = start.elapsed().as_secs_f64();
    if checksum_reused != checksum {
        bail!("decode_into disagrees with decode");
    }

    println!(
        "bag_bench: {} messages of Header + float64[24], uncompressed MCAP, {:.1} MiB",
        count,
        size as f64 / 1048576.0
    );
    println!();
    println!("| reader | step | seconds | msgs/s |");
    println!("|---|---|---|---|");
    println!(
        "| bags (Rust) | write (encode + MCAP) | {write_s:.3} | {:.0} |",
        count as f64 / write_s
    );
    println!(
        "| bags (Rust) | open (index) | {open_s:.3} | {:.0} |",
        count as f64 / open_s
    );
    println!("| bags (Rust) | open + read + decode | {read_s:.3} | {ours:.0} |");
    println!(
        "| bags (Rust) | open + read + decode_into (reused message) | {reuse_s:.3} | {:.0} |",
        count as f64 / reuse_s
    );

    if !args.no_rosbags {
        let python = std::env::var_os("SAC_EO_PYTHON")
            .map(PathBuf::from)
            .unwrap_or_else(|| {
                PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../.venv/bin/python"))
            });
        let script = concat!(env!("CARGO_MANIFEST_DIR"), "/bench/rosbags_read.py");
        let output = Command::new(&python)
            .arg(script)
            .arg(&dir)
            .output()
            .with_context(|| format!("running {}", python.display()))?;
        if !output.status.success() {
            bail!(
                "rosbags run failed: {}",
                String::from_utf8_lossy(&output.stderr)
            );
        }
        let report: serde_json::Value = serde_json::from_slice(&output.stdout)?;
        let n = report["messages"].as_f64().unwrap_or(0.0);
        let iterate = report["iterate_s"].as_f64().unwrap_or(f64::NAN);
        let decode_s = report["decode_s"].as_f64().unwrap_or(f64::NAN);
        let theirs = n / decode_s;
        if (report["checksum"].as_f64().unwrap_or(0.0) - checksum).abs() > 1e-6 * checksum.abs() {
            bail!(
                "rosbags decoded different values (checksum {} vs {checksum})",
                report["checksum"]
            );
        }
        println!(
            "| rosbags | iterate (no decode) | {iterate:.3} | {:.0} |",
            n / iterate
        );
        println!("| rosbags | read + decode | {decode_s:.3} | {theirs:.0} |");
        println!();
        println!(
            "ratio read+decode bags/rosbags: {:.1}x (decode_into: {:.1}x)",
            ours / theirs,
            count as f64 / reuse_s / theirs
        );
    }
    Ok(())
}
