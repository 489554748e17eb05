//! Run outputs: log rows (CSV), summary (JSON), plots (PNG), video (MP4/GIF).

pub mod compose;
pub mod draw;
pub mod heatmap;
pub mod log;
pub mod plots;
pub mod summary;
pub mod video;
