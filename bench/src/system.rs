//! `system`: the whole training system end to end, the learner with 1, 2 and 4 actor processes
//! beside the in-process loop, at utd 1 (the paper's one gradient step per env step) and utd 0
//! (actors and learner run free), on Navigation2D and Reacher.
//!
//! Each row is one `hiu train` (the binary next to this one) on the env's config with
//! evaluations cut to one step of one episode, so their cost stays out of the rates; the rates
//! are taken between the first and the last `progress.csv` row (start-up and the first
//! iteration excluded). The learner's CPU time is read from `/proc/PID/stat` (its own threads,
//! not its actor processes) over its whole life: CPU-seconds per wall-second below its thread
//! count is time it spent waiting (blocked or parked), for data or for actors' credit.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use hiu_config::{Config, DEFAULT_NICE};

/// (label, config file, total env steps) per env: Reacher runs 3 of its iterations.
const ENVS: [(&str, &str, usize); 2] = [
    ("navigation2d", "configs/nav2d.toml", 6000),
    ("reacher", "configs/reacher.toml", 6750),
];
const ACTORS: [usize; 4] = [0, 1, 2, 4];
/// Trials of every row; a row shows its fastest.
const TRIALS: usize = 2;

pub struct Measured {
    pub env_rate: f64,
    pub grad_rate: f64,
    learner_cpu_share: f64,
    threads: String,
}

pub fn run() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let hiu = hiu_binary();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!(
        "\n## system: learner and actor processes end to end ({cores} cores; evaluations excluded; best of {TRIALS} interleaved trials)\n"
    );
    println!("| env | utd | actors | actors' nice | env steps/s | grad steps/s | vs in-process (grad) | env steps vs nice 0 | learner CPU/wall | learner threads |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let scratch = std::env::temp_dir().join(format!("hiu-bench-system-{}", std::process::id()));
    for (env, file, steps) in ENVS {
        let config = Config::load(&root.join(file)).expect("a shipped config loads");
        // Free-running actors also at the learner's own priority (nice 0), to show what
        // `actors.nice` buys the learner and costs them.
        let rows: Vec<(f64, usize, i32)> = [(1.0, DEFAULT_NICE), (0.0, DEFAULT_NICE), (0.0, 0)]
            .into_iter()
            .flat_map(|(utd, nice)| ACTORS.map(|actors| (utd, actors, nice)))
            // The in-process loop always takes one step per env step.
            .filter(|&(utd, actors, nice)| actors > 0 || (utd == 1.0 && nice == DEFAULT_NICE))
            .collect();
        // Trials interleaved over the rows, so that a slow minute of a shared machine costs one
        // trial of every row rather than all trials of one; each row keeps its fastest.
        let mut best: Vec<Option<Measured>> = rows.iter().map(|_| None).collect();
        for _ in 0..TRIALS {
            for (slot, &(utd, actors, nice)) in best.iter_mut().zip(&rows) {
                let run = scratch.join(format!("{env}-utd{utd}-a{actors}-n{nice}"));
                let mut config = config.clone();
                config.actors.nice = nice;
                // Free-running actors deliver thousands of env steps per second: ten times the
                // steps, or their rows would last under a second.
                let steps = if utd == 0.0 { 10 * steps } else { steps };
                let m = measure(&hiu, root, &config, &run, steps, actors, utd);
                if slot.as_ref().is_none_or(|b| m.grad_rate > b.grad_rate) {
                    *slot = Some(m);
                }
            }
        }
        let in_process_grad = best[0].as_ref().map_or(f64::NAN, |m| m.grad_rate);
        let env_rate_at_nice_0 = |utd, actors| {
            let same =
                |&(&(u, a, n), _): &(&(f64, usize, i32), _)| u == utd && a == actors && n == 0;
            rows.iter()
                .zip(&best)
                .find(same)
                .and_then(|(_, m)| m.as_ref())
                .map(|m| m.env_rate)
        };
        for (m, &(utd, actors, nice)) in best.iter().flatten().zip(&rows) {
            let vs_nice_0 = env_rate_at_nice_0(utd, actors)
                .map_or("-".to_string(), |base| format!("{:.2}", m.env_rate / base));
            println!(
                "| {env} | {utd} | {} | {} | {:.0} | {:.0} | {:.2} | {vs_nice_0} | {:.2} | {} |",
                if actors == 0 {
                    "in-process".to_string()
                } else {
                    actors.to_string()
                },
                if actors == 0 {
                    "-".to_string()
                } else {
                    nice.to_string()
                },
                m.env_rate,
                m.grad_rate,
                m.grad_rate / in_process_grad,
                m.learner_cpu_share,
                m.threads
            );
        }
    }
    let _ = std::fs::remove_dir_all(&scratch);
}

/// The `hiu` binary next to this one; without it the process ends with a note.
pub fn hiu_binary() -> PathBuf {
    let hiu = std::env::current_exe().expect("exe").with_file_name("hiu");
    if !hiu.exists() {
        eprintln!(
            "this bench needs the hiu binary next to it: cargo build --release -p hiu-cli --bin hiu"
        );
        std::process::exit(2);
    }
    hiu
}

/// One `hiu train` of `steps` env steps with `actors` actor processes at `utd`.
pub fn measure(
    hiu: &Path,
    root: &Path,
    base: &Config,
    run: &Path,
    steps: usize,
    actors: usize,
    utd: f64,
) -> Measured {
    let _ = std::fs::remove_dir_all(run);
    std::fs::create_dir_all(run.parent().unwrap()).expect("scratch folder");
    let mut config = base.clone();
    config.eval.episodes = 1;
    config.eval.horizon = 1;
    config.eval.final_episodes = 0;
    config.checkpoint.every_iterations = 0;
    let per_iteration = config.train.steps_per_iteration;
    config.train.iterations = steps.div_ceil(per_iteration);
    let config_path = run.with_extension("toml");
    std::fs::write(&config_path, config.to_toml()).expect("write config");
    let mut child = Command::new(hiu)
        .args(["train", "--quiet", "--config"])
        .arg(&config_path)
        .args(["--actors", &actors.to_string(), "--utd", &utd.to_string()])
        .arg("--run-dir")
        .arg(run)
        .current_dir(root)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("hiu train starts");
    let (cpu, lifetime) = cpu_seconds_until_exit(&mut child);
    let (env_rate, grad_rate) = rates(&run.join("progress.csv"));
    // In process the config's threads; with actors the learner logs what it chose.
    let threads = if actors == 0 {
        Some(config.train.learner_threads.to_string())
    } else {
        std::fs::read_to_string(run.join("train.log"))
            .ok()
            .and_then(|log| lanes_of(&log))
    }
    .unwrap_or_else(|| "?".into());
    Measured {
        env_rate,
        grad_rate,
        learner_cpu_share: cpu / lifetime,
        threads,
    }
}

/// The learner's own CPU time (utime + stime of all its threads, from /proc) at its last sample
/// before it exits, polled every 50 ms, and its lifetime (s).
fn cpu_seconds_until_exit(child: &mut Child) -> (f64, f64) {
    let stat = PathBuf::from(format!("/proc/{}/stat", child.id()));
    let ticks = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    let mut last = 0.0;
    let started = Instant::now();
    loop {
        if let Ok(Some(status)) = child.try_wait() {
            assert!(status.success(), "hiu train failed: {status}");
            return (last, started.elapsed().as_secs_f64());
        }
        if let Some(seconds) = std::fs::read_to_string(&stat)
            .ok()
            .and_then(|s| process_cpu_ticks(&s))
            .map(|t| t / ticks)
        {
            last = seconds;
        }
        assert!(
            started.elapsed() < Duration::from_secs(1800),
            "hiu train hangs"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// utime + stime (fields 14 and 15) of a /proc/PID/stat line; the command name in parentheses
/// may hold spaces, so fields are counted after its closing parenthesis.
fn process_cpu_ticks(stat: &str) -> Option<f64> {
    let after = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = after.split(' ').collect();
    // After the name, field 3 (state) is index 0: utime is field 14, stime 15.
    let utime: f64 = fields.get(11)?.parse().ok()?;
    let stime: f64 = fields.get(12)?.parse().ok()?;
    Some(utime + stime)
}

/// Env and gradient steps per second between the first and the last iteration's row.
fn rates(progress: &Path) -> (f64, f64) {
    let csv = std::fs::read_to_string(progress).expect("the run wrote progress.csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let col = |name: &str| header.iter().position(|&c| c == name).expect(name);
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|c| c.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    let (first, last) = (&rows[1], rows.last().expect("rows"));
    let wall = last[col("wall_s")] - first[col("wall_s")];
    let per_s = |name: &str| (last[col(name)] - first[col(name)]) / wall;
    (per_s("env_steps"), per_s("grad_steps"))
}

/// The learner's lane count from its log line, if it printed one.
fn lanes_of(log: &str) -> Option<String> {
    log.lines()
        .find_map(|l| l.split("learner threads: ").nth(1))
        .map(|rest| rest.split_whitespace().next().unwrap_or("?").to_string())
}
