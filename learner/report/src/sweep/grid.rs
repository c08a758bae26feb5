//! A sweep file: env configs x methods x seeds x overrides, expanded into one resolved config
//! per run and checked whole, so that a mistake anywhere stops the sweep before any run.
//!
//! ```toml
//! configs = ["../nav2d.toml"]                 # env configs, relative to this file
//! methods = ["hiusac-1", "hiusac-2", "sac"]   # "sac": one run per env task; "sac:x": task x
//! seeds = [610, 710, 810]
//! steps = 15000            # optional overrides: one value for every run, or a list of values,
//! actors = 0               # each a grid dimension that also names the run folders
//! learner_threads = 1
//! precision = "bf16"       # optional: one value for every run (train.precision)
//! ```

use std::path::Path;

use hiu_algo::tasks::build_policy;
use hiu_config::{Algo, Config, ConfigError, Precision};

/// The keys a sweep file may hold.
const KEYS: [&str; 7] = [
    "configs",
    "methods",
    "seeds",
    "steps",
    "actors",
    "learner_threads",
    "precision",
];

/// One run of a sweep: its folder's name under the sweep's output folder and its config.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepRun {
    pub name: String,
    pub config: Config,
}

/// An override of the sweep file: its values and whether it was given as a list (then it is a
/// grid dimension, and its value is part of each run folder's name).
struct Override {
    values: Vec<u64>,
    listed: bool,
}

/// One method of `methods`: an algorithm, and for SAC the env task it learns (`None`: every
/// task of the env, one run each).
#[derive(Clone, Debug, PartialEq)]
struct Method {
    algo: Algo,
    task: Option<String>,
}

/// An error of sweep `file`, on one line (toml's messages may span several).
fn error(file: &Path, text: String) -> ConfigError {
    let parts: Vec<&str> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    ConfigError(format!("sweep {}: {}", file.display(), parts.join("; ")))
}

/// Reads sweep file `file` and returns every run it describes, in file order (grids, configs,
/// methods, seeds, overrides), each config resolved and validated.
pub fn load_grid(file: &Path) -> Result<Vec<SweepRun>, ConfigError> {
    let text = std::fs::read_to_string(file)
        .map_err(|e| ConfigError(format!("cannot read sweep {}: {e}", file.display())))?;
    let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        let line = e.span().map_or(String::new(), |s| {
            format!("line {}: ", text[..s.start].matches('\n').count() + 1)
        });
        error(file, format!("{line}{}", e.message()))
    })?;
    let mut runs = Vec::new();
    match table.get("grid") {
        Some(grids) => {
            if let Some(key) = table.keys().find(|k| *k != "grid") {
                return Err(error(
                    file,
                    format!("{key}: unknown key beside [[grid]] (put it into each [[grid]])"),
                ));
            }
            let grids = grids
                .as_array()
                .filter(|g| g.iter().all(toml::Value::is_table));
            let grids = grids.ok_or_else(|| error(file, "grid: must be [[grid]] tables".into()))?;
            for (i, grid) in grids.iter().enumerate() {
                let table = grid.as_table().expect("checked to be a table");
                let keys = Keys {
                    file,
                    prefix: format!("grid[{i}]."),
                    table,
                };
                runs.extend(keys.runs()?);
            }
        }
        None => {
            runs = Keys {
                file,
                prefix: String::new(),
                table: &table,
            }
            .runs()?
        }
    }
    if let Some(twice) = runs.iter().enumerate().find_map(|(i, r)| {
        runs[..i]
            .iter()
            .any(|o| o.name == r.name)
            .then_some(&r.name)
    }) {
        return Err(error(
            file,
            format!("run {twice} comes twice (a method or seed listed twice?)"),
        ));
    }
    Ok(runs)
}

/// The runs whose folder name starts with one of `only` (all of them when `only` is empty), or
/// why none does: `--only` reruns part of a grid, one env of the paper's, say.
pub fn select(runs: Vec<SweepRun>, only: &[String]) -> Result<Vec<SweepRun>, ConfigError> {
    if only.is_empty() {
        return Ok(runs);
    }
    if let Some(unmatched) = only
        .iter()
        .find(|o| !runs.iter().any(|r| r.name.starts_with(o.as_str())))
    {
        let names: Vec<&str> = runs.iter().map(|r| r.name.as_str()).collect();
        return Err(ConfigError(format!(
            "--only {unmatched}: no run's folder name starts so (runs: {})",
            names.join(", ")
        )));
    }
    Ok(runs
        .into_iter()
        .filter(|r| only.iter().any(|o| r.name.starts_with(o.as_str())))
        .collect())
}

/// One grid's table of a sweep file, and where it is, for messages.
struct Keys<'a> {
    file: &'a Path,
    /// `grid[i].` for the i-th `[[grid]]`, empty for a file of one grid.
    prefix: String,
    table: &'a toml::Table,
}

impl Keys<'_> {
    fn error(&self, text: String) -> ConfigError {
        error(self.file, format!("{}{text}", self.prefix))
    }

    /// The grid's runs, in order: configs, methods, seeds, overrides.
    fn runs(&self) -> Result<Vec<SweepRun>, ConfigError> {
        if let Some(key) = self.table.keys().find(|k| !KEYS.contains(&k.as_str())) {
            return Err(self.error(format!("{key}: unknown key (allowed: {})", KEYS.join(", "))));
        }
        let configs = self.strings("configs")?;
        let methods = self
            .strings("methods")?
            .iter()
            .enumerate()
            .map(|(i, m)| parse_method(m).map_err(|e| self.error(format!("methods[{i}] = {e}"))))
            .collect::<Result<Vec<_>, _>>()?;
        let seeds = match self.table.get("seeds") {
            Some(toml::Value::Array(list)) if !list.is_empty() => self.numbers("seeds")?,
            _ => None,
        }
        .ok_or_else(|| self.error("seeds: must be a non-empty list of integers >= 0".into()))?;
        let overrides = [
            self.numbers("steps")?,
            self.numbers("actors")?,
            self.numbers("learner_threads")?,
        ];
        let precision = match self.table.get("precision") {
            None => None,
            Some(toml::Value::String(name)) => Some(
                Precision::try_from(name.clone())
                    .map_err(|e| self.error(format!("precision: {}", e.0)))?,
            ),
            Some(_) => {
                return Err(self.error(format!(
                    "precision: must be one of {} (one value for every run)",
                    Precision::NAMES.join(", ")
                )))
            }
        };
        let base = self.file.parent().unwrap_or(Path::new("."));
        let mut runs = Vec::new();
        let mut envs: Vec<(String, &str)> = Vec::new();
        for (i, path) in configs.iter().enumerate() {
            let key = format!("{}configs[{i}] = \"{path}\"", self.prefix);
            let file = base.join(path);
            let mut config =
                Config::load(&file).map_err(|e| error(self.file, format!("{key}: {e}")))?;
            config.anchor(file.parent().unwrap_or(Path::new(".")));
            if let Some(precision) = precision {
                config.train.precision = precision;
            }
            if let Some((_, other)) = envs.iter().find(|(env, _)| *env == config.env.name) {
                return Err(error(
                    self.file,
                    format!("{key}: {} again (also {other}); one config per env, as the report groups runs by env", config.env.name),
                ));
            }
            envs.push((config.env.name.clone(), path));
            let ctx = Context {
                file: self.file,
                key: &key,
            };
            for method in &methods {
                for task in ctx.tasks_of(&config, method)? {
                    for &seed in &seeds.values {
                        let one = Single {
                            method,
                            task: task.as_deref(),
                            seed,
                        };
                        runs.extend(ctx.expand(&config, &one, &overrides)?);
                    }
                }
            }
        }
        Ok(runs)
    }

    /// `key`'s value: a non-empty list of strings.
    fn strings(&self, key: &str) -> Result<Vec<String>, ConfigError> {
        let bad = || self.error(format!("{key}: must be a non-empty list of strings"));
        let Some(value) = self.table.get(key) else {
            return Err(self.error(format!("{key}: missing")));
        };
        let list = value.as_array().filter(|l| !l.is_empty()).ok_or_else(bad)?;
        list.iter()
            .map(|v| v.as_str().map(str::to_string).ok_or_else(bad))
            .collect()
    }

    /// `key`'s value, if present: a non-negative integer, or a list of them.
    fn numbers(&self, key: &str) -> Result<Option<Override>, ConfigError> {
        let bad = || self.error(format!("{key}: must be an integer >= 0 or a list of them"));
        let number = |v: &toml::Value| {
            v.as_integer()
                .and_then(|n| u64::try_from(n).ok())
                .ok_or_else(bad)
        };
        match self.table.get(key) {
            None => Ok(None),
            Some(toml::Value::Array(list)) => Ok(Some(Override {
                values: list.iter().map(number).collect::<Result<_, _>>()?,
                listed: true,
            })),
            Some(v) => Ok(Some(Override {
                values: vec![number(v)?],
                listed: false,
            })),
        }
    }
}

/// `hiusac-1`, `hiusac-2`, `sac` (every task) or `sac:TASK`.
fn parse_method(text: &str) -> Result<Method, String> {
    let (algo, task) = match text.split_once(':') {
        Some(("sac", task)) => (Algo::Sac, Some(task.to_string())),
        Some(_) => return Err(format!("\"{text}\": only sac takes a task (sac:TASK)")),
        None => {
            let algo = <Algo as clap::ValueEnum>::from_str(text, false).map_err(|_| {
                format!("\"{text}\": must be hiusac-1, hiusac-2, sac (one run per env task) or sac:TASK")
            })?;
            (algo, None)
        }
    };
    Ok(Method { algo, task })
}

/// Where in the sweep file a config comes from, for messages.
struct Context<'a> {
    file: &'a Path,
    key: &'a str,
}

/// One point of the grid before the overrides.
struct Single<'a> {
    method: &'a Method,
    task: Option<&'a str>,
    seed: u64,
}

impl Context<'_> {
    /// The env task names `method` trains on with `config`'s env: none for HIU-SAC (it trains
    /// all), the named one or every one for SAC; an unknown task is an error.
    fn tasks_of(
        &self,
        config: &Config,
        method: &Method,
    ) -> Result<Vec<Option<String>>, ConfigError> {
        if method.algo != Algo::Sac {
            return Ok(vec![None]);
        }
        // The config's spec: an external env's is the config's own.
        let spec = config
            .env
            .spec()
            .map_err(|e| error(self.file, e.to_string()))?;
        let names = &spec.task_names;
        match &method.task {
            None => Ok(names.iter().cloned().map(Some).collect()),
            Some(task) => {
                let mut probe = config.clone();
                probe.run.algo = Algo::Sac;
                probe.run.task = Some(task.clone());
                let (_, tasks) = build_policy(&probe, &spec).map_err(|e| {
                    error(
                        self.file,
                        format!(
                            "methods: sac:{task} on {} ({}): {e}",
                            config.env.name, self.key
                        ),
                    )
                })?;
                Ok(vec![Some(names[tasks.columns[0]].clone())])
            }
        }
    }

    /// The runs of one grid point, one per combination of the overrides' values.
    fn expand(
        &self,
        config: &Config,
        single: &Single,
        overrides: &[Option<Override>; 3],
    ) -> Result<Vec<SweepRun>, ConfigError> {
        const NAMES: [&str; 3] = ["steps", "actors", "learner_threads"];
        let mut combos: Vec<Vec<Option<u64>>> = vec![Vec::new()];
        for o in overrides.iter() {
            let values: Vec<Option<u64>> = match o {
                Some(o) => o.values.iter().copied().map(Some).collect(),
                None => vec![None],
            };
            combos = combos
                .iter()
                .flat_map(|c| values.iter().map(move |v| [c.clone(), vec![*v]].concat()))
                .collect();
        }
        let mut runs = Vec::new();
        for combo in combos {
            let mut c = config.clone();
            c.run.algo = single.method.algo;
            c.run.task = single.task.map(str::to_string);
            c.run.seed = single.seed;
            c.run.version = None;
            // A sweep's runs share the cores: the paper's in-process loop on one thread each,
            // unless the sweep file says otherwise.
            c.actors.count = combo[1].unwrap_or(0) as usize;
            c.train.learner_threads = combo[2].unwrap_or(1) as usize;
            if let Some(steps) = combo[0] {
                c.set_total_env_steps(&format!("steps = {steps}"), steps)
                    .map_err(|e| error(self.file, format!("{e} of {}", self.key)))?;
            }
            c.validate()
                .map_err(|e| error(self.file, format!("{} with these overrides: {e}", self.key)))?;
            let env = hiu_shared::file::name_part(&c.env.name);
            let mut name = format!("{env}-{}", c.run.algo.name());
            if let Some(task) = single.task {
                name.push_str(&format!("-{}", hiu_shared::file::name_part(task)));
            }
            name.push_str(&format!("-s{}", single.seed));
            for ((o, key), value) in overrides.iter().zip(NAMES).zip(&combo) {
                if let (Some(Override { listed: true, .. }), Some(v)) = (o, value) {
                    name.push_str(&format!("-{key}{v}"));
                }
            }
            runs.push(SweepRun { name, config: c });
        }
        Ok(runs)
    }
}
