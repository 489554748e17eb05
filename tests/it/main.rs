//! The integration tests, in one binary so that wgpu and rapier are linked once: one module
//! per area. Run one area with `cargo test --release --test it AREA::`.

mod render_common;
mod skip;

mod architecture;
mod camera_model;
mod camera_model_loop;
mod camera_pipeline;
mod camera_sampling;
mod cli;
mod config_check;
mod controller_safety;
mod controllers;
mod docs;
mod faults;
mod fuzz;
mod live;
mod mcap;
mod paper_reference;
mod pixy2_link;
mod plant_attitude;
mod plant_closed_loop;
mod plant_motors;
mod plant_obstacles;
mod plant_rapier;
mod plant_sensors;
mod render_barcode;
mod render_fast;
mod render_frames;
mod render_geometry;
mod render_golden;
mod render_shaders;
mod robust;
mod scenarios;
mod signals;
mod speed;
mod sweep;
mod track_paths;
mod video_compose;
mod video_gif;
mod video_mp4;
mod vision_barcode;
mod vision_extractor;
mod vision_firmware;
mod vision_props;
