//! `[reuse]`: start a run from another run's composable policies and their critics
//! (docs/algorithm.md, section 10).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReuseConfig {
    /// The trained run folder (a HIU-SAC run of the same env, K and network sizes); relative
    /// to the folder of the config file that gives it, recorded absolute.
    pub from: PathBuf,
    /// Whether the reused parts stay as they are (true, the default) or are fine-tuned.
    #[serde(default = "frozen_by_default")]
    pub freeze: bool,
    /// The checkpoint folder of `from` the nets were taken from: its newest intact one when
    /// the run started, which the run folder's config.toml records (not to be set by hand).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint: Option<PathBuf>,
}

fn frozen_by_default() -> bool {
    true
}

impl ReuseConfig {
    /// Makes a relative `from` absolute under `config_dir`, the folder of the config file.
    pub fn anchor(&mut self, config_dir: &Path) {
        if self.from.is_relative() {
            // A config named without a folder lies in the current one.
            let dir = match config_dir.as_os_str().is_empty() {
                true => Path::new("."),
                false => config_dir,
            };
            let base = std::path::absolute(dir).unwrap_or_else(|_| dir.into());
            self.from = base.join(&self.from);
        }
    }
}
