//! An actor process's training starts on disk, so that the process that takes over its slot
//! (the launcher restarts a crashed or stalled actor; a resumed run starts its actors again)
//! goes on from them: the episodes it has finished, which Pusher's capture-start ramp counts,
//! and what the env's training starts have learned (`Env::training_starts_state`, Pusher's
//! frontier curriculum). Without it a restarted actor would begin its ramp or curriculum
//! again from the pocket.
//!
//! The file is two lines of text: `episodes_finished N` and `values V1 V2 ...` (f64 written so
//! that they read back exactly). It is replaced atomically (written beside, then renamed), so
//! a process killed mid-write leaves the previous one.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use hiu_envs::acting::Actor;

use hiu_shared::run_folder::slot_file;

/// How often an actor writes its training starts (after its first batch, then at this
/// interval and once more when it stops): a killed actor's successor loses at most this much
/// of them.
const SAVE_EVERY: Duration = Duration::from_secs(5);
/// How often an actor's log shows what its training starts have learned (the frontier
/// curriculum's capture rates), as an in-process run's train.log does every iteration.
const SUMMARY_EVERY: Duration = Duration::from_secs(60);

/// Where one actor slot keeps its training starts.
#[derive(Clone, Debug)]
pub struct TrainingStartsFile {
    path: PathBuf,
}

/// What the file holds.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainingStarts {
    pub episodes_finished: u64,
    pub values: Vec<f64>,
}

impl TrainingStartsFile {
    /// The file of actor slot `actor_id` in the run folder's `actors/`.
    pub fn of_slot(run_dir: &Path, actor_id: u32) -> Self {
        TrainingStartsFile {
            path: slot_file(run_dir, actor_id, "training_starts"),
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The slot's training starts; `None` where no process of the slot has written any.
    pub fn load(&self) -> Result<Option<TrainingStarts>, String> {
        let text = match std::fs::read_to_string(&self.path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(format!("cannot read {}: {e}", self.path.display())),
        };
        parse(&text)
            .map(Some)
            .map_err(|why| format!("{}: {why}", self.path.display()))
    }

    pub fn save(&self, starts: &TrainingStarts) -> Result<(), String> {
        let mut text = format!("episodes_finished {}\nvalues", starts.episodes_finished);
        for v in &starts.values {
            text.push_str(&format!(" {v}"));
        }
        text.push('\n');
        let fail = |e: std::io::Error| format!("cannot write {}: {e}", self.path.display());
        if let Some(dir) = self.path.parent() {
            std::fs::create_dir_all(dir).map_err(fail)?;
        }
        hiu_shared::file::replace(&self.path, text.as_bytes()).map_err(fail)
    }
}

/// Keeps an actor's training starts in its slot's file.
pub(crate) struct StartsKeeper<'a> {
    file: &'a TrainingStartsFile,
    /// When it last wrote them (`None`: not yet, so the first batch writes them at once).
    saved: Option<Instant>,
    /// When it last logged their summary (`None`: not yet).
    summarized: Option<Instant>,
    /// A failed write is logged once; the actor goes on without the file.
    failed: bool,
}

impl<'a> StartsKeeper<'a> {
    /// Puts `actor` where the slot's file left its training starts, if it can; a file it
    /// cannot use is logged and the actor starts afresh (and overwrites it).
    pub(crate) fn resume(
        file: &'a TrainingStartsFile,
        actor: &mut Actor,
        log: &mut dyn FnMut(&str),
    ) -> Self {
        let went_on = file.load().and_then(|found| {
            found
                .map(|s| {
                    actor
                        .continue_training_starts(s.episodes_finished, &s.values)
                        .map(|()| s.episodes_finished)
                        .map_err(|why| format!("{}: {why}", file.path().display()))
                })
                .transpose()
        });
        match went_on {
            Ok(Some(episodes)) => log(&format!(
                "training starts: going on from {} ({episodes} episodes finished)",
                file.path().display()
            )),
            Ok(None) => {}
            Err(why) => log(&format!("training starts: ignoring {why}; starting afresh")),
        }
        StartsKeeper {
            file,
            saved: None,
            summarized: None,
            failed: false,
        }
    }

    /// Whether it is time to write the starts again.
    pub(crate) fn due(&self) -> bool {
        self.saved.is_none_or(|t| t.elapsed() >= SAVE_EVERY)
    }

    /// Writes the starts; their summary goes to `log` every `SUMMARY_EVERY` and, with `last`
    /// (the actor stops), once more.
    pub(crate) fn save(&mut self, actor: &Actor, last: bool, log: &mut dyn FnMut(&str)) {
        self.saved = Some(Instant::now());
        let summary_due = self.summarized.is_none_or(|t| t.elapsed() >= SUMMARY_EVERY);
        if let Some(summary) = actor
            .training_starts_summary()
            .filter(|_| last || summary_due)
        {
            self.summarized = self.saved;
            log(&format!("training starts: {summary}"));
        }
        let starts = TrainingStarts {
            episodes_finished: actor.episodes_finished,
            values: actor.training_starts_state(),
        };
        if let Err(why) = self.file.save(&starts) {
            if !self.failed {
                log(&format!("training starts not kept: {why}"));
            }
            self.failed = true;
        }
    }
}

fn parse(text: &str) -> Result<TrainingStarts, String> {
    let mut lines = text.lines();
    let mut field = |name: &str| {
        lines
            .next()
            .and_then(|l| l.strip_prefix(name))
            .ok_or(format!("expected a line beginning with '{name}'"))
    };
    let episodes = field("episodes_finished ")?;
    let episodes_finished = episodes
        .trim()
        .parse()
        .map_err(|_| format!("episodes_finished '{episodes}' is not a count"))?;
    let values = field("values")?
        .split_whitespace()
        .map(|v| {
            v.parse()
                .map_err(|_| format!("value '{v}' is not a number"))
        })
        .collect::<Result<_, _>>()?;
    Ok(TrainingStarts {
        episodes_finished,
        values,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn training_starts_read_back_exactly_and_damage_is_named() {
        let dir = std::env::temp_dir().join(format!("hiu-starts-{}", std::process::id()));
        let file = TrainingStartsFile::of_slot(&dir, 3);
        assert_eq!(file.load(), Ok(None));
        let starts = TrainingStarts {
            episodes_finished: 1234,
            values: vec![0.1, 1.0 / 3.0, 0.0, 20.0, 1e-300],
        };
        file.save(&starts).unwrap();
        assert_eq!(file.load(), Ok(Some(starts.clone())));
        let empty = TrainingStarts {
            episodes_finished: 7,
            values: vec![],
        };
        file.save(&empty).unwrap();
        assert_eq!(file.load(), Ok(Some(empty)));
        for (text, why) in [
            ("", "expected a line beginning with 'episodes_finished '"),
            (
                "episodes_finished x\nvalues\n",
                "episodes_finished 'x' is not a count",
            ),
            (
                "episodes_finished 3\n",
                "expected a line beginning with 'values'",
            ),
            (
                "episodes_finished 3\nvalues 0.5 abc\n",
                "value 'abc' is not a number",
            ),
        ] {
            std::fs::write(file.path(), text).unwrap();
            let err = file.load().unwrap_err();
            assert!(err.ends_with(why), "{err}");
            assert!(err.contains("actor-3.training_starts"), "{err}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_actor_log_shows_what_its_frontier_curriculum_learned() {
        use hiu_envs::pusher::{CaptureAnchor, CaptureCurriculum, CaptureStarts};
        use hiu_envs::{build_env, EnvOptions};
        use hiu_shared::policy::PolicyNet;

        let options = EnvOptions {
            max_episode_steps: Some(5),
            capture_starts: CaptureStarts {
                fraction: 1.0,
                anchor: CaptureAnchor::Cylinder,
                curriculum: CaptureCurriculum::Frontier,
                ..CaptureStarts::default()
            },
            ..EnvOptions::default()
        };
        let env = build_env("pusher", &options).unwrap();
        let policy = PolicyNet::new(10, 3, 8, 0, None).unwrap();
        let mut actor = Actor::new(env, policy, 0, 1);
        let dir = std::env::temp_dir().join(format!("hiu-summary-{}", std::process::id()));
        let file = TrainingStartsFile::of_slot(&dir, 0);
        let mut lines = Vec::new();
        let mut keeper = StartsKeeper::resume(&file, &mut actor, &mut |l| lines.push(l.into()));
        let mut record = vec![0.0; actor.layout().record_len()];
        for _ in 0..12 {
            actor.step_random(&mut record);
        }
        // The first save shows the summary, the next ones within a minute do not, the last does.
        for last in [false, false, true] {
            keeper.save(&actor, last, &mut |l| lines.push(l.to_string()));
        }
        assert_eq!(lines.len(), 2, "{lines:?}");
        for line in &lines {
            assert!(
                line.starts_with("training starts: frontier curriculum, capture rate"),
                "{line}"
            );
        }
        // Two episodes of five steps ended: one or two bins hold a rate, the rest show "-".
        let tried = lines[1].split(": ").last().unwrap();
        let rated = tried.split(' ').filter(|r| *r != "-").count();
        assert!((1..=2).contains(&rated), "{tried}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
