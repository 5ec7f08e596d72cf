//! Pattern recognition from video, as pure functions on frames (no ffmpeg, no tokio).
//!
//! Built so far, the paper's pipeline (MRoCS §4.2, Algorithm 1):
//! - [`background::gmm`]: a MATLAB-compatible Gaussian-mixture foreground detector;
//! - [`filter`]: the 7×7 binary median as an exact, fast majority vote;
//! - [`region`]: `imfill` holes, 8-connected regions, `regionprops` Extent;
//! - [`paper`]: the whole pipeline and the paper's Extent thresholds;
//! - [`synth`]: synthetic shapes and videos for tests and evaluation.
//!
//! And the robust recogniser that beats it:
//! - [`background::mog2`]: a MOG2-style model with warm-up, exposure compensation,
//!   shake tolerance and frozen regions;
//! - [`robust`]: blobs, a gated constant-velocity tracker, the whole pipeline;
//! - [`trajectory`]: affine-invariant tests on the tracked path, with a real `none`.

pub mod background;
pub mod filter;
pub mod linear;
pub mod mask;
pub mod motion;
pub mod overlay;
pub mod paper;
pub mod paths;
pub mod recognizer;
pub mod region;
pub mod rng;
pub mod robust;
pub mod stabilise;
pub mod synth;
pub mod tracking;
pub mod trajectory;
pub mod waggle;

pub use mask::Mask;
pub use recognizer::{Method, Outcome, Recognizer};
pub use robust::CameraPose;

/// What a dance means geometrically.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Pattern {
    Triangle,
    Circle,
    Rectangle,
    /// No pattern: hovering, an open arc, a line, random motion.
    None,
    /// A waggle dance ([`waggle`]): a figure-eight whose runs carry a bearing
    /// and a distance. (Last, so the others keep their numbers.)
    Waggle,
}

impl Pattern {
    pub const ALL: [Pattern; 5] = [
        Pattern::Triangle,
        Pattern::Circle,
        Pattern::Rectangle,
        Pattern::None,
        Pattern::Waggle,
    ];

    /// The shapes and `none`: the classes of the paper's experiment.
    pub const SHAPES_AND_NONE: [Pattern; 4] = [
        Pattern::Triangle,
        Pattern::Circle,
        Pattern::Rectangle,
        Pattern::None,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Self::Triangle => "triangle",
            Self::Circle => "circle",
            Self::Rectangle => "rectangle",
            Self::None => "none",
            Self::Waggle => "waggle",
        }
    }
}

impl std::fmt::Display for Pattern {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
