//! The learner node's parameters: every name it reads, parsed and validated here once (`sac.*`
//! included: the SAC-EO configuration is checked here, each error naming its parameter), and
//! written back as the run directory's `params.yaml`.

use std::net::IpAddr;
use std::path::PathBuf;

use crate::dds::{self, DdsError, DdsOptions};
use crate::ros_args::{ParamError, ParamValue, Parameters};
use sac_eo::training::EvalSchedule;
use sac_eo::{SacEoConfig, ValidConfig};
use serde::Deserialize;

/// The node name `ros2 run` gives it unless `-r __node:=` says otherwise.
pub const NODE_NAME: &str = "learner";

pub const DOMAIN_ID: &str = "domain_id";
pub const DDS_NETWORKS: &str = "dds_networks";
pub const RUN_DIR: &str = "run_dir";
pub const STATUS_RATE_HZ: &str = "status_rate_hz";
pub const EXPERT_BAG: &str = "expert_bag";
pub const EXPERT_MAPPING: &str = "expert_mapping";
/// Folders of `.msg`/`.srv` definitions for the expert bag's types (`bag --msg-path`): a string
/// list, or one string of `:`-separated folders; searched before `AMENT_PREFIX_PATH`.
pub const EXPERT_MSG_PATH: &str = "expert_msg_path";
pub const EXPERT_TOPIC: &str = "expert_topic";
/// A mapping file (the `expert_mapping` format) whose topics are read live as expert input.
pub const EXPERT_LIVE_MAPPING: &str = "expert_live_mapping";
pub const CHECKPOINT_WITH_REPLAY: &str = "checkpoint_with_replay";
pub const MAX_ENV_STEPS: &str = "max_env_steps";
pub const EVAL_INTERVAL_STEPS: &str = "eval_interval_steps";
pub const EVAL_EPISODES: &str = "eval_episodes";
pub const CHECKPOINT_INTERVAL_STEPS: &str = "checkpoint_interval_steps";
/// `sac.<field>` sets field `<field>` of the core's `SacEoConfig` (e.g. `sac.beta`,
/// `sac.batch_size`); the core checks names and types.
pub const SAC_PREFIX: &str = "sac.";

/// Every parameter the node reads besides `sac.*`; any other name is an error.
pub const PARAMETERS: &[&str] = &[
    DOMAIN_ID,
    DDS_NETWORKS,
    RUN_DIR,
    STATUS_RATE_HZ,
    EXPERT_BAG,
    EXPERT_MAPPING,
    EXPERT_MSG_PATH,
    EXPERT_TOPIC,
    EXPERT_LIVE_MAPPING,
    CHECKPOINT_WITH_REPLAY,
    CHECKPOINT_INTERVAL_STEPS,
    EVAL_INTERVAL_STEPS,
    EVAL_EPISODES,
    MAX_ENV_STEPS,
];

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
    /// Expert states from a bag, selected by a mapping file (both or neither).
    pub expert_bag: Option<(PathBuf, PathBuf)>,
    /// Where the expert bag's definitions are looked for before `AMENT_PREFIX_PATH` and the
    /// built-in store (`bag --msg-path`).
    pub expert_msg_path: Vec<PathBuf>,
    /// Collect expert trajectories from the live `/expert/state` topic.
    pub expert_topic: bool,
    /// Expert trajectories from live topics of any type, selected by this mapping file (its
    /// definitions looked up like the bag's, `expert_msg_path` first).
    pub expert_live_mapping: Option<PathBuf>,
    /// Checkpoints include the replay buffers (an exact resume) or only the networks.
    pub checkpoint_with_replay: bool,
    /// Also write a checkpoint at the first episode end after every this many learned steps
    /// (0: only when the run stops).
    pub checkpoint_interval_steps: u64,
    /// When evaluation rounds run.
    pub evaluation: EvalSchedule,
    /// Stop (checkpoint, summary, exit 0) once this many environment steps were learned from
    /// (0: run until SIGINT/SIGTERM).
    pub max_env_steps: u64,
    /// The SAC-EO configuration: the core's defaults overridden by `sac.*`.
    pub sac: ValidConfig,
    /// The `sac.*` parameters as given, to write them back into `params.yaml`.
    sac_parameters: Vec<(String, ParamValue)>,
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
        parameters.reject_unknown(PARAMETERS, &[SAC_PREFIX])?;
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
        let expert_bag = match (
            parameters
                .string(EXPERT_BAG)?
                .filter(|path| !path.is_empty()),
            parameters
                .string(EXPERT_MAPPING)?
                .filter(|path| !path.is_empty()),
        ) {
            (Some(bag), Some(mapping)) => Some((PathBuf::from(bag), PathBuf::from(mapping))),
            (None, None) => None,
            (Some(_), None) => {
                return Err(bad(
                    parameters,
                    EXPERT_BAG,
                    format!("needs {EXPERT_MAPPING} too"),
                ))
            }
            (None, Some(_)) => {
                return Err(bad(
                    parameters,
                    EXPERT_MAPPING,
                    format!("needs {EXPERT_BAG} too"),
                ))
            }
        };
        let expert_msg_path = expert_msg_path(parameters)?;
        let (sac, sac_parameters) = sac_config(parameters)?;
        Ok(Self {
            domain_id,
            dds_networks,
            run_dir,
            status_rate_hz,
            expert_bag,
            expert_msg_path,
            expert_topic: parameters.bool(EXPERT_TOPIC)?.unwrap_or(false),
            expert_live_mapping: parameters
                .string(EXPERT_LIVE_MAPPING)?
                .filter(|path| !path.is_empty())
                .map(PathBuf::from),
            checkpoint_with_replay: parameters.bool(CHECKPOINT_WITH_REPLAY)?.unwrap_or(true),
            checkpoint_interval_steps: parameters.u64(CHECKPOINT_INTERVAL_STEPS)?.unwrap_or(50_000),
            evaluation: EvalSchedule {
                interval_steps: parameters.u64(EVAL_INTERVAL_STEPS)?.unwrap_or(10_000),
                episodes: match parameters.u64(EVAL_EPISODES)?.unwrap_or(10) {
                    0 => return Err(bad(
                        parameters,
                        EVAL_EPISODES,
                        "0 episodes: at least 1 (turn evaluation off with eval_interval_steps: 0)"
                            .to_owned(),
                    )),
                    episodes => u32::try_from(episodes).map_err(|_| {
                        bad(
                            parameters,
                            EVAL_EPISODES,
                            format!("{episodes} episodes is too many"),
                        )
                    })?,
                },
            },
            max_env_steps: parameters.u64(MAX_ENV_STEPS)?.unwrap_or(0),
            sac,
            sac_parameters,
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
        if let Some((bag, mapping)) = &self.expert_bag {
            set(EXPERT_BAG, ParamValue::String(bag.display().to_string()));
            set(
                EXPERT_MAPPING,
                ParamValue::String(mapping.display().to_string()),
            );
        }
        if !self.expert_msg_path.is_empty() {
            set(
                EXPERT_MSG_PATH,
                ParamValue::StringArray(
                    self.expert_msg_path
                        .iter()
                        .map(|dir| dir.display().to_string())
                        .collect(),
                ),
            );
        }
        set(EXPERT_TOPIC, ParamValue::Bool(self.expert_topic));
        if let Some(mapping) = &self.expert_live_mapping {
            set(
                EXPERT_LIVE_MAPPING,
                ParamValue::String(mapping.display().to_string()),
            );
        }
        set(
            CHECKPOINT_WITH_REPLAY,
            ParamValue::Bool(self.checkpoint_with_replay),
        );
        let integer = |value: u64| ParamValue::Integer(i64::try_from(value).unwrap_or(i64::MAX));
        set(
            CHECKPOINT_INTERVAL_STEPS,
            integer(self.checkpoint_interval_steps),
        );
        set(EVAL_INTERVAL_STEPS, integer(self.evaluation.interval_steps));
        set(EVAL_EPISODES, integer(self.evaluation.episodes.into()));
        set(MAX_ENV_STEPS, integer(self.max_env_steps));
        for (name, value) in &self.sac_parameters {
            set(name, value.clone());
        }
        parameters
    }

    pub fn dds_options(&self) -> Result<DdsOptions, DdsError> {
        DdsOptions::from_env_with(self.domain_id, self.dds_networks.clone())
    }
}

/// `expert_msg_path`: a string list or one `:`-separated string, each entry a folder.
fn expert_msg_path(parameters: &Parameters) -> Result<Vec<PathBuf>, ParamError> {
    let entries = match parameters.get(EXPERT_MSG_PATH) {
        None | Some(ParamValue::EmptyArray) => return Ok(Vec::new()),
        Some(ParamValue::String(text)) => vec![text.clone()],
        Some(ParamValue::StringArray(list)) => list.clone(),
        Some(other) => {
            return Err(bad(
                parameters,
                EXPERT_MSG_PATH,
                format!(
                    "{} where a string list of folders (or one `:`-separated string) is expected",
                    other.type_name()
                ),
            ))
        }
    };
    let folders: Vec<PathBuf> = entries
        .iter()
        .flat_map(|entry| entry.split(':'))
        .filter(|dir| !dir.is_empty())
        .map(PathBuf::from)
        .collect();
    if let Some(dir) = folders.iter().find(|dir| !dir.is_dir()) {
        return Err(bad(
            parameters,
            EXPERT_MSG_PATH,
            format!("{} is not a folder", dir.display()),
        ));
    }
    Ok(folders)
}

/// The core's config from the `sac.*` parameters, parsed and validated (the only check: the
/// agent is built from it without another), with the parameters as given for `params.yaml`.
/// An error names the parameter at fault and where it came from.
fn sac_config(
    parameters: &Parameters,
) -> Result<(ValidConfig, Vec<(String, ParamValue)>), ParamError> {
    let mut fields = serde_json::Map::new();
    let mut given = Vec::new();
    for name in parameters
        .names()
        .filter(|name| name.starts_with(SAC_PREFIX))
    {
        let value = parameters.get(name).expect("listed by names()");
        let json = value
            .to_json()
            .ok_or_else(|| bad(parameters, name, format!("{value} is not finite")))?;
        fields.insert(name[SAC_PREFIX.len()..].to_owned(), json);
        given.push((name.to_owned(), value.clone()));
    }
    let fields = serde_json::Value::Object(fields);
    let config = SacEoConfig::deserialize(&fields).map_err(|error| {
        // The parameter that fails alone (an unknown field, a wrong type) is the one named.
        let culprit = given.iter().find(|(name, _)| {
            let field = &name[SAC_PREFIX.len()..];
            let alone = serde_json::json!({ field: fields[field] });
            SacEoConfig::deserialize(&alone).is_err()
        });
        match culprit {
            Some((name, value)) => bad(parameters, name, format!("{name}={value}: {error}")),
            None => {
                let names: Vec<String> = given
                    .iter()
                    .map(|(name, value)| format!("{name}={value}"))
                    .collect();
                ParamError::BadValue {
                    name: format!("{SAC_PREFIX}*"),
                    origin: names.join(", "),
                    reason: error.to_string(),
                }
            }
        }
    })?;
    let config = config.validated().map_err(|error| match error {
        sac_eo::Error::Config { field, .. } => bad(
            parameters,
            &format!("{SAC_PREFIX}{field}"),
            error.to_string(),
        ),
        other => ParamError::BadValue {
            name: format!("{SAC_PREFIX}*"),
            origin: "the SAC-EO config".to_owned(),
            reason: other.to_string(),
        },
    })?;
    Ok((config, given))
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn sac_parameters_configure_the_core() {
        let given = parameters(
            "learner:\n  ros__parameters:\n    sac:\n      beta: 50\n      batch_size: 64\n      expert_weighting: fixed\n",
        );
        let params = LearnerParams::from_parameters(&given, "r".into()).unwrap();
        assert_eq!(params.sac.beta, Some(50.0));
        assert_eq!(params.sac.batch_size, 64);
        assert_eq!(params.sac.expert_weighting, sac_eo::ExpertWeighting::Fixed);
        assert_eq!(params.sac.gamma, sac_eo::SacEoConfig::default().gamma);
        let text = params.to_parameters().to_params_file(NODE_NAME);
        assert!(text.contains("sac:\n      batch_size: 64\n"), "{text}");
        let again = LearnerParams::from_parameters(&parameters(&text), "r".into()).unwrap();
        assert_eq!(again, params);
        let error = LearnerParams::from_parameters(
            &parameters("learner:\n  ros__parameters:\n    sac:\n      betta: 5\n"),
            "r".into(),
        )
        .unwrap_err();
        assert!(error.to_string().contains("sac.betta=5"), "{error}");
        assert!(
            error.to_string().contains("unknown field `betta`"),
            "{error}"
        );
        let error = LearnerParams::from_parameters(
            &parameters("learner:\n  ros__parameters:\n    sac:\n      beta: 5\n      gamma: 2\n"),
            "r".into(),
        )
        .unwrap_err()
        .to_string();
        assert!(
            error.starts_with("parameter sac.gamma from file p.yaml (node key learner): ")
                && error.contains("must lie in [0, 1]"),
            "{error}"
        );
        let error = LearnerParams::from_parameters(
            &parameters(
                "learner:\n  ros__parameters:\n    sac:\n      beta: 5\n      batch_size: x\n",
            ),
            "r".into(),
        )
        .unwrap_err()
        .to_string();
        assert!(
            error.starts_with("parameter sac.batch_size from file p.yaml"),
            "{error}"
        );
        let error = LearnerParams::from_parameters(
            &parameters("learner:\n  ros__parameters:\n    expert_bag: b\n"),
            "r".into(),
        )
        .unwrap_err();
        assert!(
            error.to_string().contains("needs expert_mapping too"),
            "{error}"
        );
    }

    #[test]
    fn expert_live_mapping_is_a_path_written_back_to_params_yaml() {
        let params = LearnerParams::from_parameters(
            &parameters("learner:\n  ros__parameters:\n    expert_live_mapping: arm.toml\n"),
            "r".into(),
        )
        .unwrap();
        assert_eq!(params.expert_live_mapping, Some(PathBuf::from("arm.toml")));
        let text = params.to_parameters().to_params_file(NODE_NAME);
        assert!(text.contains("expert_live_mapping: arm.toml"), "{text}");
        let again = LearnerParams::from_parameters(&parameters(&text), "r".into()).unwrap();
        assert_eq!(again, params);
        let none = LearnerParams::from_parameters(
            &parameters("learner:\n  ros__parameters:\n    expert_live_mapping: \"\"\n"),
            "r".into(),
        )
        .unwrap();
        assert_eq!(none.expert_live_mapping, None);
    }

    #[test]
    fn expert_msg_path_finds_the_expert_bags_types() {
        // A bag of a custom type without definitions, its .msg in two share trees given as
        // one `:`-separated string (as AMENT_PREFIX_PATH is written).
        let root = std::env::temp_dir().join(format!("learner-msg-path-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let (first, second) = (root.join("ws1/share"), root.join("ws2/share"));
        std::fs::create_dir_all(first.join("acme_msgs/msg")).unwrap();
        std::fs::create_dir_all(second.join("acme_msgs/msg")).unwrap();
        std::fs::write(
            second.join("acme_msgs/msg/Joint.msg"),
            "float64 angle\nfloat64 rate\n",
        )
        .unwrap();
        let dir = root.join("bag");
        let mut writer = bags::BagWriter::create(&dir, bags::WriterOptions::default()).unwrap();
        let topic = writer
            .add_topic_raw("/joint", "acme_msgs/msg/Joint", "", "", &[])
            .unwrap();
        for i in 0..4u64 {
            let mut cdr = vec![0, 1, 0, 0];
            cdr.extend_from_slice(&(i as f64).to_le_bytes());
            cdr.extend_from_slice(&(-(i as f64)).to_le_bytes());
            writer.write_raw(topic, i * 1_000_000, &cdr).unwrap();
        }
        writer.finish().unwrap();
        let map = root.join("map.toml");
        std::fs::write(
            &map,
            "[[state]]\ntopic = \"/joint\"\nfields = [\"angle\", \"rate\"]\n",
        )
        .unwrap();
        let yaml = format!(
            "learner:\n  ros__parameters:\n    expert_bag: {}\n    expert_mapping: {}\n    \
             expert_msg_path: \"{}:{}\"\n",
            dir.display(),
            map.display(),
            first.display(),
            second.display()
        );
        let params = LearnerParams::from_parameters(&parameters(&yaml), "r".into()).unwrap();
        assert_eq!(params.expert_msg_path, [first.clone(), second.clone()]);
        let (bag, mapping) = params.expert_bag.as_ref().unwrap();
        // What the learner binary does with them.
        let states = bags::load_expert_states_with(bag, mapping, &params.expert_msg_path).unwrap();
        assert_eq!(states.dimension_names, ["/joint:angle", "/joint:rate"]);
        assert_eq!(states.trajectories[0].states[3], [3.0, -3.0]);
        // Written back into params.yaml as a list, which reads back the same.
        let text = params.to_parameters().to_params_file(NODE_NAME);
        let again = LearnerParams::from_parameters(&parameters(&text), "r".into()).unwrap();
        assert_eq!(again.expert_msg_path, params.expert_msg_path);

        let missing = root.join("nowhere");
        let error = LearnerParams::from_parameters(
            &parameters(&format!(
                "learner:\n  ros__parameters:\n    expert_msg_path: [{}, {}]\n",
                first.display(),
                missing.display()
            )),
            "r".into(),
        )
        .unwrap_err()
        .to_string();
        assert!(
            error.contains("parameter expert_msg_path")
                && error.contains("nowhere is not a folder"),
            "{error}"
        );
        let error = LearnerParams::from_parameters(
            &parameters("learner:\n  ros__parameters:\n    expert_msg_path: 3\n"),
            "r".into(),
        )
        .unwrap_err()
        .to_string();
        assert!(error.contains("an integer where a string list"), "{error}");
        std::fs::remove_dir_all(&root).unwrap();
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
}
