//! Checkpoints and run folders written by older builds: a run from before the precision
//! setting resumes in f32, an older progress.csv gains its new columns and task names on
//! resume (a header that lost a column is refused), and an earlier build's data counters
//! restore without an episode count.

// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::checkpoints;

use std::fs;

use hiu_config::Precision;
use hiu_run::progress::{BatchCounters, DataCounters};
use hiu_run::train::{no_pictures, resume, train, Display};

use checkpoints::{nav_config, progress, stopped_copy};
use common::temp_dir;

#[test]
fn a_run_from_before_the_precision_setting_resumes_in_f32() {
    let mut config = nav_config();
    config.train.iterations = 4;
    config.train.precision = Precision::F32;
    let whole = temp_dir("whole-f32");
    train(&config, &whole, Display::Quiet, no_pictures).unwrap();
    let rows = progress(&whole);
    // Its config.toml as an older `hiu` wrote it: neither train.precision nor run.kernel.
    let run = temp_dir("older-version");
    stopped_copy(&whole, &run, "iter-000002");
    let text = fs::read_to_string(run.join("config.toml")).unwrap();
    let old: String = text
        .lines()
        .filter(|l| !l.starts_with("precision =") && !l.starts_with("kernel ="))
        .map(|l| format!("{l}\n"))
        .collect();
    assert!(old.len() < text.len(), "both keys were written: {text}");
    fs::write(run.join("config.toml"), old).unwrap();
    resume(&run, None, Display::Quiet, no_pictures).unwrap();
    assert_eq!(progress(&run), rows);
    let log = fs::read_to_string(run.join("train.log")).unwrap();
    assert!(log.contains("matrix products: f32"), "{log}");
    for dir in [whole, run] {
        fs::remove_dir_all(dir).unwrap();
    }
}

/// `csv` without the columns whose names start with `prefix`.
fn without_columns(csv: &str, prefix: &str) -> String {
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let keep: Vec<bool> = header.iter().map(|c| !c.starts_with(prefix)).collect();
    csv.lines()
        .map(|line| {
            let cells: Vec<&str> = (line.split(',').zip(&keep))
                .filter(|(_, &k)| k)
                .map(|(c, _)| c)
                .collect();
            cells.join(",") + "\n"
        })
        .collect()
}

#[test]
fn a_progress_csv_of_an_older_build_gains_its_new_columns_and_task_names_on_resume() {
    let mut config = nav_config();
    config.train.iterations = 4;
    let whole = temp_dir("whole-columns");
    train(&config, &whole, Display::Quiet, no_pictures).unwrap();
    let run = temp_dir("older-columns");
    stopped_copy(&whole, &run, "iter-000002");
    let csv = fs::read_to_string(run.join("progress.csv")).unwrap();
    // An older build: no captured columns, and tasks labelled by index.
    let older = without_columns(&csv, "captured_");
    assert!(older.len() < csv.len(), "no captured columns: {csv}");
    let (header, rows) = older.split_once('\n').unwrap();
    let legacy = header.replace("_x,", "_task_0,").replace("_y,", "_task_1,");
    assert!(
        legacy.contains("return_task_0,") && legacy.contains("alpha_task_1,"),
        "{legacy}"
    );
    let older = format!("{legacy}\n{rows}");
    fs::write(run.join("progress.csv"), &older).unwrap();
    resume(&run, None, Display::Quiet, no_pictures).unwrap();
    // Navigation2D has no gate, so its captured cells are empty in every row anyway.
    assert_eq!(progress(&run), progress(&whole));
    let log = fs::read_to_string(run.join("train.log")).unwrap();
    assert!(
        log.contains(
            "progress.csv: new columns captured_compound, captured_x, captured_y \
             (empty in the rows before this resume)"
        ),
        "{log}"
    );
    // A header that lost or renamed a column is another run's file.
    stopped_copy(&whole, &run, "iter-000002");
    fs::write(
        run.join("progress.csv"),
        csv.replacen("loss_q", "loss_critic", 1),
    )
    .unwrap();
    let error = resume(&run, None, Display::Quiet, no_pictures)
        .unwrap_err()
        .to_string();
    assert!(
        error.ends_with("progress.csv: the header is not the one this run's config writes"),
        "{error}"
    );
    for dir in [whole, run] {
        fs::remove_dir_all(dir).unwrap();
    }
}

#[test]
fn data_counters_survive_their_words_and_an_earlier_builds_words_have_no_episode_count() {
    let mut counters = DataCounters::new();
    for ended in [false, true, false, true, true] {
        counters.add_transition(ended);
    }
    counters.transitions_rejected = 2;
    counters.batches_mut().received = 7;
    assert_eq!(counters.episodes, Some(3));
    assert_eq!(DataCounters::from_words(&counters.to_words()), counters);
    let before = &counters.to_words()[..DataCounters::WORDS_BEFORE_EPISODES];
    let restored = DataCounters::from_words(before);
    assert_eq!(restored.episodes, None);
    assert_eq!(restored.transitions_rejected, 2);
    assert_eq!(restored.batches.as_ref().map(|b| b.received), Some(7));
    // Without a count none is started, and none is made up in the words.
    let mut uncounted = DataCounters {
        batches: Some(BatchCounters::default()),
        ..DataCounters::default()
    };
    uncounted.add_transition(true);
    assert_eq!(DataCounters::from_words(&uncounted.to_words()), uncounted);
}
