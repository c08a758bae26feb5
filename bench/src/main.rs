//! `hiu-bench`: performance measurements printed as tables, ratios taken within one run.
//!
//! `cargo run --release -p hiu-bench -- learner [nav|reacher|tray]` (or `envs`, `gemm`,
//! `system`, `python`, `transport [BATCH...]`, `tensorboard`, `--bench-all`; `step SIZE ...`
//! times one configuration's steps alone).

mod board;
mod envs;
mod gemm_rate;
mod learner;
mod python_actors;
mod system;
mod transport;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("transport-publisher") {
        transport::publisher(&args[1..]);
        return;
    }
    let which: Vec<&str> = args.iter().map(String::as_str).collect();
    if which.first() == Some(&"step") {
        step(&which[1..]);
        return;
    }
    let all = which.contains(&"--bench-all");
    let mut ran = false;
    if all || which.contains(&"learner") {
        let sizes: Vec<&str> = which
            .iter()
            .copied()
            .filter(|w| {
                ![
                    "learner",
                    "envs",
                    "gemm",
                    "system",
                    "python",
                    "transport",
                    "tensorboard",
                    "--bench-all",
                ]
                .contains(w)
            })
            .collect();
        let unknown = learner::unknown_sizes(&sizes);
        if !unknown.is_empty() {
            eprintln!(
                "hiu-bench learner: no size named {} (sizes: nav, reacher, tray)",
                unknown.join(", ")
            );
            std::process::exit(2);
        }
        learner::run(&sizes);
        learner::against_sac(&sizes);
        ran = true;
    }
    if all || which.contains(&"envs") {
        envs::run();
        ran = true;
    }
    if all || which.contains(&"gemm") {
        gemm_rate::compare();
        ran = true;
    }
    if all || which.contains(&"system") {
        system::run();
        ran = true;
    }
    if all || which.contains(&"python") {
        python_actors::run();
        ran = true;
    }
    if all || which.contains(&"transport") {
        let batches: Vec<usize> = which.iter().filter_map(|w| w.parse().ok()).collect();
        transport::run(&batches);
        ran = true;
    }
    if all || which.contains(&"tensorboard") {
        board::run();
        ran = true;
    }
    if !ran {
        eprintln!(
            "usage: hiu-bench (learner [nav|reacher|tray] | step SIZE [LANES] [STEPS] [f32|bf16] [hiusac|sac] | envs | gemm | system | python | transport | tensorboard | --bench-all)"
        );
        std::process::exit(2);
    }
}

/// `hiu-bench step ...`: its line, or its error and exit code 2.
fn step(args: &[&str]) {
    match learner::sustained(args) {
        Ok(line) => println!("{line}"),
        Err(why) => {
            eprintln!("hiu-bench step: {why}");
            std::process::exit(2);
        }
    }
}
