//! How a report section's runs depart from the paper's set-up of their env: the settings in
//! which their config differs from the env's paper config (`configs/`, built in, so that a
//! report written anywhere says the same), and their budget against the paper's table (the
//! configs run the reference code's iterations, docs/algorithm.md section 8).

use std::collections::BTreeSet;

use hiu_config::Config;

use super::settings::settings_of;

/// An env of the paper: its id, its set-up as `configs/` gives it, and the training steps of
/// the paper's table.
struct PaperSetUp {
    env: &'static str,
    file: &'static str,
    text: &'static str,
    steps: usize,
}

const PAPER: [PaperSetUp; 4] = [
    PaperSetUp {
        env: "navigation2d",
        file: "configs/nav2d_paper.toml",
        text: include_str!("../../../../configs/nav2d_paper.toml"),
        steps: 15_000,
    },
    PaperSetUp {
        env: "reacher",
        file: "configs/reacher.toml",
        text: include_str!("../../../../configs/reacher.toml"),
        steps: 150_000,
    },
    PaperSetUp {
        env: "pusher",
        file: "configs/pusher.toml",
        text: include_str!("../../../../configs/pusher.toml"),
        steps: 150_000,
    },
    PaperSetUp {
        env: "tray",
        file: "configs/tray.toml",
        text: include_str!("../../../../configs/tray.toml"),
        steps: 1_500_000,
    },
];

/// Settings that say how a run was carried out, not what it learned from: the transport, the
/// input bounds (the env's own, resolved), the products' precision (each run names its
/// kernel), and the budget (stated apart).
const NOT_DEPARTURES: [&str; 5] = [
    "actors.",
    "ingress.",
    "train.precision",
    "train.iterations",
    "train.steps_per_iteration",
];

/// The line that opens the section of runs like `config`: its departures from the paper's
/// set-up of its env, or that it is that set-up; nothing for an env the paper does not have.
pub(super) fn departures_line(config: &Config) -> Result<String, String> {
    let Some(set_up) = PAPER.iter().find(|p| p.env == config.env.name) else {
        return Ok(String::new());
    };
    let file = set_up.file;
    let paper: Config =
        toml::from_str(set_up.text).map_err(|e| format!("{file}: {}", e.message()))?;
    let paper = paper.resolved().map_err(|e| format!("{file}: {e}"))?;
    let (ours, theirs) = (settings_of(config), settings_of(&paper));
    let keys: BTreeSet<&String> = ours.keys().chain(theirs.keys()).collect();
    let mut departures: Vec<String> = keys
        .into_iter()
        .filter(|key| !NOT_DEPARTURES.iter().any(|not| key.starts_with(not)))
        .filter(|&key| ours.get(key) != theirs.get(key))
        .map(|key| {
            let value = |v: Option<&String>| v.map_or("unset".to_string(), |v| v.to_string());
            format!(
                "{key} = {} (the paper's: {})",
                value(ours.get(key)),
                value(theirs.get(key))
            )
        })
        .collect();
    // Within an iteration of the table's figure is that figure (Reacher's 67 x 2250 = 150750).
    let steps = config.total_env_steps();
    if steps.abs_diff(set_up.steps) >= config.train.steps_per_iteration {
        departures.push(format!(
            "{steps} env steps (the paper's table: {})",
            set_up.steps
        ));
    }
    Ok(match departures.is_empty() {
        true => format!("The paper's set-up (`{file}`).\n\n"),
        false => format!(
            "Departures from the paper's set-up (`{file}`): {}.\n\n",
            departures.join(", ")
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(file: &str) -> Config {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
        Config::load(&root.join(file)).unwrap().resolved().unwrap()
    }

    #[test]
    fn a_section_names_each_setting_and_the_budget_that_differ_from_the_paper() {
        let mut paper = config("pusher.toml");
        paper.train.iterations = 50;
        assert_eq!(
            departures_line(&paper).unwrap(),
            "The paper's set-up (`configs/pusher.toml`).\n\n"
        );
        // How a run is carried out is not a departure.
        paper.actors.count = 0;
        paper.train.learner_threads = 1;
        assert!(departures_line(&paper)
            .unwrap()
            .starts_with("The paper's set-up"));
        assert_eq!(
            departures_line(&config("pusher_frontier.toml")).unwrap(),
            "Departures from the paper's set-up (`configs/pusher.toml`): \
             env.capture_start_anchor = \"cylinder\" (the paper's: \"arm\"), \
             env.capture_start_curriculum = \"frontier\" (the paper's: \"uniform\"), \
             env.capture_start_heading = \"any\" (the paper's: \"goal\"), \
             env.capture_starts = 1.0 (the paper's: unset), \
             env.train_episode_length = 200 (the paper's: 1001), \
             600000 env steps (the paper's table: 150000).\n\n"
        );
        // Beyond the paper: nothing to compare with.
        assert_eq!(departures_line(&config("nav2d_4.toml")).unwrap(), "");
    }
}
