//! Python actor processes (`hiu_actor`) of a run, started by its `hiu train`: the Navigation2D
//! port as `--env`, or a test's own env on PYTHONPATH, and the config that names them.

use std::path::Path;
use std::process::{Child, Command, Stdio};

use super::{python, workspace_root};

/// The Python actor's `--env` for the Navigation2D port.
pub const NAV2D_PORT: &str = "hiu_actor.envs:Navigation2D";

/// `hiu train` on Navigation2D into `run` whose `count` actors are Python processes on the
/// Navigation2D port, with `args`, in the background.
pub fn start_training(run: &Path, count: usize, args: &[&str]) -> Child {
    start_training_on(run, "", count, args)
}

/// As `start_training`, with `env_lines` opening the config's `[env]` table.
pub fn start_training_on(run: &Path, env_lines: &str, count: usize, args: &[&str]) -> Child {
    training(run, &TrainedOn::nav2d_port(env_lines), count, args)
        .spawn()
        .expect("hiu runs")
}

/// What a test's Python processes run on: their `--env`, the lines that open the config's
/// `[env]` table and those that replace its `final_episodes` line, a folder for PYTHONPATH.
pub struct TrainedOn<'a> {
    pub port: &'a str,
    /// The config the run's is made from, under configs/.
    pub base: &'a str,
    pub env_lines: &'a str,
    pub final_eval_lines: &'a str,
    pub python_path: Option<&'a Path>,
}

impl<'a> TrainedOn<'a> {
    /// The Navigation2D port on configs/nav2d.toml, `env_lines` opening its `[env]` table.
    pub fn nav2d_port(env_lines: &'a str) -> Self {
        TrainedOn {
            port: NAV2D_PORT,
            base: "nav2d.toml",
            env_lines,
            final_eval_lines: "final_episodes = 100",
            python_path: None,
        }
    }
}

/// The `hiu train` command of a run into `run` whose `count` actors are Python processes (and
/// its evaluator too, for an external env) on `on`, with `args`; its config written next to `run`.
pub fn training(run: &Path, on: &TrainedOn, count: usize, args: &[&str]) -> Command {
    std::fs::create_dir_all(run).unwrap();
    let base = std::fs::read_to_string(workspace_root().join("configs").join(on.base)).unwrap();
    assert!(base.contains("\nfinal_episodes = 100\n"));
    let base = base
        .replace("[env]\n", &format!("[env]\n{}", on.env_lines))
        .replace(
            "\nfinal_episodes = 100\n",
            &format!("\n{}\n", on.final_eval_lines),
        );
    let config = format!(
        "{base}\n[actors]\ncount = {count}\ncommand = [{:?}, \"-m\", \"hiu_actor\", \"--env\", {:?}]\n",
        python().to_string_lossy(),
        on.port
    );
    let config_path = run.with_extension("toml");
    std::fs::write(&config_path, config).unwrap();
    let mut command = Command::new(env!("CARGO_BIN_EXE_hiu"));
    command
        .args(["train", "--quiet", "--config"])
        .arg(&config_path)
        .arg("--run-dir")
        .arg(run)
        .args(args)
        .current_dir(workspace_root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    if let Some(dir) = on.python_path {
        command.env("PYTHONPATH", dir);
    }
    command
}
