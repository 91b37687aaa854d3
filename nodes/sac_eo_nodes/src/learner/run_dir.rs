//! The learner's run directory: the parameters used (`params.yaml`), `metrics.csv` and an MCAP
//! bag of every status, `evals.csv` (one row per evaluation round) and the learning curves.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{bail, Context as _, Result};
use bags::{BagWriter, Compression, MessageType, Qos, WriterOptions};
use sac_eo_msgs::{LearnerStatus, RosMessage};

use super::{plot_learning_curves, CurvePoint, EvalRound, LearnerParams, NODE_NAME};
use crate::dds;
use crate::echo;
use crate::raw::RawCdr;

/// The run directory: the parameters used, metrics.csv and an MCAP bag of the status topic.
pub struct RunDir {
    pub path: PathBuf,
    metrics: BufWriter<File>,
    /// evals.csv: one row per completed evaluation round.
    evaluations: BufWriter<File>,
    status_bag: Option<BagWriter>,
    status_topic: bags::TopicId,
    status_type: Arc<MessageType>,
    wrote_header: bool,
    curve: Vec<CurvePoint>,
    /// The last status recorded, decoded, with its stamp: the run's final JSON line.
    last: Option<(u64, bags::Message)>,
}

impl RunDir {
    /// A new run directory, or with `resuming` the existing one, whose metrics are appended to
    /// and whose earlier status bags are kept (`status`, `status.1`, ...).
    pub fn create(params: &LearnerParams, resuming: bool) -> Result<Self> {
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
            metrics,
            evaluations,
            status_bag: Some(status_bag),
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
            round.actor,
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
