//! The settings the runs of one env and budget differ in: `hiu report` gives each combination
//! its own section, so that variants of a method (another discount, another curriculum) are
//! put side by side instead of averaged together.

use std::collections::{BTreeMap, BTreeSet};

use hiu_config::Config;

/// Config values that are not settings of what a run learns: the seed (the report averages
/// over it), the method (its rows separate it), the build that ran, and what changes where a
/// run saves, waits or restarts but not its results. A key ending in `.` stands for its whole
/// section.
const NOT_SETTINGS: &[&str] = &[
    "run.seed",
    "run.algo",
    "run.task",
    "run.version",
    "run.kernel",
    "train.learner_threads",
    "eval.final_episodes",
    "eval.timeout_s",
    "ingress.tap",
    "actors.max_restarts",
    "actors.stall_timeout_s",
    "checkpoint.",
    // Which run a reuse takes its nets from (one per seed) is not a setting; whether it
    // freezes them is.
    "reuse.from",
    "reuse.checkpoint",
];

/// Every setting of `config` as "section.key" and its value in TOML; a value left unset (an
/// optional key) is absent.
pub fn settings_of(config: &Config) -> BTreeMap<String, String> {
    let table: toml::Table = config
        .to_toml()
        .parse()
        .expect("a config's own TOML parses");
    let mut settings = BTreeMap::new();
    flatten("", &table, &mut settings);
    settings.retain(|key, _| {
        !NOT_SETTINGS
            .iter()
            .any(|not| key == not || (not.ends_with('.') && key.starts_with(not)))
    });
    settings
}

fn flatten(prefix: &str, table: &toml::Table, out: &mut BTreeMap<String, String>) {
    for (key, value) in table {
        let key = format!("{prefix}{key}");
        match value {
            toml::Value::Table(inner) => flatten(&format!("{key}."), inner, out),
            value => {
                out.insert(key, value.to_string());
            }
        }
    }
}

/// `runs` split by the settings in which they differ, each group with its label: the differing
/// settings' values ("sac.gamma = 0.995, train.noise_correlation_steps = 20.0"; "key unset"
/// for a run without it), empty when all runs agree. Groups come in the order of their labels,
/// each group's runs in their given order.
pub fn by_setting<T>(runs: Vec<T>, config: impl Fn(&T) -> &Config) -> Vec<(String, Vec<T>)> {
    let settings: Vec<BTreeMap<String, String>> =
        runs.iter().map(|r| settings_of(config(r))).collect();
    let keys: BTreeSet<&String> = settings.iter().flat_map(|s| s.keys()).collect();
    let differing: Vec<&String> = keys
        .into_iter()
        .filter(|&key| settings.iter().any(|s| s.get(key) != settings[0].get(key)))
        .collect();
    let mut groups: BTreeMap<String, Vec<T>> = BTreeMap::new();
    for (run, setting) in runs.into_iter().zip(&settings) {
        let label = differing
            .iter()
            .map(|&key| match setting.get(key) {
                Some(value) => format!("{key} = {value}"),
                None => format!("{key} unset"),
            })
            .collect::<Vec<_>>()
            .join(", ");
        groups.entry(label).or_default().push(run);
    }
    groups.into_iter().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nav() -> Config {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        Config::load(&root.join("configs/nav2d.toml")).unwrap()
    }

    #[test]
    fn seeds_methods_builds_and_checkpoints_are_not_settings() {
        let mut other = nav();
        other.run.seed += 1;
        other.run.version = Some("0.1.0 (commit abc)".into());
        other.checkpoint.keep_last += 1;
        other.train.learner_threads = 1;
        other.eval.final_episodes = 100;
        let settings = settings_of(&other);
        assert_eq!(settings, settings_of(&nav()));
        assert_eq!(settings["sac.gamma"], "0.99");
        assert_eq!(settings["env.name"], "\"navigation2d\"");
        assert!(!settings.keys().any(|k| k.starts_with("checkpoint.")));
        let groups = by_setting(vec![nav(), other], |c| c);
        assert_eq!(groups.len(), 1);
        assert_eq!((groups[0].0.as_str(), groups[0].1.len()), ("", 2));
    }

    #[test]
    fn runs_that_differ_in_settings_are_grouped_by_their_values() {
        let mut gamma = nav();
        gamma.sac.gamma = 0.995;
        let mut both = gamma.clone();
        both.train.noise_correlation_steps = 20.0;
        let mut bounded = nav();
        bounded.ingress.max_abs_obs = Some(50.0);
        let runs = vec![(1, nav()), (2, gamma), (3, both), (4, nav()), (5, bounded)];
        let groups = by_setting(runs, |(_, c)| c);
        let shown: Vec<(String, Vec<i32>)> = groups
            .into_iter()
            .map(|(label, runs)| (label, runs.into_iter().map(|(id, _)| id).collect()))
            .collect();
        let label = |obs: &str, gamma: &str, noise: &str| {
            format!("ingress.max_abs_obs {obs}, sac.gamma = {gamma}, train.noise_correlation_steps = {noise}")
        };
        assert_eq!(
            shown,
            vec![
                (label("= 50.0", "0.99", "0.0"), vec![5]),
                (label("unset", "0.99", "0.0"), vec![1, 4]),
                (label("unset", "0.995", "0.0"), vec![2]),
                (label("unset", "0.995", "20.0"), vec![3]),
            ]
        );
    }
}
