//! What the picture shows: the scene's geometry (no GPU), and with the renderer the shaders,
//! the golden images and the export; with the viewer its state machine. One test binary.

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "../common/mod.rs"]
mod common;

mod campbell;
mod figures;
mod golden;
#[cfg(feature = "render")]
mod render;
mod scene;
#[cfg(feature = "gui")]
mod viewer_state;
