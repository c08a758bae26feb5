//! One run's event file: scalars and text at env-step x-values, appended and flushed as the
//! run closes iterations, and cut back to a checkpoint's step on resume or rollback, so that
//! every step is in the folder once.

use std::collections::HashSet;
use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

use prost::Message;

use super::proto::{
    Data, Event, PluginData, SessionLog, Summary, SummaryMetadata, TensorProto, TensorShapeProto,
    Value, What, DATA_CLASS_TENSOR, DT_STRING, SESSION_START,
};
use super::record::{read_records, write_record};

/// The event files' folder in a run folder.
pub const TB_DIR: &str = "tb";

/// One value of a summary, under a tag (`/` groups tags into TensorBoard's sections).
#[derive(Clone, Debug, PartialEq)]
pub struct Scalar {
    pub tag: String,
    pub value: f64,
}

impl Scalar {
    pub fn new(tag: impl Into<String>, value: f64) -> Self {
        Scalar {
            tag: tag.into(),
            value,
        }
    }
}

pub struct EventFile {
    file: BufWriter<File>,
    path: PathBuf,
    encoded: Vec<u8>,
}

/// Event files this process made: a rollback within the same second names a new one.
static FILES_MADE: AtomicU32 = AtomicU32::new(0);

fn now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

fn host() -> String {
    let name = fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
    let name: String = name.trim().chars().filter(|c| *c != '/').collect();
    if name.is_empty() {
        "host".to_string()
    } else {
        name
    }
}

/// A new file name as TensorFlow's writers form them: readers take every file whose name holds
/// "tfevents", in name order, so the seconds lead.
fn new_file_name() -> String {
    format!(
        "events.out.tfevents.{:010}.{}.{}.{}",
        now() as u64,
        host(),
        std::process::id(),
        FILES_MADE.fetch_add(1, Ordering::Relaxed)
    )
}

/// The event files in `dir`, in the order readers take them.
fn event_files(dir: &Path) -> io::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            name.contains("tfevents") && !name.ends_with(".partial")
        })
        .collect();
    files.sort();
    Ok(files)
}

impl EventFile {
    /// A new event file in `dir`, which is created if need be; its first record names the
    /// format.
    pub fn create(dir: &Path) -> io::Result<Self> {
        fs::create_dir_all(dir)?;
        let path = dir.join(new_file_name());
        let mut file = EventFile {
            file: BufWriter::new(File::create(&path)?),
            path,
            encoded: Vec::new(),
        };
        file.write_version()?;
        file.flush()?;
        Ok(file)
    }

    /// The event files in `dir` cut back to `last_step`: the summaries up to it go into one new
    /// file (each once, a cut record at a file's end dropped), the old files are removed, and a
    /// restart at `last_step + 1` tells a TensorBoard already showing later steps to drop
    /// them. Writing goes on in the new file. `dir` need not exist (a run of a build without
    /// event files, or with them turned off then).
    pub fn resume(dir: &Path, last_step: i64) -> io::Result<Self> {
        fs::create_dir_all(dir)?;
        let old = event_files(dir)?;
        let mut kept: Vec<Vec<u8>> = Vec::new();
        let mut seen = HashSet::new();
        for path in &old {
            let bytes = fs::read(path)?;
            for record in read_records(&bytes).0 {
                let Ok(event) = Event::decode(record) else {
                    continue;
                };
                let summary = matches!(event.what, Some(What::Summary(_)));
                if summary && event.step <= last_step && seen.insert(record.to_vec()) {
                    kept.push(record.to_vec());
                }
            }
        }
        let path = dir.join(new_file_name());
        let mut partial = path.clone().into_os_string();
        partial.push(".partial");
        let partial = PathBuf::from(partial);
        let mut file = EventFile {
            file: BufWriter::new(File::create(&partial)?),
            path: partial.clone(),
            encoded: Vec::new(),
        };
        file.write_version()?;
        for record in &kept {
            write_record(&mut file.file, record)?;
        }
        file.write(&Event {
            wall_time: now(),
            step: last_step + 1,
            what: Some(What::SessionLog(SessionLog {
                status: SESSION_START,
            })),
        })?;
        file.file.flush()?;
        file.file.get_ref().sync_all()?;
        fs::rename(&partial, &path)?;
        // Only now: a crash before leaves the old files, one after both (read once above).
        for p in old {
            fs::remove_file(p)?;
        }
        file.file = BufWriter::new(OpenOptions::new().append(true).open(&path)?);
        file.path = path;
        Ok(file)
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// This file cut back to `last_step` (a rollback), as `resume` does.
    pub fn cut(&mut self, last_step: i64) -> io::Result<()> {
        self.flush()?;
        let dir = self
            .path
            .parent()
            .expect("a file in a folder")
            .to_path_buf();
        *self = EventFile::resume(&dir, last_step)?;
        Ok(())
    }

    fn write_version(&mut self) -> io::Result<()> {
        self.write(&Event {
            wall_time: now(),
            step: 0,
            what: Some(What::FileVersion("brain.Event:2".to_string())),
        })
    }

    fn write(&mut self, event: &Event) -> io::Result<()> {
        self.encoded.clear();
        event.encode(&mut self.encoded).expect("a Vec grows");
        write_record(&mut self.file, &self.encoded)
    }

    /// One summary at `step` holding `values` (those not finite are left out: TensorBoard
    /// shows no gap for a missing point, and a NaN point breaks its axis).
    pub fn scalars(&mut self, step: u64, values: &[Scalar]) -> io::Result<()> {
        let value = values
            .iter()
            .filter(|s| s.value.is_finite())
            .map(|s| Value {
                tag: s.tag.clone(),
                metadata: None,
                data: Some(Data::SimpleValue(s.value as f32)),
            })
            .collect();
        self.summary(step, Summary { value })
    }

    /// `text` under `tag` at `step`, for TensorBoard's text tab (which renders Markdown).
    pub fn text(&mut self, step: u64, tag: &str, text: &str) -> io::Result<()> {
        let value = Value {
            tag: tag.to_string(),
            metadata: Some(SummaryMetadata {
                plugin_data: Some(PluginData {
                    plugin_name: "text".to_string(),
                    content: Vec::new(),
                }),
                data_class: DATA_CLASS_TENSOR,
            }),
            data: Some(Data::Tensor(TensorProto {
                dtype: DT_STRING,
                tensor_shape: Some(TensorShapeProto {}),
                string_val: vec![text.as_bytes().to_vec()],
            })),
        };
        self.summary(step, Summary { value: vec![value] })
    }

    fn summary(&mut self, step: u64, summary: Summary) -> io::Result<()> {
        self.write(&Event {
            wall_time: now(),
            step: step as i64,
            what: Some(What::Summary(summary)),
        })
    }

    /// Hands what is written to the file system, where a reader sees it.
    pub fn flush(&mut self) -> io::Result<()> {
        self.file.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn steps(dir: &Path) -> Vec<(i64, Vec<String>)> {
        let mut out = Vec::new();
        for path in event_files(dir).unwrap() {
            let bytes = fs::read(path).unwrap();
            for record in read_records(&bytes).0 {
                let event = Event::decode(record).unwrap();
                if let Some(What::Summary(s)) = event.what {
                    out.push((event.step, s.value.into_iter().map(|v| v.tag).collect()));
                }
            }
        }
        out
    }

    #[test]
    fn a_resume_keeps_each_step_up_to_the_checkpoint_once_and_drops_a_cut_record() {
        let dir = std::env::temp_dir().join(format!("hiu-tb-unit-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        let mut file = EventFile::create(&dir).unwrap();
        for step in [0, 100, 200, 300] {
            let values = [Scalar::new("a", step as f64), Scalar::new("nan", f64::NAN)];
            file.scalars(step, &values).unwrap();
        }
        file.flush().unwrap();
        let first = file.path().to_path_buf();
        // A copy left by a crash between a resume's rename and its removals, and a kill in
        // the middle of the last record.
        fs::copy(&first, dir.join("events.out.tfevents.0000000000.copy")).unwrap();
        let len = fs::metadata(&first).unwrap().len();
        OpenOptions::new()
            .write(true)
            .open(&first)
            .unwrap()
            .set_len(len - 3)
            .unwrap();

        let mut resumed = EventFile::resume(&dir, 200).unwrap();
        resumed.scalars(300, &[Scalar::new("a", 3.0)]).unwrap();
        resumed.flush().unwrap();
        let a = vec!["a".to_string()];
        assert_eq!(
            steps(&dir),
            [
                (0, a.clone()),
                (100, a.clone()),
                (200, a.clone()),
                (300, a.clone())
            ]
        );
        assert_eq!(event_files(&dir).unwrap(), [resumed.path().to_path_buf()]);

        resumed.cut(100).unwrap();
        assert_eq!(steps(&dir), [(0, a.clone()), (100, a)]);
        fs::remove_dir_all(&dir).unwrap();
    }
}
