//! Scenario files (TOML) and the built-in scenarios.
//!
//! A scenario fixes everything a run needs: robots and their initial poses, the desired graph,
//! the FOV and potential parameters, the gains, the leaders' exogenous inputs, faults, the
//! observer, the adaptive law, the MATLAB compatibility switches, the step and the horizon.
//! `fov show NAME` prints any built-in as a file to start from.
//!
//! A scenario goes through three stages, each done once:
//!
//! 1. **parse** ([`Scenario::from_toml_str`]): serde types, one enum per enumerated field; a
//!    type error names the field path and the line;
//! 2. **validate** ([`Scenario::validate`]): every value against its range, every error naming
//!    the full field path (`control.k_p`, `faults[1].amplitude`), including the step count
//!    (at least 1 and at most `max_steps`);
//! 3. **build** ([`Scenario::build`]): the core's configuration, the graph, the initial poses and,
//!    for `observer.gains = "hinf"`, the H∞ design with its certificate. The resulting [`Built`]
//!    is what the run, the MCAP writer and the campaign plan take by reference.

mod build;
mod builtins;
mod sections;
mod validate;

pub use build::{Built, ObserverGains, Warning};
pub use builtins::{BUILTINS, builtin_list, builtin_text};
pub use sections::*;
pub use validate::{
    BYTES_PER_ROBOT, DEFAULT_MAX_STEPS, MAX_FORMATION_ROBOTS, MAX_THREADS, check_memory,
    check_room, max_threads,
};

use crate::input::{InputError, InputLimits};
use fov_core::ConfigError;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A scenario as written in a TOML file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name (also the default MCAP file stem): non-empty, no leading `.`, no path
    /// separator.
    pub name: String,
    /// One line for `fov scenarios`.
    #[serde(default)]
    pub description: String,
    /// Integration step (s).
    #[serde(default = "default_dt")]
    pub dt_s: f64,
    /// Simulated horizon (s); the run takes round(t_final_s / dt_s) steps.
    pub t_final_s: f64,
    /// Exact number of steps, overriding t_final_s (the MATLAB runs take 2999).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps: Option<u64>,
    /// Largest step count a run of this scenario may take; a longer run is refused before it
    /// starts.
    #[serde(
        default = "default_max_steps",
        skip_serializing_if = "is_default_max_steps"
    )]
    pub max_steps: u64,
    /// `euler` or `rk4`.
    #[serde(default)]
    pub integrator: IntegratorKind,
    /// FOV triangle.
    #[serde(default)]
    pub fov: FovSection,
    /// V̄ parameters.
    #[serde(default)]
    pub potentials: PotentialsSection,
    /// Control gains.
    #[serde(default)]
    pub control: ControlSection,
    /// Robots, numbered 1..n in file order (absent with `[formation]`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub robots: Vec<RobotSection>,
    /// A generated swarm instead of `[[robots]]` and `edges`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub formation: Option<FormationSection>,
    /// Whether the Lyapunov monitor (V, V̇, dissipation, side distances, observer residuals)
    /// runs every step (default true). Off, the step is faster and the summary's monitor fields
    /// are `null`.
    #[serde(default = "yes", skip_serializing_if = "is_yes")]
    pub monitor: bool,
    /// Threads of the step: 0 (default) chooses by size, 1 is sequential; every choice gives the
    /// same trajectory bit for bit.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub threads: usize,
    /// The step's arithmetic: `exact` (default) or `fast` (polynomial `exp` and (cos, sin);
    /// deterministic, not the same bits; plain law only).
    #[serde(default, skip_serializing_if = "KernelKind::is_exact")]
    pub kernel: KernelKind,
    /// Desired edges `[i, j]` (robot i sees robot j), 1-based.
    #[serde(default, deserialize_with = "sections::exact_len::vec_of_arrays")]
    pub edges: Vec<[usize; 2]>,
    /// Leaders.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub leaders: Vec<LeaderSection>,
    /// Faults and attacks.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<FaultSection>,
    /// Resilient observer (present = on).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub observer: Option<ObserverSection>,
    /// Adaptive gains (present = on).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adaptive: Option<AdaptiveSection>,
    /// What the law reads (`[sensing]`; absent = absolute positions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensing: Option<SensingSection>,
    /// The fault and attack detector (present = on).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detector: Option<DetectorSection>,
    /// Reactions to the detector's alarms (present = on; needs `[detector]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reaction: Option<ReactionSection>,
    /// The network between the robots (present = on; carries the detector's messages).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub network: Option<NetworkSection>,
    /// MATLAB compatibility switches.
    #[serde(default)]
    pub compat: CompatSection,
}

fn yes() -> bool {
    true
}
fn is_yes(b: &bool) -> bool {
    *b
}
fn is_zero(v: &usize) -> bool {
    *v == 0
}
fn default_dt() -> f64 {
    0.01
}
fn default_max_steps() -> u64 {
    DEFAULT_MAX_STEPS
}
fn is_default_max_steps(v: &u64) -> bool {
    *v == DEFAULT_MAX_STEPS
}

/// The 1-based line and column of byte `at` of `text`.
fn line_column(text: &str, at: usize) -> (usize, usize) {
    let before = &text[..at.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// A TOML parse error of `text` in one line: `line L, column C: ` and the message in plain
/// words ([`crate::words::plain`]).
pub(crate) fn toml_error_line(text: &str, e: &toml::de::Error) -> String {
    let words = crate::words::plain(e.message().trim_end());
    match e.span().map(|sp| line_column(text, sp.start)) {
        Some((l, c)) => format!("line {l}, column {c}: {words}"),
        None => words,
    }
}

/// Whether TOML `text` is a campaign spec rather than a scenario: a top-level `base` (the
/// campaign's base scenario; no scenario has that field).
fn campaign_like(text: &str) -> bool {
    text.parse::<toml::Table>()
        .is_ok_and(|table| table.contains_key("base"))
}

/// Scenario-level errors: a field that failed validation, or a file that could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read: missing, a folder, too large, not UTF-8, a pipe that
    /// never ends, ...
    #[error(transparent)]
    Input(#[from] InputError),
    /// TOML syntax or type error.
    #[error("{origin}: {message}")]
    Parse {
        /// File or scenario name.
        origin: String,
        /// The parser's message (field path, line, column).
        message: String,
    },
    /// A field with an invalid value.
    #[error("{origin}: {error}")]
    Invalid {
        /// File or scenario name.
        origin: String,
        /// Which field and why.
        error: ConfigError,
    },
    /// Unknown built-in name.
    #[error(
        "unknown scenario `{0}`: expected a built-in name (`fov scenarios` lists them) or a path to a .toml file (no file `{0}` here)"
    )]
    Unknown(String),
    /// The H∞ design of the observer gains failed.
    #[error("{origin}: field `observer`: the H∞ design of the observer gains failed: {message}")]
    Design {
        /// File or scenario name.
        origin: String,
        /// The reason, naming the `observer.design_*` field where one is at fault.
        message: String,
    },
}

impl ScenarioError {
    /// The field path at fault, when the error is about one field.
    pub fn field(&self) -> Option<&str> {
        match self {
            Self::Invalid { error, .. } => Some(&error.field),
            _ => None,
        }
    }
}

/// Files larger than this are refused before they are parsed (the default of
/// [`crate::input::InputLimits`]; `FOV_MAX_INPUT_BYTES` changes it).
pub const MAX_SCENARIO_BYTES: u64 = crate::input::DEFAULT_MAX_INPUT_BYTES;

impl Scenario {
    /// Parses and validates TOML text; `origin` names the file or built-in in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let s = Self::parse_toml(text, origin)?;
        s.validate().map_err(|error| ScenarioError::Invalid {
            origin: origin.to_string(),
            error,
        })?;
        Ok(s)
    }

    /// Parses TOML text without validating the values. A message is one line: the field path,
    /// where it is (`line L, column C`) and what was expected, in plain words
    /// ([`crate::words::plain`]).
    pub fn parse_toml(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let parse_err = |message: String| ScenarioError::Parse {
            origin: origin.to_string(),
            message,
        };
        // `field `x` (line L, column C): ...`, or `line L, column C: ...` without a field.
        let toml_err = |field: Option<&str>, e: &toml::de::Error| {
            let at = e.span().map(|sp| line_column(text, sp.start));
            let words = crate::words::plain(e.message().trim_end());
            match (field, at) {
                (Some(f), Some((l, c))) => format!("field `{f}` (line {l}, column {c}): {words}"),
                (Some(f), None) => format!("field `{f}`: {words}"),
                (None, Some((l, c))) => format!("line {l}, column {c}: {words}"),
                (None, None) => words,
            }
        };
        let de = toml::Deserializer::parse(text).map_err(|e| parse_err(toml_err(None, &e)))?;
        serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            if campaign_like(text) {
                return parse_err(
                    "expected a scenario, found a campaign spec (it has `base`): run it with \
                     `fov campaign FILE`, or give a scenario here"
                        .to_string(),
                );
            }
            let field = Some(path.as_str()).filter(|p| !p.is_empty() && *p != ".");
            parse_err(toml_err(field, e.inner()))
        })
    }

    /// Parses and validates the same fields given as JSON (the Python layer's form).
    ///
    /// Serde's messages are put in plain words ([`crate::words::plain`]).
    pub fn from_json_str(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let s: Self = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            ScenarioError::Parse {
                origin: origin.to_string(),
                message: format!(
                    "field `{path}`: {}",
                    crate::words::plain(&e.into_inner().to_string())
                ),
            }
        })?;
        s.validate().map_err(|error| ScenarioError::Invalid {
            origin: origin.to_string(),
            error,
        })?;
        Ok(s)
    }

    /// A built-in scenario by name.
    pub fn builtin(name: &str) -> Result<Self, ScenarioError> {
        let text = builtin_text(name).ok_or_else(|| ScenarioError::Unknown(name.to_string()))?;
        Self::from_toml_str(text, name)
    }

    /// Reads, parses and validates a scenario file, within the input limits of the
    /// environment ([`crate::input`]: size, and the wait for a pipe or device); `-` reads
    /// standard input.
    pub fn from_path(path: &Path) -> Result<Self, ScenarioError> {
        let limits = InputLimits::from_env()?;
        let text = crate::input::read_text(path, limits)?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// A built-in name, or else a path to a TOML file (`-`: standard input). A name that is
    /// neither a built-in nor looks like a path (no `/`, no extension) and names no file is
    /// [`ScenarioError::Unknown`]; anything that looks like a path is read as one, so a missing
    /// file is named as such.
    pub fn load(name_or_path: &str) -> Result<Self, ScenarioError> {
        if let Some(text) = builtin_text(name_or_path) {
            return Self::from_toml_str(text, name_or_path);
        }
        let path = Path::new(name_or_path);
        let looks_like_path = name_or_path == "-"
            || name_or_path.contains(std::path::MAIN_SEPARATOR)
            || name_or_path.contains('/')
            || path.extension().is_some();
        if looks_like_path || path.exists() {
            return Self::from_path(path);
        }
        Err(ScenarioError::Unknown(name_or_path.to_string()))
    }

    /// When `name` is a built-in and also a file in the working folder, the warning to print:
    /// the built-in wins, and `./name` reads the file.
    pub fn shadowed_file(name: &str) -> Option<String> {
        (builtin_text(name).is_some() && Path::new(name).is_file()).then(|| {
            format!(
                "`{name}` is a built-in scenario: the file `{name}` in this folder is not read (write `./{name}` to run the file)"
            )
        })
    }

    /// The scenario as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scenario always serialises")
    }

    /// The number of steps a run takes: `steps`, or round(t_final_s / dt_s). Call after
    /// [`Scenario::validate`], which checks that it is between 1 and `max_steps`.
    pub fn step_count(&self) -> u64 {
        match self.steps {
            Some(s) => s,
            None => (self.t_final_s / self.dt_s).round() as u64,
        }
    }
}
