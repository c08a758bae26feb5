//! What runs leave behind, read back: learning curves, Navigation2D's Q contours, episodes from
//! above and the reproduction report (`plots`), and grids of runs (`sweep`).

pub mod plots;
pub mod sweep;
