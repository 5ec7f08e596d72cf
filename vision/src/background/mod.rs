//! Background models: foreground masks from a static camera's frames.

pub mod gmm;
pub mod mog2;
