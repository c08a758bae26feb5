//! Checkpoints on disk: `RUN_DIR/checkpoints/iter-NNNNNN/` (at an iteration's end) or
//! `iter-NNNNNN-step-NNNNNNNNN/` (that many env steps into the next iteration), each a folder of
//! safetensors files and `checkpoint.toml`: the run's counters and every file's size and CRC-32,
//! itself covered by the CRC-32 on its first line.
//!
//! Writing: the files go into `.tmp-NAME/` and are fsynced, `checkpoint.toml` last; renaming the
//! folder to `NAME` is the commit point, then the parent is fsynced. Killed at any moment, a
//! write leaves the complete new checkpoint or a `.tmp-` folder that nothing reads (the next
//! write removes it); older checkpoints beyond `keep_last` are deleted only after the commit.
//!
//! Reading checks sizes and checksums before parsing anything: a checkpoint that fails is
//! reported by file and never loaded.

use std::fs;
use std::io::Read;
use std::path::{Path, PathBuf};

use safetensors::tensor::{Dtype, TensorView};
use safetensors::SafeTensors;
use serde::{Deserialize, Serialize};

use hiu_shared::file::write_synced;

pub const CHECKPOINTS_DIR: &str = "checkpoints";
pub const META_FILE: &str = "checkpoint.toml";
const FORMAT: &str = "hiu-checkpoint-2";
const TMP_PREFIX: &str = ".tmp-";
const CHECKSUM_PREFIX: &str = "checksum = \"crc32:";

/// Where the run stood when the checkpoint was taken.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Counters {
    /// Iterations closed (progress.csv holds rows 0..=iteration).
    pub iteration: usize,
    /// Env steps offered since then, refused transitions included.
    pub iteration_steps: usize,
    pub env_steps: u64,
    pub grad_steps: u64,
    /// progress.csv's `wall_s` at the checkpoint; a resumed run's clock continues from it.
    pub wall_s: f64,
    /// In-process actors whose state is stored (0 when the actors live in other processes).
    pub actors: usize,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileSum {
    pub name: String,
    pub bytes: u64,
    /// CRC-32 (IEEE), 8 hex digits.
    pub crc32: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Meta {
    pub format: String,
    pub counters: Counters,
    pub files: Vec<FileSum>,
}

/// The folder name of the checkpoint `iteration_steps` env steps after iteration `iteration`.
pub fn name(iteration: usize, iteration_steps: usize) -> String {
    if iteration_steps == 0 {
        format!("iter-{iteration:06}")
    } else {
        format!("iter-{iteration:06}-step-{iteration_steps:09}")
    }
}

/// (iteration, steps into the next) of a committed checkpoint's folder name.
fn parse_name(name: &str) -> Option<(usize, usize)> {
    let rest = name.strip_prefix("iter-")?;
    let (iteration, steps) = match rest.split_once("-step-") {
        Some((i, s)) => (i, s),
        None => (rest, "0"),
    };
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    if !(digits(iteration) && digits(steps)) {
        return None;
    }
    Some((iteration.parse().ok()?, steps.parse().ok()?))
}

/// The committed checkpoints in `dir`, newest first.
pub fn list(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut found: Vec<((usize, usize), PathBuf)> = entries
        .filter_map(|e| {
            let e = e.ok()?;
            let key = parse_name(e.file_name().to_str()?)?;
            Some((key, e.path()))
        })
        .collect();
    found.sort_by_key(|(key, _)| std::cmp::Reverse(*key));
    found.into_iter().map(|(_, p)| p).collect()
}

fn crc32(bytes: &[u8]) -> String {
    format!("{:08x}", crc32fast::hash(bytes))
}

fn sync_dir(dir: &Path) -> std::io::Result<()> {
    fs::File::open(dir)?.sync_all()
}

/// One tensor to write: little-endian bytes of a slice, with its shape.
pub struct Tensor<'a> {
    dtype: Dtype,
    shape: Vec<usize>,
    bytes: &'a [u8],
}

impl<'a> Tensor<'a> {
    pub fn f32(values: &'a [f32], shape: &[usize]) -> Self {
        Tensor {
            dtype: Dtype::F32,
            shape: shape.to_vec(),
            bytes: bytemuck::cast_slice(values),
        }
    }

    pub fn f64(values: &'a [f64], shape: &[usize]) -> Self {
        Tensor {
            dtype: Dtype::F64,
            shape: shape.to_vec(),
            bytes: bytemuck::cast_slice(values),
        }
    }

    pub fn u64(values: &'a [u64], shape: &[usize]) -> Self {
        Tensor {
            dtype: Dtype::U64,
            shape: shape.to_vec(),
            bytes: bytemuck::cast_slice(values),
        }
    }
}

/// A checkpoint being written into its temporary folder.
pub struct Writer {
    dir: PathBuf,
    name: String,
    tmp: PathBuf,
    files: Vec<FileSum>,
}

impl Writer {
    /// Starts checkpoint `name` in `dir` (created if needed), removing what killed writes left.
    pub fn begin(dir: &Path, name: &str) -> Result<Writer, String> {
        let error =
            |e: std::io::Error| format!("cannot write a checkpoint in {}: {e}", dir.display());
        fs::create_dir_all(dir).map_err(error)?;
        for entry in fs::read_dir(dir).map_err(error)?.flatten() {
            if entry.file_name().to_string_lossy().starts_with(TMP_PREFIX) {
                fs::remove_dir_all(entry.path()).map_err(error)?;
            }
        }
        let tmp = dir.join(format!("{TMP_PREFIX}{name}"));
        fs::create_dir(&tmp).map_err(error)?;
        Ok(Writer {
            dir: dir.to_path_buf(),
            name: name.to_string(),
            tmp,
            files: Vec::new(),
        })
    }

    /// Writes `tensors` as the safetensors file `file` of the checkpoint, streamed from the
    /// slices (a replay buffer is not copied), then reads it back for its checksum and fsyncs it.
    pub fn file(&mut self, file: &str, tensors: &[(String, Tensor)]) -> Result<(), String> {
        let path = self.tmp.join(file);
        let error = |e: &dyn std::fmt::Display| format!("cannot write {}: {e}", path.display());
        let views = tensors
            .iter()
            .map(|(n, t)| {
                TensorView::new(t.dtype, t.shape.clone(), t.bytes)
                    .map(|v| (n.as_str(), v))
                    .map_err(|e| error(&format!("tensor {n}: {e}")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        safetensors::serialize_to_file(views, &None, &path).map_err(|e| error(&e))?;
        let mut reader = fs::File::open(&path).map_err(|e| error(&e))?;
        let (mut hasher, mut bytes) = (crc32fast::Hasher::new(), 0u64);
        let mut chunk = vec![0u8; 1 << 20];
        loop {
            let n = reader.read(&mut chunk).map_err(|e| error(&e))?;
            if n == 0 {
                break;
            }
            hasher.update(&chunk[..n]);
            bytes += n as u64;
        }
        reader.sync_all().map_err(|e| error(&e))?;
        self.files.push(FileSum {
            name: file.to_string(),
            bytes,
            crc32: format!("{:08x}", hasher.finalize()),
        });
        Ok(())
    }

    /// Writes checkpoint.toml, commits the folder under its name and deletes all but the
    /// newest `keep_last` checkpoints. Returns the checkpoint's folder and its size in bytes.
    pub fn commit(self, counters: Counters, keep_last: usize) -> Result<(PathBuf, u64), String> {
        let bytes: u64 = self.files.iter().map(|f| f.bytes).sum();
        let meta = Meta {
            format: FORMAT.to_string(),
            counters,
            files: self.files,
        };
        let body = toml::to_string(&meta).expect("checkpoint metadata always serialises");
        let text = format!(
            "{CHECKSUM_PREFIX}{}\"  # of every byte below this line\n{body}",
            crc32(body.as_bytes())
        );
        let target = self.dir.join(&self.name);
        let commit = || -> std::io::Result<()> {
            write_synced(&self.tmp.join(META_FILE), text.as_bytes())?;
            sync_dir(&self.tmp)?;
            // Only a checkpoint of this same point can be in the way (one taken, then resumed
            // from): the new one replaces it.
            if target.exists() {
                fs::remove_dir_all(&target)?;
            }
            fs::rename(&self.tmp, &target)?;
            sync_dir(&self.dir)
        };
        commit().map_err(|e| format!("cannot commit checkpoint {}: {e}", target.display()))?;
        for old in list(&self.dir).into_iter().skip(keep_last) {
            // A checkpoint that cannot be deleted costs disk space, not correctness.
            let _ = fs::remove_dir_all(old);
        }
        Ok((target, bytes + text.len() as u64))
    }
}

/// A committed checkpoint whose checkpoint.toml is intact.
#[derive(Debug)]
pub struct Checkpoint {
    pub dir: PathBuf,
    pub meta: Meta,
}

impl Checkpoint {
    /// Reads and checks `dir/checkpoint.toml`. Errors name the file and say what is wrong.
    pub fn open(dir: &Path) -> Result<Checkpoint, String> {
        let path = dir.join(META_FILE);
        let name = path.display();
        let text = fs::read(&path).map_err(|e| format!("cannot read {name}: {e}"))?;
        let newline = text.iter().position(|&b| b == b'\n').unwrap_or(text.len());
        let (first, body) = (&text[..newline], &text[(newline + 1).min(text.len())..]);
        let recorded = std::str::from_utf8(first)
            .ok()
            .and_then(|l| l.strip_prefix(CHECKSUM_PREFIX))
            .and_then(|l| l.get(..8));
        if recorded != Some(crc32(body).as_str()) {
            return Err(format!("{name}: checksum mismatch (the file is damaged)"));
        }
        let body = std::str::from_utf8(body).map_err(|e| format!("{name}: {e}"))?;
        let meta: Meta = toml::from_str(body).map_err(|e| format!("{name}: {}", e.message()))?;
        if meta.format != FORMAT {
            return Err(format!(
                "{name}: format {}, this hiu reads {FORMAT}",
                meta.format
            ));
        }
        Ok(Checkpoint {
            dir: dir.to_path_buf(),
            meta,
        })
    }

    pub fn has(&self, file: &str) -> bool {
        self.meta.files.iter().any(|f| f.name == file)
    }

    /// Reads the checkpoint's file `file`, refusing it unless size and checksum match.
    pub fn read(&self, file: &str) -> Result<Tensors, String> {
        let path = self.dir.join(file);
        let name = path.display();
        let sum = self
            .meta
            .files
            .iter()
            .find(|f| f.name == file)
            .ok_or_else(|| format!("{}: {META_FILE} lists no {file}", self.dir.display()))?;
        let data = fs::read(&path).map_err(|e| format!("cannot read {name}: {e}"))?;
        if data.len() as u64 != sum.bytes {
            return Err(format!(
                "{name} is {} bytes, {META_FILE} says {} (truncated?)",
                data.len(),
                sum.bytes
            ));
        }
        if crc32(&data) != sum.crc32 {
            return Err(format!("{name}: checksum mismatch (the file is damaged)"));
        }
        Ok(Tensors { path, data })
    }
}

/// The verified bytes of one safetensors file of a checkpoint.
pub struct Tensors {
    path: PathBuf,
    data: Vec<u8>,
}

impl Tensors {
    /// Whether the file holds a tensor named `tensor` (newer checkpoints hold more).
    pub fn contains(&self, tensor: &str) -> bool {
        SafeTensors::deserialize(&self.data).is_ok_and(|t| t.tensor(tensor).is_ok())
    }

    fn view(&self, tensor: &str, dtype: Dtype) -> Result<TensorView<'_>, String> {
        let name = self.path.display();
        let tensors = SafeTensors::deserialize(&self.data).map_err(|e| format!("{name}: {e}"))?;
        let view = tensors
            .tensor(tensor)
            .map_err(|_| format!("{name} holds no tensor {tensor}"))?;
        if view.dtype() != dtype {
            return Err(format!(
                "{name}: tensor {tensor} is {:?}, expected {dtype:?}",
                view.dtype()
            ));
        }
        Ok(view)
    }

    /// The row count of the f32 matrix `tensor`, whose width `f32` then checks.
    pub fn rows(&self, tensor: &str) -> Result<usize, String> {
        match self.view(tensor, Dtype::F32)?.shape() {
            &[rows, _] => Ok(rows),
            other => Err(format!(
                "{}: tensor {tensor} has shape {other:?}, expected a matrix",
                self.path.display()
            )),
        }
    }

    fn values<T, const N: usize>(
        &self,
        tensor: &str,
        dtype: Dtype,
        shape: &[usize],
        from_le: fn([u8; N]) -> T,
    ) -> Result<Vec<T>, String> {
        let view = self.view(tensor, dtype)?;
        if view.shape() != shape {
            return Err(format!(
                "{}: tensor {tensor} has shape {:?}, the configured run needs {shape:?}",
                self.path.display(),
                view.shape()
            ));
        }
        // The file's bytes have no alignment guarantee: decode, do not cast.
        Ok(view
            .data()
            .chunks_exact(N)
            .map(|b| from_le(b.try_into().expect("chunks of N bytes")))
            .collect())
    }

    pub fn f32(&self, tensor: &str, shape: &[usize]) -> Result<Vec<f32>, String> {
        self.values(tensor, Dtype::F32, shape, f32::from_le_bytes)
    }

    pub fn f64(&self, tensor: &str, shape: &[usize]) -> Result<Vec<f64>, String> {
        self.values(tensor, Dtype::F64, shape, f64::from_le_bytes)
    }

    pub fn u64(&self, tensor: &str, shape: &[usize]) -> Result<Vec<u64>, String> {
        self.values(tensor, Dtype::U64, shape, u64::from_le_bytes)
    }

    /// The f64 vector `tensor`, of whatever length it has (its reader checks the values).
    pub fn f64_vector(&self, tensor: &str) -> Result<Vec<f64>, String> {
        match self.view(tensor, Dtype::F64)?.shape() {
            &[n] => self.f64(tensor, &[n]),
            other => Err(format!(
                "{}: tensor {tensor} has shape {other:?}, expected a vector",
                self.path.display()
            )),
        }
    }

    /// The f64 tensor `tensor` of `rows` rows (`&[]`: one row, a vector) in the first of
    /// `widths` it has (this build's width first, then earlier builds'), and that width; the
    /// error is the one of the first width.
    pub fn f64_rows(
        &self,
        tensor: &str,
        rows: &[usize],
        widths: &[usize],
    ) -> Result<(Vec<f64>, usize), String> {
        first_width(|shape| self.f64(tensor, shape), rows, widths)
    }

    /// `f64_rows` for a u64 tensor.
    pub fn u64_rows(
        &self,
        tensor: &str,
        rows: &[usize],
        widths: &[usize],
    ) -> Result<(Vec<u64>, usize), String> {
        first_width(|shape| self.u64(tensor, shape), rows, widths)
    }
}

/// What `read` gives for `rows` rows of the first of `widths` it accepts, and that width.
fn first_width<T>(
    read: impl Fn(&[usize]) -> Result<Vec<T>, String>,
    rows: &[usize],
    widths: &[usize],
) -> Result<(Vec<T>, usize), String> {
    let shape = |width: usize| [rows, &[width]].concat();
    let first = read(&shape(widths[0]));
    widths[1..]
        .iter()
        .fold(first.map(|v| (v, widths[0])), |found, &width| {
            found.or_else(|e| read(&shape(width)).map(|v| (v, width)).map_err(|_| e))
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_sort_by_iteration_then_steps_and_others_are_ignored() {
        assert_eq!(parse_name(&name(12, 0)), Some((12, 0)));
        assert_eq!(parse_name(&name(9, 150)), Some((9, 150)));
        for other in [
            "iter-",
            "iter-12-step-",
            "iter-1x",
            ".tmp-iter-000001",
            "iter-000003.refused",
        ] {
            assert_eq!(parse_name(other), None, "{other}");
        }
        let dir = std::env::temp_dir().join(format!("hiu-ckpt-names-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        for n in [
            name(9, 150),
            name(10, 0),
            name(2, 0),
            ".tmp-iter-000011".into(),
        ] {
            fs::create_dir_all(dir.join(n)).unwrap();
        }
        let names: Vec<String> = list(&dir)
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            ["iter-000010", "iter-000009-step-000000150", "iter-000002"]
        );
        fs::remove_dir_all(&dir).unwrap();
    }
}
