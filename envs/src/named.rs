//! Choices that configs spell by name (an observation layout, a capture start's anchor, ...).

/// An option with a few variants, each with the name a config gives it.
pub trait Named: Copy + PartialEq + 'static {
    /// Every variant with its name, as configs give it.
    const VARIANTS: &'static [(&'static str, Self)];

    /// The variant called `name`, if any.
    fn from_name(name: &str) -> Option<Self> {
        Self::VARIANTS
            .iter()
            .find(|(n, _)| *n == name)
            .map(|&(_, variant)| variant)
    }

    /// Its name in configs.
    fn name(self) -> &'static str {
        Self::VARIANTS
            .iter()
            .find(|(_, variant)| *variant == self)
            .map(|&(n, _)| n)
            .expect("VARIANTS names every variant")
    }

    /// Every name, comma-separated, for a message that lists the choices.
    fn names() -> String {
        let names: Vec<_> = Self::VARIANTS.iter().map(|&(n, _)| n).collect();
        names.join(", ")
    }
}
