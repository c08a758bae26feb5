//! `tensorboard`: what writing TensorBoard events (`run.tensorboard`) costs a run, as
//! `system` measures it: the same runs with the events on and off, trials interleaved.

use std::path::Path;

use hiu_config::Config;

use crate::system::{self, Measured};

/// (label, config file, total env steps, actor processes): Navigation2D closes an iteration
/// every 100 env steps, the most rows per second of any shipped config.
const RUNS: [(&str, &str, usize, usize); 4] = [
    ("navigation2d", "configs/nav2d.toml", 6000, 0),
    ("navigation2d", "configs/nav2d.toml", 6000, 2),
    ("reacher", "configs/reacher.toml", 6750, 0),
    ("reacher", "configs/reacher.toml", 6750, 2),
];
const TRIALS: usize = 3;

pub fn run() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let hiu = system::hiu_binary();
    println!(
        "\n## tensorboard: the cost of writing event files (utd 1, evaluations excluded; best of {TRIALS} interleaved trials)\n"
    );
    println!(
        "| env | actors | grad steps/s, events on | off | on / off | event bytes per iteration |"
    );
    println!("|---|---|---|---|---|---|");
    let scratch = std::env::temp_dir().join(format!("hiu-bench-board-{}", std::process::id()));
    for (env, file, steps, actors) in RUNS {
        let base = Config::load(&root.join(file)).expect("a shipped config loads");
        let mut best: [Option<Measured>; 2] = [None, None];
        let mut bytes = f64::NAN;
        for _ in 0..TRIALS {
            for (slot, on) in best.iter_mut().zip([true, false]) {
                let mut config = base.clone();
                config.run.tensorboard = on;
                let run = scratch.join(format!("{env}-a{actors}-{on}"));
                let m = system::measure(&hiu, root, &config, &run, steps, actors, 1.0);
                if on {
                    bytes =
                        event_bytes(&run) / steps.div_ceil(config.train.steps_per_iteration) as f64;
                }
                if slot.as_ref().is_none_or(|b| m.grad_rate > b.grad_rate) {
                    *slot = Some(m);
                }
            }
        }
        let [Some(on), Some(off)] = best else {
            continue;
        };
        println!(
            "| {env} | {} | {:.0} | {:.0} | {:.3} | {bytes:.0} |",
            if actors == 0 {
                "in-process".to_string()
            } else {
                actors.to_string()
            },
            on.grad_rate,
            off.grad_rate,
            on.grad_rate / off.grad_rate
        );
    }
    let _ = std::fs::remove_dir_all(&scratch);
}

/// The size of run `run`'s event files.
fn event_bytes(run: &Path) -> f64 {
    let dir = run.join(hiu_run::tensorboard::TB_DIR);
    let files = std::fs::read_dir(dir).into_iter().flatten().flatten();
    files
        .filter_map(|e| e.metadata().ok())
        .map(|m| m.len() as f64)
        .sum()
}
