//! `train.precision`: which kernel the learner's matrix products run on.

use hiu_shared::nn::bf16::Bf16Kernel;
use serde::{Deserialize, Serialize};

use super::ConfigError;

/// The name of a products kernel, as config.toml records it.
pub fn kernel_name(kernel: Option<Bf16Kernel>) -> &'static str {
    kernel.map_or("f32", Bf16Kernel::name)
}

/// `train.precision`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(try_from = "String", into = "String")]
pub enum Precision {
    F32,
    Bf16,
    /// bf16 where a bf16 kernel is usable here, else f32.
    #[default]
    Auto,
}

impl Precision {
    pub const NAMES: [&'static str; 3] = ["f32", "bf16", "auto"];

    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::Bf16 => "bf16",
            Precision::Auto => "auto",
        }
    }

    /// The bf16 kernel this precision runs the products on here (None: f32), or why "bf16"
    /// cannot run here.
    pub fn kernel(self) -> Result<Option<Bf16Kernel>, ConfigError> {
        match self {
            Precision::F32 => Ok(None),
            Precision::Auto => Ok(Bf16Kernel::best()),
            Precision::Bf16 => Bf16Kernel::best().map(Some).ok_or_else(|| {
                let why: Vec<String> = Bf16Kernel::ALL
                    .iter()
                    .map(|k| format!("{}: {}", k.name(), k.usable().unwrap_err()))
                    .collect();
                ConfigError(format!(
                    "train.precision = \"bf16\": no bf16 kernel runs here ({}); use \"f32\" or \"auto\"",
                    why.join("; ")
                ))
            }),
        }
    }

    /// The precision that `kernel` means, for the resolved config.
    pub fn of(kernel: Option<Bf16Kernel>) -> Precision {
        if kernel.is_some() {
            Precision::Bf16
        } else {
            Precision::F32
        }
    }
}

impl TryFrom<String> for Precision {
    type Error = ConfigError;

    fn try_from(name: String) -> Result<Self, ConfigError> {
        [Precision::F32, Precision::Bf16, Precision::Auto]
            .into_iter()
            .find(|p| p.name() == name)
            .ok_or_else(|| {
                ConfigError(format!(
                    "train.precision = \"{name}\": must be one of {}",
                    Precision::NAMES.join(", ")
                ))
            })
    }
}

impl From<Precision> for String {
    fn from(p: Precision) -> String {
        p.name().to_string()
    }
}
