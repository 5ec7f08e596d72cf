//! Background models: foreground masks from a static camera's frames.

pub mod gmm;
pub mod mog2;

use crate::mask::Mask;

/// Checks a frame against the size the model was built for and sizes the output
/// mask to match: a model's per-pixel state cannot follow a resolution change.
fn fit_output(model: (usize, usize), frame: (u32, u32), mask: &mut Mask) {
    let (w, h) = model;
    assert_eq!(frame, (w as u32, h as u32), "frame size changed");
    mask.fit(w, h);
}
