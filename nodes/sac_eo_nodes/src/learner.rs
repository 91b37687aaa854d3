//! The learner node's own parameters and the bookkeeping behind its status topic. The learning
//! itself belongs to the `sac_eo` core crate; this is the node around it.

use std::collections::HashMap;
use std::net::IpAddr;
use std::path::PathBuf;
use std::time::Instant;

use sac_eo_msgs::{Header, LearnerStatus, Transition};

use crate::dds::{self, DdsError, DdsOptions};
use crate::inputs::DropCounters;
use crate::ros_args::{ParamError, ParamValue, Parameters};

/// The node name `ros2 run` gives it unless `-r __node:=` says otherwise.
pub const NODE_NAME: &str = "learner";

pub const DOMAIN_ID: &str = "domain_id";
pub const DDS_NETWORKS: &str = "dds_networks";
pub const RUN_DIR: &str = "run_dir";
pub const STATUS_RATE_HZ: &str = "status_rate_hz";

/// Every parameter the node reads; any other name in a params file or `-p` is an error.
pub const PARAMETERS: &[&str] = &[DOMAIN_ID, DDS_NETWORKS, RUN_DIR, STATUS_RATE_HZ];

#[derive(Debug, Clone, PartialEq)]
pub struct LearnerParams {
    /// DDS domain; unset means `ROS_DOMAIN_ID` (else 0).
    pub domain_id: Option<u16>,
    /// Interfaces DDS may use; unset means `SAC_EO_DDS_NETWORKS` (else 127.0.0.1).
    pub dds_networks: Option<Vec<IpAddr>>,
    /// Where checkpoints, the parameters used and metrics go.
    pub run_dir: PathBuf,
    /// Status messages per second (one is also published after every episode).
    pub status_rate_hz: f64,
}

fn bad(parameters: &Parameters, name: &str, reason: String) -> ParamError {
    ParamError::BadValue {
        name: name.to_owned(),
        origin: parameters.origin(name).unwrap_or("default").to_owned(),
        reason,
    }
}

impl LearnerParams {
    /// Reads the node's parameters; `default_run_dir` is used when `run_dir` is not given.
    pub fn from_parameters(
        parameters: &Parameters,
        default_run_dir: PathBuf,
    ) -> Result<Self, ParamError> {
        parameters.reject_unknown(PARAMETERS)?;
        let domain_id = parameters
            .u64(DOMAIN_ID)?
            .map(|value| {
                u16::try_from(value)
                    .ok()
                    .filter(|&id| id <= dds::MAX_DOMAIN_ID)
                    .ok_or_else(|| {
                        bad(
                            parameters,
                            DOMAIN_ID,
                            format!("{value} is not a domain id 0..={}", dds::MAX_DOMAIN_ID),
                        )
                    })
            })
            .transpose()?;
        let dds_networks = parameters
            .string_array(DDS_NETWORKS)?
            .map(|networks| {
                dds::parse_networks(&networks.join(","), DDS_NETWORKS)
                    .map_err(|error| bad(parameters, DDS_NETWORKS, error.to_string()))
            })
            .transpose()?;
        let run_dir = parameters
            .string(RUN_DIR)?
            .map_or(default_run_dir, PathBuf::from);
        let status_rate_hz = parameters.f64(STATUS_RATE_HZ)?.unwrap_or(2.0);
        if !(status_rate_hz.is_finite() && status_rate_hz > 0.0) {
            return Err(bad(
                parameters,
                STATUS_RATE_HZ,
                format!("{status_rate_hz} is not a positive rate"),
            ));
        }
        Ok(Self {
            domain_id,
            dds_networks,
            run_dir,
            status_rate_hz,
        })
    }

    /// The parameters as resolved, for the run directory's `params.yaml`.
    pub fn to_parameters(&self) -> Parameters {
        let mut parameters = Parameters::default();
        let mut set = |name: &str, value| parameters.set(name, value, "resolved".to_owned());
        if let Some(domain_id) = self.domain_id {
            set(DOMAIN_ID, ParamValue::Integer(domain_id.into()));
        }
        if let Some(networks) = &self.dds_networks {
            set(
                DDS_NETWORKS,
                ParamValue::StringArray(networks.iter().map(ToString::to_string).collect()),
            );
        }
        set(
            RUN_DIR,
            ParamValue::String(self.run_dir.display().to_string()),
        );
        set(STATUS_RATE_HZ, ParamValue::Double(self.status_rate_hz));
        parameters
    }

    pub fn dds_options(&self) -> Result<DdsOptions, DdsError> {
        DdsOptions::from_env_with(self.domain_id, self.dds_networks.clone())
    }
}

/// Progress as the status topic reports it: steps, episodes and their returns, rates.
#[derive(Debug)]
pub struct StatusTracker {
    phase: &'static str,
    env_steps: u64,
    episodes: u32,
    last_episode_return: f64,
    running_returns: HashMap<u32, f64>,
    rate_window_start: (Instant, u64),
    env_steps_per_s: f64,
}

impl StatusTracker {
    pub fn new(now: Instant) -> Self {
        Self {
            phase: "waiting_for_spec",
            env_steps: 0,
            episodes: 0,
            last_episode_return: f64::NAN,
            running_returns: HashMap::new(),
            rate_window_start: (now, 0),
            env_steps_per_s: 0.0,
        }
    }

    pub fn set_phase(&mut self, phase: &'static str) {
        self.phase = phase;
    }

    /// Counts an accepted transition; true when it ended an episode.
    pub fn record(&mut self, transition: &Transition) -> bool {
        self.env_steps += 1;
        let running = self.running_returns.entry(transition.env_id).or_insert(0.0);
        *running += transition.reward;
        if transition.terminal || transition.truncated {
            self.last_episode_return = self
                .running_returns
                .remove(&transition.env_id)
                .unwrap_or(0.0);
            self.episodes += 1;
            return true;
        }
        false
    }

    /// A status message; the rate is measured since the previous call.
    pub fn status(&mut self, now: Instant, dropped: DropCounters) -> LearnerStatus {
        let (since, steps_then) = self.rate_window_start;
        let elapsed = now.duration_since(since).as_secs_f64();
        if elapsed > 0.0 {
            self.env_steps_per_s = (self.env_steps - steps_then) as f64 / elapsed;
            self.rate_window_start = (now, self.env_steps);
        }
        let mut status = LearnerStatus {
            header: Header::now(),
            phase: self.phase.to_owned(),
            env_steps: self.env_steps,
            episodes: self.episodes,
            last_episode_return: self.last_episode_return,
            last_eval_return: f64::NAN,
            eps_k: f64::NAN,
            delta_max: f64::NAN,
            alpha: f64::NAN,
            critic_loss: f64::NAN,
            actor_loss: f64::NAN,
            model_loss: f64::NAN,
            env_steps_per_s: self.env_steps_per_s,
            ..LearnerStatus::default()
        };
        dropped.fill(&mut status);
        status
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn parameters(yaml: &str) -> Parameters {
        let mut parameters = Parameters::default();
        parameters
            .merge_yaml(yaml, std::path::Path::new("p.yaml"), "/learner")
            .unwrap();
        parameters
    }

    #[test]
    fn parameters_resolve_with_defaults_and_round_trip() {
        let params =
            LearnerParams::from_parameters(&Parameters::default(), "runs/x".into()).unwrap();
        assert_eq!(params.run_dir, PathBuf::from("runs/x"));
        assert_eq!(params.status_rate_hz, 2.0);
        assert_eq!(params.domain_id, None);
        let given = parameters(
            "learner:\n  ros__parameters:\n    domain_id: 21\n    dds_networks: [127.0.0.1]\n    run_dir: /tmp/r\n    status_rate_hz: 10\n",
        );
        let params = LearnerParams::from_parameters(&given, "unused".into()).unwrap();
        assert_eq!(params.domain_id, Some(21));
        assert_eq!(params.status_rate_hz, 10.0);
        let text = params.to_parameters().to_params_file(NODE_NAME);
        let again = LearnerParams::from_parameters(&parameters(&text), "unused".into()).unwrap();
        assert_eq!(again, params);
    }

    #[test]
    fn bad_parameters_are_named() {
        let error = LearnerParams::from_parameters(
            &parameters("learner:\n  ros__parameters:\n    domain_id: 400\n"),
            "r".into(),
        )
        .unwrap_err();
        assert!(
            error.to_string().contains(
                "parameter domain_id from file p.yaml (node key learner): 400 is not a domain id"
            ),
            "{error}"
        );
        let error = LearnerParams::from_parameters(
            &parameters("learner:\n  ros__parameters:\n    status_rate_hz: 0\n"),
            "r".into(),
        )
        .unwrap_err();
        assert!(
            error.to_string().contains("0 is not a positive rate"),
            "{error}"
        );
        let error = LearnerParams::from_parameters(
            &parameters("learner:\n  ros__parameters:\n    dds_networks: [eth0]\n"),
            "r".into(),
        )
        .unwrap_err();
        assert!(error.to_string().contains("\"eth0\""), "{error}");
        let error = LearnerParams::from_parameters(
            &parameters("learner:\n  ros__parameters:\n    batch_sise: 3\n"),
            "r".into(),
        )
        .unwrap_err();
        assert!(
            error.to_string().contains("unknown parameter batch_sise"),
            "{error}"
        );
    }

    #[test]
    fn episode_returns_and_rates_are_tracked_per_env() {
        let start = Instant::now();
        let mut tracker = StatusTracker::new(start);
        let step = |env_id, reward, last| Transition {
            env_id,
            reward,
            truncated: last,
            ..Transition::default()
        };
        assert!(!tracker.record(&step(0, 1.0, false)));
        assert!(!tracker.record(&step(1, 10.0, false)));
        assert!(tracker.record(&step(0, 2.0, true)));
        let status = tracker.status(start + Duration::from_secs(2), DropCounters::default());
        assert_eq!(status.env_steps, 3);
        assert_eq!(status.episodes, 1);
        assert_eq!(status.last_episode_return, 3.0);
        assert_eq!(status.env_steps_per_s, 1.5);
        assert_eq!(status.phase, "waiting_for_spec");
        assert!(status.eps_k.is_nan());
    }
}
