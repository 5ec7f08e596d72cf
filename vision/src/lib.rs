//! Pattern recognition from video, as pure functions on frames (no ffmpeg, no tokio).
//!
//! This crate will own the paper's pipeline (a MATLAB-compatible GMM foreground
//! detector, the 7×7 majority filter, OR fusion, `imfill`, region properties and the
//! Extent thresholds) and the robust recogniser that beats it (a MOG2-style
//! background model, blob tracking and a trajectory classifier), plus evaluation
//! metrics. See the "Vision" issue.
