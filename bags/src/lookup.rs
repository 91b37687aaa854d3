//! Finding definitions as ROS finds them: `.msg`, `.srv` and `.action` files in share trees
//! (`<share>/<package>/msg/<Name>.msg`, `.../srv/<Name>.srv`, `.../action/<Name>.action`), from
//! folders the user names (`--msg-path`) and then from `<prefix>/share` of every
//! `AMENT_PREFIX_PATH` entry (a sourced ROS install, or a venv with ROS wheels). A type that
//! only has an `.idl` file there (`<package>/msg/<Name>.idl`, as packages that define their
//! interfaces in IDL install them) is read from that; rosidl installs both for `.msg` types, and
//! the `.msg` is preferred.
//!
//! Folders are listed when the search path is made; a file is read and parsed the first time
//! one of its types is looked up. A file that does not parse is skipped (with one warning).

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use crate::schema::{ParsedType, TypeRegistry, TypeSource};

struct InterfaceFile {
    path: PathBuf,
    /// `pkg/msg/Name`, `pkg/srv/Name` or `pkg/action/Name`.
    name: String,
    /// An `.idl` file rather than `.msg`/`.srv`/`.action`.
    idl: bool,
    parsed: OnceLock<Option<BTreeMap<String, ParsedType>>>,
}

impl InterfaceFile {
    fn types(&self) -> Option<&BTreeMap<String, ParsedType>> {
        self.parsed
            .get_or_init(|| {
                let text = match std::fs::read_to_string(&self.path) {
                    Ok(t) => t,
                    Err(e) => {
                        tracing::warn!("{}: {e}; skipped", self.path.display());
                        return None;
                    }
                };
                let parsed = if self.idl {
                    TypeRegistry::parse_idl_file(&self.name, &text)
                } else {
                    TypeRegistry::parse_file(&self.name, &text)
                };
                match parsed {
                    Ok(registry) => Some(registry.into_parsed()),
                    Err(e) => {
                        tracing::warn!("{}: {e}; skipped", self.path.display());
                        None
                    }
                }
            })
            .as_ref()
    }
}

struct Layer {
    source: TypeSource,
    files: Vec<InterfaceFile>,
    /// Every type name a file provides -> index in `files`.
    by_type: HashMap<String, usize>,
}

/// Folders searched for definitions, in order. See the module documentation.
#[derive(Default)]
pub struct SearchPath {
    layers: Vec<Layer>,
}

impl std::fmt::Debug for SearchPath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list()
            .entries(self.layers.iter().map(|l| (&l.source, l.files.len())))
            .finish()
    }
}

/// The type names one interface file defines (a service also its `_Event`).
fn provided_types(name: &str) -> Vec<String> {
    match name.split('/').collect::<Vec<_>>().as_slice() {
        [_, "srv", _] => ["_Request", "_Response", "_Event"]
            .iter()
            .map(|s| format!("{name}{s}"))
            .collect(),
        [_, "action", _] => ["_Goal", "_Result", "_Feedback"]
            .iter()
            .map(|s| format!("{name}{s}"))
            .collect(),
        _ => vec![name.to_string()],
    }
}

fn is_package(dir: &Path) -> bool {
    ["msg", "srv", "action"]
        .iter()
        .any(|k| dir.join(k).is_dir())
}

fn list_package(package_dir: &Path, package: &str, files: &mut Vec<InterfaceFile>) {
    for (kind, ext) in [("msg", "msg"), ("srv", "srv"), ("action", "action")] {
        let Ok(entries) = std::fs::read_dir(package_dir.join(kind)) else {
            continue;
        };
        let mut found: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == ext || e == "idl") && p.is_file())
            .collect();
        found.sort();
        for path in &found {
            let Some(stem) = path.file_stem().and_then(|s| s.to_str()) else {
                continue;
            };
            let idl = path.extension().is_some_and(|e| e == "idl");
            if idl && found.contains(&path.with_extension(ext)) {
                continue;
            }
            files.push(InterfaceFile {
                name: format!("{package}/{kind}/{stem}"),
                path: path.clone(),
                idl,
                parsed: OnceLock::new(),
            });
        }
    }
}

impl Layer {
    /// A share tree (`dir/<package>/msg/...`), or one package folder (`dir/msg/...`).
    fn scan(dir: &Path, source: TypeSource) -> Self {
        let mut files = Vec::new();
        if is_package(dir) {
            let package = dir
                .file_name()
                .and_then(|n| n.to_str())
                .unwrap_or_default()
                .to_string();
            list_package(dir, &package, &mut files);
        } else if let Ok(entries) = std::fs::read_dir(dir) {
            let mut packages: Vec<PathBuf> = entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.is_dir())
                .collect();
            packages.sort();
            for p in packages {
                if let Some(package) = p.file_name().and_then(|n| n.to_str()) {
                    list_package(&p, package, &mut files);
                }
            }
        }
        let mut by_type = HashMap::new();
        for (i, f) in files.iter().enumerate() {
            for t in provided_types(&f.name) {
                by_type.entry(t).or_insert(i);
            }
        }
        Self {
            source,
            files,
            by_type,
        }
    }
}

impl SearchPath {
    /// `msg_paths` (each a share tree or one package folder), then the share folders of
    /// `AMENT_PREFIX_PATH`.
    pub fn new(msg_paths: &[PathBuf]) -> Self {
        let mut search = Self::only(msg_paths);
        search
            .layers
            .extend(ament_share_dirs().into_iter().map(|dir| {
                let source = TypeSource::AmentPrefixPath(dir.clone());
                Layer::scan(&dir, source)
            }));
        search
    }

    /// Only `msg_paths`, without `AMENT_PREFIX_PATH`.
    pub fn only(msg_paths: &[PathBuf]) -> Self {
        Self {
            layers: msg_paths
                .iter()
                .map(|dir| Layer::scan(dir, TypeSource::MsgPath(dir.clone())))
                .collect(),
        }
    }

    /// The share folders of `AMENT_PREFIX_PATH`, listed once per process: what bags opened
    /// without an explicit search path use.
    pub fn from_env() -> Arc<Self> {
        static ENV: OnceLock<Arc<SearchPath>> = OnceLock::new();
        ENV.get_or_init(|| Arc::new(Self::new(&[]))).clone()
    }

    /// No folder has any interface file.
    pub fn is_empty(&self) -> bool {
        self.layers.iter().all(|l| l.files.is_empty())
    }

    /// The folders searched, in order, with how many interface files each has.
    pub fn folders(&self) -> Vec<(TypeSource, usize)> {
        self.layers
            .iter()
            .map(|l| (l.source.clone(), l.files.len()))
            .collect()
    }

    pub(crate) fn lookup(&self, name: &str) -> Option<(&ParsedType, TypeSource)> {
        for layer in &self.layers {
            let Some(&i) = layer.by_type.get(name) else {
                continue;
            };
            if let Some(parsed) = layer.files[i].types().and_then(|t| t.get(name)) {
                return Some((parsed, layer.source.clone()));
            }
        }
        None
    }
}

fn ament_share_dirs() -> Vec<PathBuf> {
    let Some(value) = std::env::var_os("AMENT_PREFIX_PATH") else {
        return Vec::new();
    };
    let mut dirs: Vec<PathBuf> = Vec::new();
    for prefix in std::env::split_paths(&value) {
        if prefix.as_os_str().is_empty() {
            continue;
        }
        let share = prefix.join("share");
        if share.is_dir() && !dirs.contains(&share) {
            dirs.push(share);
        }
    }
    dirs
}
