//! The learner's run directory: the parameters used (`params.yaml`), `metrics.csv` and an MCAP
//! bag of every status, `evals.csv` (one row per evaluation round) and the learning curves.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _, Result};
use bags::{BagWriter, Compression, MessageType, Qos, WriterOptions};
use sac_eo_msgs::{LearnerStatus, RosMessage};

use super::{plot_learning_curves, CurvePoint, EvalRound, LearnerParams, NODE_NAME};
use crate::dds;
use crate::echo;
use crate::inputs::DropCounters;
use crate::raw::RawCdr;

/// The status bag's chunk in memory is closed and written out at least this often, which
/// bounds what a crash of the learner (SIGKILL, power aside) loses of it: the statuses of the
/// last second. metrics.csv is flushed per row.
pub const STATUS_BAG_FLUSH_INTERVAL: Duration = Duration::from_secs(1);

/// What a resumed run counts on from: read back from its metrics.csv, since the checkpoint
/// holds the agent's counters but not the node's.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Continued {
    /// Episodes learned up to the checkpoint (the last row at or before its steps).
    pub episodes: u32,
    /// Inputs rejected before the run stopped (its last row: those rejections happened).
    pub dropped: DropCounters,
    pub dropped_expert_states: u64,
}

/// The run directory: the parameters used, metrics.csv and an MCAP bag of the status topic.
pub struct RunDir {
    pub path: PathBuf,
    /// For a resumed run, the counters it continues from.
    pub continued: Continued,
    metrics: BufWriter<File>,
    /// evals.csv: one row per completed evaluation round.
    evaluations: BufWriter<File>,
    status_bag: Option<BagWriter>,
    /// When the status bag was last flushed.
    status_flushed: Instant,
    status_topic: bags::TopicId,
    status_type: Arc<MessageType>,
    wrote_header: bool,
    curve: Vec<CurvePoint>,
    /// The last status recorded, decoded, with its stamp: the run's final JSON line.
    last: Option<(u64, bags::Message)>,
}

impl RunDir {
    /// A new run directory, or for a run resumed from a checkpoint after `resumed_steps` learned
    /// steps the existing one, whose metrics are appended to and whose earlier status bags are
    /// kept (`status`, `status.1`, ...). The rows of metrics.csv and evals.csv after the
    /// checkpoint's steps (a run killed after its last checkpoint got that far) are removed
    /// first: the resumed run learns those steps again and writes them anew.
    pub fn create(params: &LearnerParams, resumed_steps: Option<u64>) -> Result<Self> {
        let resuming = resumed_steps.is_some();
        let path = params.run_dir.clone();
        let params_file = path.join("params.yaml");
        if params_file.exists() && !resuming {
            bail!(
                "run directory {} is in use (it has params.yaml): set another run_dir or --resume it",
                path.display()
            );
        }
        std::fs::create_dir_all(&path)
            .with_context(|| format!("cannot create run directory {}", path.display()))?;
        std::fs::write(
            &params_file,
            params.to_parameters().to_params_file(NODE_NAME),
        )
        .with_context(|| format!("cannot write {}", params_file.display()))?;
        let metrics_path = path.join("metrics.csv");
        let appending = resuming && metrics_path.exists();
        let mut continued = Continued::default();
        if let (Some(steps), true) = (resumed_steps, appending) {
            let metrics = trim_after(&metrics_path, steps)?;
            let cell = |row: &Option<Vec<String>>, name: &str| -> u64 {
                metrics
                    .column(name)
                    .and_then(|index| row.as_ref()?.get(index)?.parse().ok())
                    .unwrap_or(0)
            };
            continued = Continued {
                episodes: u32::try_from(cell(&metrics.last_kept, "episodes")).unwrap_or(u32::MAX),
                dropped: DropCounters {
                    wrong_size: cell(&metrics.last, "dropped_wrong_size"),
                    non_finite: cell(&metrics.last, "dropped_non_finite"),
                    unknown_env: cell(&metrics.last, "dropped_unknown_env"),
                    out_of_order: cell(&metrics.last, "dropped_out_of_order"),
                },
                dropped_expert_states: cell(&metrics.last, "dropped_expert_states"),
            };
            let evaluations = path.join(EVALUATIONS_FILE);
            let evaluations_removed = if evaluations.exists() {
                trim_after(&evaluations, steps)?.removed
            } else {
                0
            };
            if metrics.removed + evaluations_removed > 0 {
                eprintln!(
                    "learner: the checkpoint is at {steps} learned steps: {} rows of \
                     metrics.csv and {evaluations_removed} of {EVALUATIONS_FILE} after it \
                     removed (the resumed run learns those steps again)",
                    metrics.removed
                );
            }
        }
        let append = |name: &str| -> Result<(BufWriter<File>, bool)> {
            let file = path.join(name);
            let existed = file.exists();
            let opened = File::options()
                .create(true)
                .append(true)
                .open(&file)
                .with_context(|| format!("cannot open {}", file.display()))?;
            Ok((BufWriter::new(opened), existed))
        };
        let (metrics, _) = append("metrics.csv")?;
        let (mut evaluations, had_evaluations) = append(EVALUATIONS_FILE)?;
        if !had_evaluations {
            writeln!(evaluations, "{EVALUATIONS_HEADER}")?;
            evaluations.flush()?;
        }
        let status_dir = (0..)
            .map(|index| match index {
                0 => path.join("status"),
                index => path.join(format!("status.{index}")),
            })
            .find(|dir| !dir.exists())
            .expect("some status.N is free");
        let options = WriterOptions {
            compression: Compression::None,
            ..WriterOptions::default()
        };
        let mut status_bag = BagWriter::create(status_dir, options)?;
        let status_topic = status_bag.add_topic(
            dds::LEARNER_STATUS.name,
            &LearnerStatus::ros_type_name(),
            &LearnerStatus::full_definition(),
            &[Qos::reliable(dds::STATUS_HISTORY_DEPTH as u64)],
        )?;
        let status_type = echo::message_type(&LearnerStatus::ros_type_name())?;
        Ok(Self {
            path,
            continued,
            metrics,
            evaluations,
            status_bag: Some(status_bag),
            status_flushed: Instant::now(),
            status_topic,
            status_type,
            wrote_header: appending,
            curve: Vec::new(),
            last: None,
        })
    }

    pub fn record(&mut self, status: &LearnerStatus) -> Result<()> {
        self.curve.push(CurvePoint::from(status));
        let serialized = RawCdr::serialize(status)?.to_serialized();
        let stamp_ns = u64::try_from(status.header.stamp.as_nanos()).unwrap_or(0);
        if let Some(bag) = &mut self.status_bag {
            bag.write_raw(self.status_topic, stamp_ns, &serialized)?;
            if self.status_flushed.elapsed() >= STATUS_BAG_FLUSH_INTERVAL {
                bag.flush()?;
                self.status_flushed = Instant::now();
            }
        }
        let message = bags::decode(&self.status_type, &serialized)?;
        let cells = echo::csv_cells(&message);
        if !self.wrote_header {
            let names: Vec<&str> = cells.iter().map(|(name, _)| name.as_str()).collect();
            writeln!(self.metrics, "{}", names.join(","))?;
            self.wrote_header = true;
        }
        let values: Vec<&str> = cells.iter().map(|(_, value)| value.as_str()).collect();
        writeln!(self.metrics, "{}", values.join(","))?;
        self.metrics.flush()?;
        self.last = Some((stamp_ns, message));
        Ok(())
    }

    pub fn record_evaluation(&mut self, round: &EvalRound) -> Result<()> {
        let returns: Vec<String> = round.returns.iter().map(|r| format!("{r:.4}")).collect();
        writeln!(
            self.evaluations,
            "{},{},{},{:.4},{:.4},{},{},{},{},{},{},{}",
            round.env_steps,
            round.updates,
            round.returns.len(),
            round.mean_return(),
            round.std_return(),
            round.eps_k,
            round.delta_max,
            round.reference_disagreement,
            round.expert_disagreement,
            round.critic_agreement,
            round.partner_share,
            returns.join(" ")
        )?;
        self.evaluations.flush()?;
        Ok(())
    }

    /// Writes the plot and closes the status bag; returns the last recorded status as a JSON
    /// line in the `bag echo --json` layout.
    pub fn finish(mut self) -> Result<Option<String>> {
        self.metrics.flush()?;
        let plot = self.path.join("learning_curves.svg");
        plot_learning_curves(&self.curve, &plot).map_err(anyhow::Error::msg)?;
        if let Some(bag) = self.status_bag.take() {
            bag.finish()?;
        }
        Ok(self.last.map(|(stamp_ns, message)| {
            bags::json_line(
                dds::LEARNER_STATUS.name,
                stamp_ns,
                &LearnerStatus::ros_type_name(),
                &message,
            )
        }))
    }
}

/// A CSV file of the run directory after [`trim_after`].
struct Trimmed {
    header: Vec<String>,
    /// The last row whose env_steps is at most the checkpoint's.
    last_kept: Option<Vec<String>>,
    /// The last row before trimming.
    last: Option<Vec<String>>,
    removed: usize,
}

impl Trimmed {
    fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|cell| cell == name)
    }
}

/// Removes the rows of CSV file `path` (a header, then rows with an `env_steps` column) whose
/// env_steps exceeds `steps`; the file is replaced whole (written beside it, then renamed).
/// Rows that do not parse are kept.
fn trim_after(path: &Path, steps: u64) -> Result<Trimmed> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines();
    let header = lines.next().map(csv_split).unwrap_or_default();
    let mut trimmed = Trimmed {
        header,
        last_kept: None,
        last: None,
        removed: 0,
    };
    let Some(column) = trimmed.column("env_steps") else {
        return Ok(trimmed);
    };
    let mut kept = String::with_capacity(text.len());
    if let Some(first) = text.lines().next() {
        kept.push_str(first);
        kept.push('\n');
    }
    for line in lines.filter(|line| !line.is_empty()) {
        let row = csv_split(line);
        let after = row
            .get(column)
            .and_then(|cell| cell.parse::<u64>().ok())
            .is_some_and(|row_steps| row_steps > steps);
        if after {
            trimmed.removed += 1;
        } else {
            kept.push_str(line);
            kept.push('\n');
            trimmed.last_kept = Some(row.clone());
        }
        trimmed.last = Some(row);
    }
    if trimmed.removed > 0 {
        let partial = path.with_extension("csv.partial");
        std::fs::write(&partial, kept)
            .and_then(|()| std::fs::rename(&partial, path))
            .with_context(|| format!("cannot rewrite {}", path.display()))?;
    }
    Ok(trimmed)
}

/// The cells of one CSV line (RFC 4180 quoting, as [`echo::csv_cells`] writes it).
fn csv_split(line: &str) -> Vec<String> {
    let mut cells = vec![String::new()];
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        let cell = cells.last_mut().expect("one cell at least");
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                chars.next();
                cell.push('"');
            }
            '"' => quoted = !quoted,
            ',' if !quoted => cells.push(String::new()),
            c => cell.push(c),
        }
    }
    cells
}

const EVALUATIONS_FILE: &str = "evals.csv";
const EVALUATIONS_HEADER: &str =
    "env_steps,updates,episodes,eval_return,eval_std,eps_k,delta_max,reference_disagreement,expert_disagreement,critic_agreement,actor,returns";

/// The learned steps and mean return of the last evaluation round in a run directory's evals.csv.
pub fn last_evaluated(run_dir: &Path) -> Result<Option<(u64, f64)>> {
    let path = run_dir.join(EVALUATIONS_FILE);
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(None);
    };
    let Some(last) = text.lines().skip(1).filter(|line| !line.is_empty()).last() else {
        return Ok(None);
    };
    let cells: Vec<&str> = last.split(',').collect();
    let cell = |index: usize| cells.get(index).copied().unwrap_or_default();
    let steps = cell(0).parse().with_context(|| {
        format!(
            "{}: last row's env_steps {:?} is not a step count",
            path.display(),
            cell(0)
        )
    })?;
    let mean_return = cell(3).parse().with_context(|| {
        format!(
            "{}: last row's eval_return {:?} is not a number",
            path.display(),
            cell(3)
        )
    })?;
    Ok(Some((steps, mean_return)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_after_the_checkpoint_are_removed_and_counters_read_back() {
        let dir = std::env::temp_dir().join(format!("sac_eo_trim_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("metrics.csv");
        std::fs::write(
            &path,
            "phase,env_steps,episodes,dropped_unknown_env\n\
             training,100,4,0\n\
             \"a,b\",200,8,1\n\
             training,300,12,5\n\
             stopped,250,10,7\n",
        )
        .unwrap();
        let trimmed = trim_after(&path, 200).unwrap();
        assert_eq!(trimmed.removed, 2);
        assert_eq!(
            trimmed.last_kept.as_deref().unwrap(),
            ["a,b", "200", "8", "1"]
        );
        assert_eq!(
            trimmed.last.as_deref().unwrap(),
            ["stopped", "250", "10", "7"]
        );
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "phase,env_steps,episodes,dropped_unknown_env\ntraining,100,4,0\n\"a,b\",200,8,1\n"
        );
        assert_eq!(trim_after(&path, 200).unwrap().removed, 0);
        assert_eq!(csv_split("x,\"q\"\"\",,"), ["x", "q\"", "", ""]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
