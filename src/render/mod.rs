//! Offscreen wgpu rendering: GPU context, floor, Pixy2 cameras, overview, readback.
//!
//! The renderer turns poses into images and knows nothing of control:
//! - [`GpuContext`]: the one device of the process, on the adapter an [`AdapterPreference`] picks.
//! - [`FloorSpec`] / [`FloorImage`]: the floor picture, made on the CPU, mip-mapped, sampled
//!   trilinearly (anisotropic where the adapter can).
//! - [`Renderer::render_pixy`]: three [`PixyCamera`] views in one submission, one readback.
//! - [`Renderer::render_overview`]: floor, line and robot body for videos.
//! - [`golden`]: golden-frame comparison for tests and the CLI.
//! - [`floorview`]: the ideal pinhole's views drawn on the CPU from the tiled floor, for
//!   software adapters (whose raster is itself a CPU pass).
//! - [`sensor`]: the Pixy2's optics and sensor (distortion, light, noise, motion blur,
//!   rolling shutter) sampled into the raw Bayer frame, on top of a pinhole pass.
//!
//! Colours are plain 8-bit values end to end (no sRGB conversion): a floor texel of value v
//! renders as v where the view is uniform. Output is deterministic for a given adapter and
//! build (byte-identical across renders and processes on lavapipe).
//!
//! Hooks for a fault layer:
//! - floor faults (a gap over an arc, faded paint, stains, objects): paint into a
//!   [`FloorImage`] with [`FloorImage::paint_ring_arc`], [`FloorImage::paint_disc`] or the
//!   general [`FloorImage::map_region`], then [`Renderer::update_floor_region`] with the
//!   returned [`TexelRect`] (or [`Renderer::set_floor`] for a new floor);
//! - lens faults (occlusion, glare): [`Overlay`]s on each [`PixyCamera`], drawn in the same pass;
//! - sensor noise: the caller's CPU post-processing of the returned images.

mod barcode;
mod camera;
mod context;
mod floor;
pub mod floormap;
pub mod floorview;
pub mod golden;
mod obstacles;
mod readback;
mod renderer;
mod robot;
pub mod sensor;

use std::path::PathBuf;

pub use barcode::{paint_floor_barcodes, paint_smudge};
pub use camera::{
    Overlay, OverlayBlend, OverlayShape, OverviewCamera, OverviewPlacement, PixyCamera,
};
pub use context::{
    max_texture_side, AdapterInfo, AdapterPreference, GpuContext, ADAPTER_ENV,
    SOFTWARE_DRIVER_PACKAGES,
};
pub use floor::{build_mips, mip_level_count, FloorImage, FloorSpec, TexelRect, MAX_TEXELS};
pub use obstacles::ObstacleDraw;
pub use readback::{ReadbackError, ReadbackLayout};
pub use renderer::{Renderer, DEFAULT_BACKGROUND_RGB};
pub use robot::RobotDraw;

/// WGSL sources, embedded at build time (validated by a test with naga).
pub mod shaders {
    /// Textured floor quad.
    pub const FLOOR: &str = include_str!("../../shaders/floor.wgsl");
    /// Screen-space overlays of the Pixy2 views.
    pub const OVERLAY: &str = include_str!("../../shaders/overlay.wgsl");
    /// Robot body and footprint outlines in the overview.
    pub const MESH: &str = include_str!("../../shaders/mesh.wgsl");
    /// (file name, source) of every shader.
    pub const ALL: [(&str, &str); 3] = [
        ("floor.wgsl", FLOOR),
        ("overlay.wgsl", OVERLAY),
        ("mesh.wgsl", MESH),
    ];
}

/// Everything that can go wrong in rendering. Every message of this crate's own is one line;
/// where wgpu reports the cause, it is kept as the error's source (wgpu's own text, which may
/// span lines), for the one place that prints the chain.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No adapter fits the preference.
    #[error(
        "no GPU adapter for adapter choice '{preference}' (found: {found}); without a GPU, \
         install Mesa's software drivers: apt-get install {}",
        SOFTWARE_DRIVER_PACKAGES
    )]
    NoAdapter {
        /// What was asked for.
        preference: AdapterPreference,
        /// Adapters that were seen.
        found: String,
    },
    /// An adapter preference string that is not one of [`AdapterPreference::VALUES`].
    #[error(
        "unknown adapter '{value}' (from {origin}); expected one of: {}",
        AdapterPreference::VALUES
    )]
    BadAdapterPreference {
        /// The string given.
        value: String,
        /// Where it came from (a flag or the environment variable).
        origin: String,
    },
    /// The adapter would not give a device.
    #[error("cannot create the GPU device on {adapter}")]
    Device {
        /// The adapter asked, as [`AdapterInfo`] prints it.
        adapter: String,
        /// Why wgpu refused.
        #[source]
        source: wgpu::RequestDeviceError,
    },
    /// A floor picture could not be read.
    #[error("cannot read floor image '{}': {reason}", path.display())]
    FloorImage {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// Floor numbers out of range.
    #[error("invalid floor: {0}")]
    InvalidFloor(String),
    /// Camera, overlay or robot numbers out of range.
    #[error("invalid render input: {0}")]
    InvalidInput(String),
    /// The GPU reported an error (validation, out of memory, internal) inside an operation.
    #[error("GPU error while {during}")]
    Gpu {
        /// The operation, e.g. "rendering the Pixy2 views".
        during: &'static str,
        /// What wgpu reported.
        #[source]
        source: wgpu::Error,
    },
    /// Reading pixels back failed.
    #[error("reading the rendered pixels back failed")]
    Readback(#[from] ReadbackError),
    /// Reading or writing a golden image failed.
    #[error("golden image '{}': {reason}", path.display())]
    Golden {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A long step (painting the floor) ended early because the run was asked to stop.
    #[error("setting up the renderer: {0}")]
    Stopped(#[from] crate::stop::Stopped),
}

#[cfg(test)]
mod tests {
    use std::error::Error as _;

    use super::*;

    #[test]
    fn errors_keep_their_cause() {
        let gpu = RenderError::Gpu {
            during: "rendering the Pixy2 views",
            source: wgpu::Error::Validation {
                source: Box::new(std::io::Error::other("inner cause")),
                description: "Validation Error\n\nCaused by:\n  bad binding".to_string(),
            },
        };
        // Our own message is one line; wgpu's text is the source, and its own source below it.
        assert_eq!(gpu.to_string(), "GPU error while rendering the Pixy2 views");
        let cause = gpu.source().expect("the wgpu error is kept");
        assert!(cause.to_string().contains("bad binding"));
        assert_eq!(cause.source().unwrap().to_string(), "inner cause");

        let readback = RenderError::from(ReadbackError::Map(wgpu::BufferAsyncError));
        assert!(matches!(
            readback,
            RenderError::Readback(ReadbackError::Map(_))
        ));
        let cause = readback.source().expect("the readback cause is kept");
        assert_eq!(cause.to_string(), "mapping the readback buffer failed");
        assert!(
            cause.source().is_some(),
            "wgpu's map error is kept under it"
        );
    }
}
