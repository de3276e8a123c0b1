//! The plan file of `octosim sweep` (TOML; documented in `docs/sweep.md`): what is flown, how
//! many runs, the seed, and what varies. Parsed with `deny_unknown_fields`, then checked key by
//! key before any flight, so that a bad plan is one error naming the key.

use crate::airframe::Airframe;
use crate::autopilot::AutopilotConfig;
use crate::simulation::SensorMode;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A bad plan: which file, which key (dotted, as written), what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}:{line}: {key}: {message}")]
pub struct PlanError {
    pub file: String,
    /// 1-based line of the key (0 when no line holds it).
    pub line: usize,
    pub key: String,
    pub message: String,
}

/// The plan file as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlanFile {
    name: Option<String>,
    flight: String,
    runs: Option<u64>,
    seed: Option<u64>,
    airframe: Option<PathBuf>,
    gains: Option<PathBuf>,
    sensors: Option<String>,
    #[serde(default)]
    limits: Limits,
    #[serde(default)]
    vary: BTreeMap<String, toml::Value>,
}

/// What ends a run early and how it is judged (the `[limits]` table).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Limits {
    /// Touching the ground faster than this (earth-frame vertical speed) is a crash, m/s.
    pub crash_speed_mps: f64,
    /// Touching the ground tilted more than this is a crash, deg.
    pub crash_tilt_deg: f64,
    /// Tilting more than this in the air is a crash (the vehicle flipped), deg.
    pub flip_tilt_deg: f64,
    /// Horizontal distance from the start beyond which the run is a geofence breach, m (0: none).
    pub geofence_radius_m: f64,
    /// Height above the start beyond which the run is a geofence breach, m (0: none).
    pub geofence_height_m: f64,
    /// A scenario is complete when the vehicle comes within this distance of the path's end, m.
    pub arrival_m: f64,
    /// A mission not landed by this time is a timeout, s.
    pub timeout_s: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            crash_speed_mps: 2.0,
            crash_tilt_deg: 30.0,
            flip_tilt_deg: 90.0,
            geofence_radius_m: 0.0,
            geofence_height_m: 0.0,
            arrival_m: 0.5,
            timeout_s: 600.0,
        }
    }
}

/// What is flown.
#[derive(Debug, Clone, PartialEq)]
pub enum Flight {
    /// A named scenario (`exp1`, `exp2`).
    Scenario(crate::scenario::Scenario),
    /// A QGroundControl mission file (`.plan`).
    Mission(super::mission::Mission),
}

/// A value a run uses for a key: a number, a switch or a name.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Number(f64),
    Bool(bool),
    Text(String),
}

impl Value {
    fn from_toml(v: &toml::Value) -> Option<Value> {
        match v {
            toml::Value::Float(x) => Some(Value::Number(*x)),
            toml::Value::Integer(i) => Some(Value::Number(*i as f64)),
            toml::Value::Boolean(b) => Some(Value::Bool(*b)),
            toml::Value::String(s) => Some(Value::Text(s.clone())),
            _ => None,
        }
    }

    pub fn as_number(&self) -> Option<f64> {
        match self {
            Value::Number(x) => Some(*x),
            _ => None,
        }
    }

    /// The text of the value in `results.csv` (numbers in their shortest exact form).
    pub fn cell(&self) -> String {
        match self {
            Value::Number(x) => format!("{x}"),
            Value::Bool(b) => b.to_string(),
            Value::Text(s) => s.clone(),
        }
    }
}

/// How a key varies.
#[derive(Debug, Clone, PartialEq)]
pub enum Spread {
    /// The same value in every run (no column in the results).
    Fixed(Value),
    Uniform {
        low: f64,
        high: f64,
    },
    Normal {
        mean: f64,
        std: f64,
    },
    /// `median·exp(σ·N(0, 1))`: the logarithm is normal with mean ln(median) and std σ.
    LogNormal {
        median: f64,
        sigma: f64,
    },
    /// Every value in turn: the plan flies the product of its grids.
    Grid(Vec<Value>),
}

/// What a key sets.
#[derive(Debug, Clone, PartialEq)]
pub enum Target {
    /// A field of the airframe file, by its dotted path (`body.mass_kg`, `aero.linear_friction[0]`,
    /// `effects.wind`, `autopilot.gains.roll.kp`, ...).
    Airframe(Vec<PathStep>),
    /// Mean wind speed, m/s (SIM_WIND_SPD).
    WindSpeed,
    /// Where the wind comes from, deg (0 = from north; SIM_WIND_DIR).
    WindFrom,
    /// Turbulence intensity σ, m/s (SIM_WIND_TURB).
    WindTurbulence,
    /// The failed rotor, 1..N (0 = none).
    FailureRotor,
    /// When it fails, s.
    FailureTime,
    /// How it fails: `off`, `stuck`, `slow`.
    FailureKind,
    /// A gains file (as `octosim tune` writes), by its index in `Plan::gains_files`.
    Gains,
}

/// One step of an airframe field path: a table key or an array index.
#[derive(Debug, Clone, PartialEq)]
pub enum PathStep {
    Key(String),
    Index(usize),
}

/// One varied (or fixed) key of the plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Key {
    /// As written in the plan (the column name in `results.csv`).
    pub name: String,
    pub target: Target,
    pub spread: Spread,
}

/// A checked plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub name: String,
    /// The plan file, for messages.
    pub file: String,
    pub flight: Flight,
    /// Runs per grid point (the plan's runs when it has no grid).
    pub runs_per_point: u64,
    pub seed: u64,
    pub airframe: Airframe,
    pub autopilot: AutopilotConfig,
    /// The gains files a `gains` grid names, loaded, in the grid's order.
    pub gains_files: Vec<(String, AutopilotConfig)>,
    pub limits: Limits,
    /// What the autopilot flies on (`sensors = "ideal"`, the default, or `"typical"`: PX4-class
    /// sensors fused by the EKF, seeded per run).
    pub sensors: SensorMode,
    /// In name order.
    pub keys: Vec<Key>,
}

/// The keys that are not airframe fields.
pub const OTHER_KEYS: [&str; 7] = [
    "wind.speed_mps",
    "wind.from_deg",
    "wind.turbulence_mps",
    "failure.rotor",
    "failure.time_s",
    "failure.kind",
    "gains",
];
const FAILURE_KINDS: [&str; 3] = ["off", "stuck", "slow"];

impl Plan {
    /// Reads and checks the plan at `path`; files it names are relative to its folder.
    pub fn load(path: &Path) -> Result<Plan, PlanError> {
        let file = path.display().to_string();
        let source = std::fs::read_to_string(path).map_err(|e| PlanError {
            file: file.clone(),
            line: 0,
            key: "file".into(),
            message: format!("cannot read: {e}"),
        })?;
        Plan::from_toml_str(&source, &file, path.parent().unwrap_or(Path::new(".")))
    }

    /// Parses and checks plan text; `dir` is where relative file names start.
    pub fn from_toml_str(source: &str, file: &str, dir: &Path) -> Result<Plan, PlanError> {
        let error = |key: &str, message: String| PlanError {
            file: file.into(),
            line: line_of_key(source, key),
            key: key.into(),
            message,
        };
        let raw: PlanFile = toml::from_str(source).map_err(|e| {
            let message = e.message().trim().to_string();
            let key = message
                .split('`')
                .nth(1)
                .filter(|_| message.contains("field"))
                .map_or_else(|| "file".to_string(), str::to_string);
            let line = e.span().map_or(0, |s| source[..s.start.min(source.len())].matches('\n').count() + 1);
            PlanError { file: file.into(), line, key, message }
        })?;
        let resolve = |p: &Path| if p.is_absolute() { p.to_path_buf() } else { dir.join(p) };

        let airframe = match &raw.airframe {
            Some(p) => Airframe::load(&resolve(p)).map_err(|e| error("airframe", e.to_string()))?,
            None => Airframe::falcon_v5(),
        };
        let autopilot = match &raw.gains {
            Some(p) => load_gains(&resolve(p)).map_err(|m| error("gains", m))?,
            None => airframe.autopilot,
        };
        let flight = match raw.flight.as_str() {
            name if crate::scenario::Scenario::by_name(name).is_some() => {
                Flight::Scenario(crate::scenario::Scenario::by_name(name).expect("known"))
            }
            other if other.ends_with(".plan") => Flight::Mission(
                super::mission::Mission::load(&resolve(Path::new(other)))
                    .map_err(|e| error("flight", e.to_string()))?,
            ),
            other => {
                return Err(error(
                    "flight",
                    format!(
                        "`{other}` is neither a scenario ({}) nor a QGroundControl mission file (*.plan)",
                        crate::scenario::Scenario::NAMES.join(", ")
                    ),
                ))
            }
        };
        let sensors = match raw.sensors.as_deref() {
            None | Some("ideal") => SensorMode::Ideal,
            Some("typical") => SensorMode::typical(),
            Some(other) => {
                return Err(error("sensors", format!("`{other}` is not a sensor set (expected ideal or typical)")))
            }
        };
        if matches!(flight, Flight::Mission(_)) && sensors != SensorMode::Ideal {
            return Err(error("sensors", "a mission flight flies ideal sensors only (typical: exp1, exp2)".into()));
        }
        let runs_per_point = raw.runs.unwrap_or(1);
        if runs_per_point == 0 {
            return Err(error("runs", "must be at least 1".into()));
        }
        check_limits(&raw.limits).map_err(|(key, m)| error(&format!("limits.{key}"), m))?;

        let base = toml::Value::try_from(&airframe).expect("an airframe serialises");
        let mut gains_files = Vec::new();
        let mut keys = Vec::new();
        for (name, value) in &raw.vary {
            let key = |m: String| error(&format!("vary.\"{name}\""), m);
            let spread = parse_spread(value).map_err(key)?;
            let target = if let Some(i) = OTHER_KEYS.iter().position(|k| k == name) {
                [
                    Target::WindSpeed,
                    Target::WindFrom,
                    Target::WindTurbulence,
                    Target::FailureRotor,
                    Target::FailureTime,
                    Target::FailureKind,
                    Target::Gains,
                ][i]
                    .clone()
            } else {
                Target::Airframe(airframe_path(&base, name).map_err(key)?)
            };
            check_spread(&target, &spread, &base, airframe.rotor_list().len()).map_err(key)?;
            if target == Target::Gains {
                let names = match &spread {
                    Spread::Fixed(v) => vec![v.clone()],
                    Spread::Grid(values) => values.clone(),
                    _ => unreachable!("checked"),
                };
                for v in names {
                    let Value::Text(p) = v else { unreachable!("checked") };
                    let config = load_gains(&resolve(Path::new(&p))).map_err(key)?;
                    gains_files.push((p, config));
                }
            }
            keys.push(Key { name: name.clone(), target, spread });
        }
        let plan = Plan {
            name: raw.name.unwrap_or_else(|| {
                Path::new(file).file_stem().map_or("sweep".into(), |s| s.to_string_lossy().into_owned())
            }),
            file: file.into(),
            flight,
            runs_per_point,
            seed: raw.seed.unwrap_or(0),
            airframe,
            autopilot,
            gains_files,
            limits: raw.limits,
            sensors,
            keys,
        };
        if plan.run_count().is_none() {
            return Err(error("runs", "the grids times runs make more than 2^32 runs".into()));
        }
        Ok(plan)
    }

    /// Grid points of the plan (1 without a grid).
    pub fn grid_points(&self) -> u64 {
        self.grids().map(|values| values.len() as u64).product()
    }

    fn grids(&self) -> impl Iterator<Item = &Vec<Value>> {
        self.keys.iter().filter_map(|k| match &k.spread {
            Spread::Grid(values) => Some(values),
            _ => None,
        })
    }

    /// Every run of the plan: grid points times runs per point (`None` past 2^32).
    pub fn run_count(&self) -> Option<u64> {
        self.keys
            .iter()
            .filter_map(|k| match &k.spread {
                Spread::Grid(values) => Some(values.len() as u64),
                _ => None,
            })
            .try_fold(self.runs_per_point, |n, len| n.checked_mul(len))
            .filter(|&n| n <= 1 << 32)
    }

    /// The keys that get a column in `results.csv` (everything not fixed), in name order.
    pub fn varied(&self) -> impl Iterator<Item = &Key> {
        self.keys.iter().filter(|k| !matches!(k.spread, Spread::Fixed(_)))
    }
}

fn load_gains(path: &Path) -> Result<AutopilotConfig, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    AutopilotConfig::from_toml_str(&text, &path.display().to_string()).map_err(|e| e.to_string())
}

fn check_limits(l: &Limits) -> Result<(), (&'static str, String)> {
    let fields = [
        ("crash_speed_mps", l.crash_speed_mps, false),
        ("crash_tilt_deg", l.crash_tilt_deg, false),
        ("flip_tilt_deg", l.flip_tilt_deg, false),
        ("geofence_radius_m", l.geofence_radius_m, true),
        ("geofence_height_m", l.geofence_height_m, true),
        ("arrival_m", l.arrival_m, false),
        ("timeout_s", l.timeout_s, false),
    ];
    for (key, value, zero_ok) in fields {
        if !(value.is_finite() && (value > 0.0 || (zero_ok && value == 0.0))) {
            return Err((key, format!("must be finite and {}, got {value}", if zero_ok { ">= 0" } else { "> 0" })));
        }
    }
    Ok(())
}

/// `uniform = { low, high }`, `normal = { mean, std }`, `log_normal = { median, sigma }`,
/// `grid = [...]`, or a plain value.
fn parse_spread(value: &toml::Value) -> Result<Spread, String> {
    if let Some(v) = Value::from_toml(value) {
        return Ok(Spread::Fixed(v));
    }
    let expected = "expected a value, or one of { uniform = { low, high } }, { normal = { mean, std } }, \
                    { log_normal = { median, sigma } }, { grid = [ ... ] }";
    let table = value.as_table().filter(|t| t.len() == 1).ok_or_else(|| expected.to_string())?;
    let (kind, body) = table.iter().next().expect("one entry");
    let numbers = |names: [&str; 2]| -> Result<[f64; 2], String> {
        let t =
            body.as_table().ok_or_else(|| format!("{kind}: expected {{ {} = .., {} = .. }}", names[0], names[1]))?;
        if let Some(extra) = t.keys().find(|k| !names.contains(&k.as_str())) {
            return Err(format!("{kind}: unknown field `{extra}` (expected {} and {})", names[0], names[1]));
        }
        let get = |n: &str| match t.get(n) {
            Some(toml::Value::Float(x)) => Ok(*x),
            Some(toml::Value::Integer(i)) => Ok(*i as f64),
            Some(other) => Err(format!("{kind}.{n}: expected a number, got {other}")),
            None => Err(format!("{kind}: missing `{n}`")),
        };
        Ok([get(names[0])?, get(names[1])?])
    };
    let finite = |v: [f64; 2], what: &str| {
        if v.iter().all(|x| x.is_finite()) {
            Ok(v)
        } else {
            Err(format!("{what}: values must be finite"))
        }
    };
    match kind.as_str() {
        "uniform" => {
            let [low, high] = finite(numbers(["low", "high"])?, "uniform")?;
            if low > high {
                return Err(format!("uniform: low {low} is above high {high}"));
            }
            Ok(Spread::Uniform { low, high })
        }
        "normal" => {
            let [mean, std] = finite(numbers(["mean", "std"])?, "normal")?;
            if std < 0.0 {
                return Err(format!("normal: std {std} is negative"));
            }
            Ok(Spread::Normal { mean, std })
        }
        "log_normal" => {
            let [median, sigma] = finite(numbers(["median", "sigma"])?, "log_normal")?;
            if median <= 0.0 {
                return Err(format!("log_normal: median {median} must be > 0 (the values are positive)"));
            }
            if sigma < 0.0 {
                return Err(format!("log_normal: sigma {sigma} is negative"));
            }
            Ok(Spread::LogNormal { median, sigma })
        }
        "grid" => {
            let items = body.as_array().ok_or("grid: expected a list of values")?;
            if items.is_empty() {
                return Err("grid: the list is empty".into());
            }
            let values: Vec<Value> = items
                .iter()
                .map(|v| Value::from_toml(v).ok_or_else(|| format!("grid: {v} is not a number, a boolean or a name")))
                .collect::<Result<_, _>>()?;
            if values.iter().any(|v| std::mem::discriminant(v) != std::mem::discriminant(&values[0])) {
                return Err("grid: the values must all be of one kind (numbers, booleans or names)".into());
            }
            Ok(Spread::Grid(values))
        }
        other => Err(format!("unknown distribution `{other}`; {expected}")),
    }
}

/// The airframe field `name` names, as path steps, checked against the base airframe.
fn airframe_path(base: &toml::Value, name: &str) -> Result<Vec<PathStep>, String> {
    let mut steps = Vec::new();
    for part in name.split('.') {
        let (key, rest) = part.split_once('[').unwrap_or((part, ""));
        if key.is_empty() {
            return Err(format!("`{name}` is not a dotted field path"));
        }
        steps.push(PathStep::Key(key.to_string()));
        for index in rest.split('[') {
            if index.is_empty() {
                continue;
            }
            let i = index.strip_suffix(']').and_then(|i| i.parse::<usize>().ok());
            steps.push(PathStep::Index(i.ok_or_else(|| format!("`{part}`: bad index"))?));
        }
    }
    let mut node = base;
    let mut walked = String::new();
    for step in &steps {
        node = match (step, node) {
            (PathStep::Key(k), toml::Value::Table(t)) => t.get(k).ok_or_else(|| {
                let known: Vec<&str> = t.keys().map(String::as_str).collect();
                if walked.is_empty() {
                    format!(
                        "unknown key `{name}`: expected an airframe field ({}. ...) or one of {}",
                        known.join(". ..., "),
                        OTHER_KEYS.join(", ")
                    )
                } else {
                    format!("the airframe has no field `{k}` in `{walked}` (expected one of: {})", known.join(", "))
                }
            })?,
            (PathStep::Index(i), toml::Value::Array(a)) => {
                a.get(*i).ok_or_else(|| format!("`{walked}` has {} entries, no index {i}", a.len()))?
            }
            (PathStep::Index(_), _) => return Err(format!("`{walked}` is not a list")),
            (PathStep::Key(k), _) => return Err(format!("`{walked}` is a value, it has no field `{k}`")),
        };
        match step {
            PathStep::Key(k) if walked.is_empty() => walked = k.clone(),
            PathStep::Key(k) => walked = format!("{walked}.{k}"),
            PathStep::Index(i) => walked = format!("{walked}[{i}]"),
        }
    }
    if node.is_table() || node.is_array() {
        return Err(format!("`{name}` is a table or a list: name one of its values"));
    }
    Ok(steps)
}

/// The value at `steps` in `node`, for writing.
pub(crate) fn field_mut<'a>(node: &'a mut toml::Value, steps: &[PathStep]) -> Option<&'a mut toml::Value> {
    steps.iter().try_fold(node, |node, step| match (step, node) {
        (PathStep::Key(k), toml::Value::Table(t)) => t.get_mut(k),
        (PathStep::Index(i), toml::Value::Array(a)) => a.get_mut(*i),
        _ => None,
    })
}

/// The spread fits what the key sets (numbers for numbers, and so on).
fn check_spread(target: &Target, spread: &Spread, base: &toml::Value, rotor_count: usize) -> Result<(), String> {
    let values: Vec<&Value> = match spread {
        Spread::Fixed(v) => vec![v],
        Spread::Grid(values) => values.iter().collect(),
        _ => Vec::new(),
    };
    let random = !matches!(spread, Spread::Fixed(_) | Spread::Grid(_));
    let numbers_only = |what: &str| {
        if values.iter().all(|v| v.as_number().is_some()) {
            Ok(())
        } else {
            Err(format!("{what} takes numbers"))
        }
    };
    match target {
        Target::Airframe(steps) => {
            let mut probe = base.clone();
            let slot = field_mut(&mut probe, steps).expect("checked path");
            match slot {
                toml::Value::Float(_) | toml::Value::Integer(_) => numbers_only("this field"),
                toml::Value::Boolean(_) if !random && values.iter().all(|v| matches!(v, Value::Bool(_))) => Ok(()),
                toml::Value::String(_) if !random && values.iter().all(|v| matches!(v, Value::Text(_))) => Ok(()),
                toml::Value::Boolean(_) => Err("this field is a switch: give true/false or a grid of them".into()),
                _ => Err("this field is a name: give it or a grid of names".into()),
            }
        }
        Target::WindSpeed | Target::WindTurbulence | Target::FailureTime => {
            numbers_only("this key")?;
            match values.iter().filter_map(|v| v.as_number()).find(|x| *x < 0.0) {
                Some(x) => Err(format!("{x} is negative")),
                None => Ok(()),
            }
        }
        Target::WindFrom => numbers_only("this key"),
        Target::FailureRotor => {
            if random {
                return Err("the failed rotor is a number 1..N (0: none) or a grid of them".into());
            }
            numbers_only("this key")?;
            match values
                .iter()
                .filter_map(|v| v.as_number())
                .find(|&x| x.fract() != 0.0 || !(0.0..=rotor_count as f64).contains(&x))
            {
                Some(x) => Err(format!("rotor {x} does not exist: the airframe has rotors 1..{rotor_count} (0: none)")),
                None => Ok(()),
            }
        }
        Target::FailureKind | Target::Gains => {
            if random {
                return Err("give a name or a grid of names".into());
            }
            for v in &values {
                match v {
                    Value::Text(s) if *target == Target::Gains || FAILURE_KINDS.contains(&s.as_str()) => {}
                    Value::Text(s) => {
                        return Err(format!("unknown failure `{s}` (expected one of: {})", FAILURE_KINDS.join(", ")))
                    }
                    other => return Err(format!("{} is not a name", other.cell())),
                }
            }
            Ok(())
        }
    }
}

/// The 1-based line where `key` (e.g. `vary."body.mass_kg"`, `limits.timeout_s`, `runs`) is
/// written, else 0.
fn line_of_key(source: &str, key: &str) -> usize {
    let needle = match key.split_once(".\"") {
        Some((_, quoted)) => format!("\"{quoted}"),
        None => key.rsplit('.').next().unwrap_or(key).to_string(),
    };
    source.lines().position(|line| line.trim_start().starts_with(&needle)).map_or(0, |i| i + 1)
}
