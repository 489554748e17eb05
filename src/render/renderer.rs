//! The renderer: pipelines, the floor texture, render targets and readback buffers, all made
//! once and reused frame to frame.

use std::borrow::Cow;
use std::ops::Range;

use bytemuck::{Pod, Zeroable};
use image::RgbaImage;
use nalgebra::Matrix4;

use super::camera::{
    Overlay, OverlayBlend, OverlayShape, OverviewCamera, OverviewPlacement, PixyCamera,
};
use super::context::{AdapterInfo, AdapterPreference, GpuContext};
use super::floor::{
    build_mips_above, mip_sizes, next_mip, update_mips_above, FloorImage, FloorSpec, TexelRect,
};
use super::readback::{ReadbackError, ReadbackLayout};
use super::robot::{body_mesh, footprint_mesh, MeshVertex, RobotDraw};
use super::{shaders, RenderError};

/// Colour of whatever lies beyond the floor's edge, 8-bit RGB.
pub const DEFAULT_BACKGROUND_RGB: [u8; 3] = [96, 96, 96];

const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
const FLOOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// Uniform slots: three Pixy2 cameras, then the overview.
const SLOTS: u64 = 4;
const OVERVIEW_SLOT: u64 = 3;

/// Per-camera uniform block; matches `struct Camera` in the shaders.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct CameraUniform {
    view_proj: [[f32; 4]; 4],
    image_size: [f32; 4],
    floor_size: [f32; 4],
}

impl CameraUniform {
    fn new(m: &Matrix4<f64>, image: [u32; 2], floor: [f64; 2]) -> Self {
        let mut view_proj = [[0f32; 4]; 4];
        for (c, col) in view_proj.iter_mut().enumerate() {
            for (r, v) in col.iter_mut().enumerate() {
                *v = m[(r, c)] as f32;
            }
        }
        Self {
            view_proj,
            image_size: [image[0] as f32, image[1] as f32, 0.0, 0.0],
            floor_size: [floor[0] as f32, floor[1] as f32, 0.0, 0.0],
        }
    }
}

/// One overlay as the overlay shader takes it.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct OverlayInstance {
    bounds: [f32; 4],
    geom: [f32; 4],
    kind_width: [f32; 4],
    color: [f32; 4],
}

impl OverlayInstance {
    fn new(o: &Overlay) -> Self {
        let (lo, hi) = o.bounds();
        // One more pixel so that the quad surely covers every pixel the shape can touch.
        let bounds = [
            (lo[0] - 1.0) as f32,
            (lo[1] - 1.0) as f32,
            (hi[0] + 1.0) as f32,
            (hi[1] + 1.0) as f32,
        ];
        let (kind, geom) = match o.shape {
            OverlayShape::Disc { center, radius } => (
                0.0,
                [center[0] as f32, center[1] as f32, radius as f32, 0.0],
            ),
            OverlayShape::Rect { min, max } => (
                1.0,
                [min[0] as f32, min[1] as f32, max[0] as f32, max[1] as f32],
            ),
        };
        Self {
            bounds,
            geom,
            kind_width: [kind, o.transition() as f32, 0.0, 0.0],
            color: [
                f32::from(o.rgb[0]) / 255.0,
                f32::from(o.rgb[1]) / 255.0,
                f32::from(o.rgb[2]) / 255.0,
                o.alpha.clamp(0.0, 1.0) as f32,
            ],
        }
    }
}

struct FloorGpu {
    size: [f64; 2],
    /// CPU mip levels above level 0 (level 1 first), for partial updates; level 0 is the
    /// caller's floor picture, which the renderer does not copy. Made on the first
    /// [`Renderer::update_floor_region`] (from the picture it is given): a floor that is
    /// never updated, the common case, keeps no CPU copy of its mips (21 MB for the stock
    /// 4 m floor).
    above: Option<Vec<RgbaImage>>,
    /// Size of every level, texels, level 0 first.
    dims: Vec<(u32, u32)>,
    /// First level uploaded (levels above the device's texture size limit are skipped).
    first_level: usize,
    /// The texture, once uploaded; `None` while [`FloorGpu::pending`] holds the picture.
    texture: Option<FloorTexture>,
    /// The picture a renderer that took its floor uploads at the first render that samples
    /// the floor (see [`Renderer::new_taking_floor`]); `None` once uploaded. A run whose
    /// sensor models sample the floor on the CPU and that draws no video never uploads it
    /// (the mip chain and the texture writes took 0.2 s of set-up on a software adapter).
    pending: Option<RgbaImage>,
}

impl FloorGpu {
    /// The texture, once [`Renderer::ensure_floor_texture`] uploaded it.
    fn uploaded(&self) -> Result<&FloorTexture, RenderError> {
        self.texture.as_ref().ok_or_else(|| {
            RenderError::InvalidFloor("the floor texture was not uploaded".to_string())
        })
    }
}

/// The floor texture on the GPU and its bindings.
struct FloorTexture {
    texture: wgpu::Texture,
    /// Texture with the trilinear sampler (views looking straight down).
    bind_group: wgpu::BindGroup,
    /// Texture with the anisotropic sampler (oblique overview cameras).
    bind_group_aniso: wgpu::BindGroup,
}

/// Trilinear for views looking straight down (their pixel footprint on the floor is nearly
/// square, 1.64 x 1.58 mm for a Pixy2 at 0.45 m, so anisotropic filtering gains nothing, yet
/// it made the three views four times slower on lavapipe); anisotropic for oblique views.
struct Samplers {
    trilinear: wgpu::Sampler,
    anisotropic: wgpu::Sampler,
}

struct PixyTarget {
    sizes: [[u32; 2]; 3],
    /// Size of the texture (and of the buffer's layout): at least the stacked views; the
    /// views use its top-left part.
    capacity: [u32; 2],
    /// Top row of each camera's viewport in the shared texture.
    offsets: [u32; 3],
    view: wgpu::TextureView,
    /// Depth for the obstacle meshes (used only when there are obstacles).
    depth_view: wgpu::TextureView,
    texture: wgpu::Texture,
    layout: ReadbackLayout,
    buffer: wgpu::Buffer,
}

struct OverviewTarget {
    resolution: [u32; 2],
    /// The multisampled colour target and its view (`None` without MSAA: the pass draws
    /// into `resolve` itself).
    msaa: Option<(wgpu::Texture, wgpu::TextureView)>,
    resolve: wgpu::Texture,
    resolve_view: wgpu::TextureView,
    depth: wgpu::Texture,
    depth_view: wgpu::TextureView,
    layout: ReadbackLayout,
    buffer: wgpu::Buffer,
    /// The floor alone, for an overview camera that does not move (see [`FloorCache`]);
    /// made at the first frame of such a camera.
    floor_cache: Option<FloorCache>,
}

/// The overview's floor drawn alone into textures like the target's (the same samples per
/// pixel and depth), while what that drawing depends on stays as it was ([`FloorCacheKey`]):
/// a frame of a camera that does not move starts from a copy of it and draws only the robot,
/// the obstacles and the footprints. The floor's samples are then the bits the floor draw
/// writes in the frame's own pass, and nothing drawn after them blends with them (every
/// overview pipeline replaces the samples it passes the depth test on), so the frames are the
/// same to the bit; on llvmpipe the floor's fragment shading was the larger part of a 640 x
/// 480 frame.
struct FloorCache {
    color: wgpu::Texture,
    color_view: wgpu::TextureView,
    depth: wgpu::Texture,
    depth_view: wgpu::TextureView,
    /// What the textures hold the floor for; `None` until first drawn.
    key: Option<FloorCacheKey>,
}

/// What the overview's floor drawing depends on: the floor texture's contents, the camera's
/// uniform block (view, image and floor sizes), the colour beyond the floor and the sampler.
#[derive(Clone, PartialEq)]
struct FloorCacheKey {
    floor_generation: u64,
    uniform: Vec<u8>,
    background: [u8; 3],
    anisotropic: bool,
}

struct Pipelines {
    pixy_floor: wgpu::RenderPipeline,
    pixy_overlay: wgpu::RenderPipeline,
    pixy_overlay_add: wgpu::RenderPipeline,
    /// Obstacle meshes in the Pixy2 views (depth-tested among themselves, over the floor).
    pixy_mesh: wgpu::RenderPipeline,
    overview_floor: wgpu::RenderPipeline,
    overview_body: wgpu::RenderPipeline,
    overview_lines: wgpu::RenderPipeline,
}

/// A depth attachment cleared to the far plane and not kept after the pass.
fn cleared_depth(view: &wgpu::TextureView) -> wgpu::RenderPassDepthStencilAttachment<'_> {
    depth_attachment(view, wgpu::LoadOp::Clear(1.0), wgpu::StoreOp::Discard)
}

/// A depth attachment (no stencil) with its load and store operations.
fn depth_attachment(
    view: &wgpu::TextureView,
    load: wgpu::LoadOp<f32>,
    store: wgpu::StoreOp,
) -> wgpu::RenderPassDepthStencilAttachment<'_> {
    wgpu::RenderPassDepthStencilAttachment {
        view,
        depth_ops: Some(wgpu::Operations { load, store }),
        stencil_ops: None,
    }
}

/// A single-level 2D texture of `resolution` px with `samples` samples per pixel.
fn target_texture(
    device: &wgpu::Device,
    label: &str,
    resolution: [u32; 2],
    format: wgpu::TextureFormat,
    samples: u32,
    usage: wgpu::TextureUsages,
) -> wgpu::Texture {
    device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d {
            width: resolution[0],
            height: resolution[1],
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: samples,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage,
        view_formats: &[],
    })
}

/// A growable vertex buffer.
struct DynBuffer {
    label: &'static str,
    buffer: Option<wgpu::Buffer>,
    capacity: u64,
}

impl DynBuffer {
    fn new(label: &'static str) -> Self {
        Self {
            label,
            buffer: None,
            capacity: 0,
        }
    }

    fn upload(&mut self, ctx: &GpuContext, data: &[u8]) -> Option<&wgpu::Buffer> {
        if data.is_empty() {
            return None;
        }
        let need = data.len() as u64;
        if self.buffer.is_none() || self.capacity < need {
            let capacity = need.next_power_of_two().max(1024);
            self.buffer = Some(ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(self.label),
                size: capacity,
                usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }));
            self.capacity = capacity;
        }
        let buffer = self.buffer.as_ref()?;
        ctx.queue.write_buffer(buffer, 0, data);
        Some(buffer)
    }
}

/// The offscreen renderer: owns the GPU context and everything made on it.
pub struct Renderer {
    ctx: GpuContext,
    floor_layout: wgpu::BindGroupLayout,
    samplers: Samplers,
    uniforms: wgpu::Buffer,
    uniform_stride: u64,
    uniform_group: wgpu::BindGroup,
    pipes: Pipelines,
    overview_samples: u32,
    floor: FloorGpu,
    pixy: Option<PixyTarget>,
    overview: Option<OverviewTarget>,
    overlay_buf: DynBuffer,
    mesh_buf: DynBuffer,
    /// Obstacles drawn in the overview (see `obstacles.rs`).
    pub(super) obstacle_mesh: Vec<MeshVertex>,
    background: [u8; 3],
    /// Largest floor texture side to upload, texels (besides the device's own limit).
    floor_limit: u32,
    /// Counts the changes of the floor texture's contents (a new floor, an updated region, an
    /// upload), so that the overview's [`FloorCache`] knows when it is stale.
    floor_generation: u64,
    /// Whether an overview camera that does not move draws its floor once ([`FloorCache`]).
    overview_floor_cache: bool,
    /// Whether the backend can ([`FloorCache`] is never used where not).
    floor_cache_supported: bool,
}

impl std::fmt::Debug for Renderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer")
            .field("adapter", self.ctx.info())
            .field("floor_size", &self.floor.size)
            .field("overview_samples", &self.overview_samples)
            .finish_non_exhaustive()
    }
}

/// Runs `f` inside validation and out-of-memory error scopes; a GPU error wins over `f`'s
/// own result, since it is the cause.
fn scoped<T>(
    device: &wgpu::Device,
    during: &'static str,
    f: impl FnOnce() -> Result<T, RenderError>,
) -> Result<T, RenderError> {
    let oom = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
    let validation = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let result = f();
    let v = pollster::block_on(validation.pop());
    let o = pollster::block_on(oom.pop());
    match v.or(o) {
        Some(source) => Err(RenderError::Gpu { during, source }),
        None => result,
    }
}

/// Maps `buffer`, waits for the GPU, and hands the bytes to `f`.
fn with_mapped<T>(
    ctx: &GpuContext,
    buffer: &wgpu::Buffer,
    size: u64,
    f: impl FnOnce(&[u8]) -> Result<T, RenderError>,
) -> Result<T, RenderError> {
    let slice = buffer.slice(..size);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        // The receiver outlives the poll below; a send error cannot happen.
        let _ = tx.send(r);
    });
    ctx.device
        .poll(wgpu::PollType::wait_indefinitely())
        .map_err(ReadbackError::from)?;
    rx.recv()
        .map_err(ReadbackError::from)?
        .map_err(ReadbackError::from)?;
    let result = {
        let view = slice.get_mapped_range().map_err(ReadbackError::from)?;
        f(&view)
    };
    buffer.unmap();
    result
}

fn to_image(w: u32, h: u32, bytes: Vec<u8>) -> Result<RgbaImage, RenderError> {
    let n = bytes.len();
    RgbaImage::from_raw(w, h, bytes).ok_or_else(|| {
        ReadbackError::ImageSize {
            width: w,
            height: h,
            bytes: n,
        }
        .into()
    })
}

fn readback_buffer(ctx: &GpuContext, label: &str, layout: &ReadbackLayout) -> wgpu::Buffer {
    ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: layout.buffer_size(),
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    })
}

impl Renderer {
    /// Creates the GPU context on the adapter `preference` picks and uploads `floor`.
    pub fn new(preference: AdapterPreference, floor: &FloorSpec) -> Result<Self, RenderError> {
        floor.validate()?;
        Self::on_context(GpuContext::new(preference)?, Cow::Borrowed(floor))
    }

    /// As [`Self::new`], taking the floor, whose upload waits for the first render that
    /// samples it ([`Self::render_pixy`], [`Self::render_pixy_into`],
    /// [`Self::render_overview`]): until then the renderer holds the picture and no texture
    /// (a run whose sensor models sample the floor on the CPU and that draws no video never
    /// pays for the mip chain and the upload). At the upload the picture is dropped as soon
    /// as the first mip level is made from it, before the rest of the chain is uploaded, so
    /// memory does not hold the picture and the whole texture at once (the stock 4 m floor's
    /// picture is 64 MB).
    pub fn new_taking_floor(
        preference: AdapterPreference,
        floor: FloorSpec,
    ) -> Result<Self, RenderError> {
        Self::with_context_taking_floor(GpuContext::new(preference)?, floor)
    }

    /// [`Self::new_taking_floor`] on an existing context.
    pub fn with_context_taking_floor(
        ctx: GpuContext,
        floor: FloorSpec,
    ) -> Result<Self, RenderError> {
        floor.validate()?;
        let device = ctx.device.clone();
        scoped(&device, "creating pipelines", move || {
            Self::build(ctx, Cow::Owned(floor), true)
        })
    }

    /// Builds the renderer on an existing context.
    pub fn with_context(ctx: GpuContext, floor: &FloorSpec) -> Result<Self, RenderError> {
        floor.validate()?;
        Self::on_context(ctx, Cow::Borrowed(floor))
    }

    /// Builds the renderer on `ctx` (the floor already validated), GPU errors scoped.
    fn on_context(ctx: GpuContext, floor: Cow<'_, FloorSpec>) -> Result<Self, RenderError> {
        let device = ctx.device.clone();
        scoped(&device, "creating pipelines", move || {
            Self::build(ctx, floor, false)
        })
    }

    /// The renderer on `ctx`; the floor is uploaded now, or, when `lazy` and the floor is
    /// owned, at the first render that samples it.
    fn build(ctx: GpuContext, floor: Cow<'_, FloorSpec>, lazy: bool) -> Result<Self, RenderError> {
        let device = &ctx.device;
        let uniform_size = std::mem::size_of::<CameraUniform>() as u64;
        let align = u64::from(device.limits().min_uniform_buffer_offset_alignment).max(1);
        let uniform_stride = uniform_size.div_ceil(align) * align;
        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("camera uniforms"),
            size: uniform_stride * SLOTS,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let camera_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("camera"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: true,
                    min_binding_size: wgpu::BufferSize::new(uniform_size),
                },
                count: None,
            }],
        });
        let uniform_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("camera"),
            layout: &camera_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &uniforms,
                    offset: 0,
                    size: wgpu::BufferSize::new(uniform_size),
                }),
            }],
        });
        let floor_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("floor"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let anisotropic = ctx
            .adapter
            .get_downlevel_capabilities()
            .flags
            .contains(wgpu::DownlevelFlags::ANISOTROPIC_FILTERING);
        let sampler = |label: &str, anisotropy_clamp: u16| {
            device.create_sampler(&wgpu::SamplerDescriptor {
                label: Some(label),
                address_mode_u: wgpu::AddressMode::ClampToEdge,
                address_mode_v: wgpu::AddressMode::ClampToEdge,
                address_mode_w: wgpu::AddressMode::ClampToEdge,
                mag_filter: wgpu::FilterMode::Linear,
                min_filter: wgpu::FilterMode::Linear,
                mipmap_filter: wgpu::MipmapFilterMode::Linear,
                lod_min_clamp: 0.0,
                lod_max_clamp: 32.0,
                compare: None,
                anisotropy_clamp,
                border_color: None,
            })
        };
        let samplers = Samplers {
            trilinear: sampler("floor trilinear", 1),
            anisotropic: sampler("floor anisotropic", if anisotropic { 16 } else { 1 }),
        };

        let overview_samples = {
            let c = ctx.adapter.get_texture_format_features(COLOR_FORMAT);
            let d = ctx.adapter.get_texture_format_features(DEPTH_FORMAT);
            let resolve = c
                .flags
                .contains(wgpu::TextureFormatFeatureFlags::MULTISAMPLE_RESOLVE);
            if resolve && c.flags.sample_count_supported(4) && d.flags.sample_count_supported(4) {
                4
            } else {
                1
            }
        };
        let pipes = Self::pipelines(device, &camera_layout, &floor_layout, overview_samples);
        // On wgpu's GL backend the overview's targets with the copy usage (which makes them
        // textures rather than renderbuffers there) gave wrong frames, every pixel: there the
        // floor is drawn in every frame, into the targets as they were.
        let floor_cache_supported = ctx.info().backend != "gl";
        let floor = match floor {
            Cow::Owned(spec) if lazy => Self::pending_floor(&ctx, spec, u32::MAX),
            floor => Self::upload_floor(&ctx, &floor_layout, &samplers, floor, u32::MAX)?,
        };
        Ok(Self {
            ctx,
            floor_layout,
            samplers,
            uniforms,
            uniform_stride,
            uniform_group,
            pipes,
            overview_samples,
            floor,
            pixy: None,
            overview: None,
            overlay_buf: DynBuffer::new("overlays"),
            mesh_buf: DynBuffer::new("overview meshes"),
            obstacle_mesh: Vec::new(),
            background: DEFAULT_BACKGROUND_RGB,
            floor_limit: u32::MAX,
            floor_generation: 0,
            overview_floor_cache: floor_cache_supported,
            floor_cache_supported,
        })
    }

    fn pipelines(
        device: &wgpu::Device,
        camera_layout: &wgpu::BindGroupLayout,
        floor_layout: &wgpu::BindGroupLayout,
        overview_samples: u32,
    ) -> Pipelines {
        let module = |label: &str, src: &'static str| {
            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(Cow::Borrowed(src)),
            })
        };
        let floor_sm = module("floor.wgsl", shaders::FLOOR);
        let overlay_sm = module("overlay.wgsl", shaders::OVERLAY);
        let mesh_sm = module("mesh.wgsl", shaders::MESH);
        let floor_pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("floor"),
            bind_group_layouts: &[Some(camera_layout), Some(floor_layout)],
            immediate_size: 0,
        });
        let camera_pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("camera only"),
            bind_group_layouts: &[Some(camera_layout)],
            immediate_size: 0,
        });
        let overlay_attrs = wgpu::vertex_attr_array![
            0 => Float32x4, 1 => Float32x4, 2 => Float32x4, 3 => Float32x4
        ];
        let mesh_attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x4];
        let overlay_vb = [Some(wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<OverlayInstance>() as u64,
            step_mode: wgpu::VertexStepMode::Instance,
            attributes: &overlay_attrs,
        })];
        let mesh_vb = [Some(wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<MeshVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &mesh_attrs,
        })];
        let alpha_blend = wgpu::BlendState {
            color: wgpu::BlendComponent {
                src_factor: wgpu::BlendFactor::SrcAlpha,
                dst_factor: wgpu::BlendFactor::OneMinusSrcAlpha,
                operation: wgpu::BlendOperation::Add,
            },
            alpha: wgpu::BlendComponent {
                src_factor: wgpu::BlendFactor::One,
                dst_factor: wgpu::BlendFactor::OneMinusSrcAlpha,
                operation: wgpu::BlendOperation::Add,
            },
        };
        let add_blend = wgpu::BlendState {
            color: wgpu::BlendComponent {
                src_factor: wgpu::BlendFactor::SrcAlpha,
                dst_factor: wgpu::BlendFactor::One,
                operation: wgpu::BlendOperation::Add,
            },
            alpha: wgpu::BlendComponent {
                src_factor: wgpu::BlendFactor::Zero,
                dst_factor: wgpu::BlendFactor::One,
                operation: wgpu::BlendOperation::Add,
            },
        };
        let depth = |write: bool, compare: wgpu::CompareFunction| wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(write),
            depth_compare: Some(compare),
            stencil: wgpu::StencilState::default(),
            bias: wgpu::DepthBiasState::default(),
        };
        struct P<'a> {
            label: &'a str,
            layout: &'a wgpu::PipelineLayout,
            module: &'a wgpu::ShaderModule,
            vs: &'a str,
            fs: &'a str,
            buffers: &'a [Option<wgpu::VertexBufferLayout<'a>>],
            topology: wgpu::PrimitiveTopology,
            blend: Option<wgpu::BlendState>,
            depth: Option<wgpu::DepthStencilState>,
            samples: u32,
        }
        let make = |p: P<'_>| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(p.label),
                layout: Some(p.layout),
                vertex: wgpu::VertexState {
                    module: p.module,
                    entry_point: Some(p.vs),
                    compilation_options: wgpu::PipelineCompilationOptions::default(),
                    buffers: p.buffers,
                },
                primitive: wgpu::PrimitiveState {
                    topology: p.topology,
                    cull_mode: None,
                    ..wgpu::PrimitiveState::default()
                },
                depth_stencil: p.depth,
                multisample: wgpu::MultisampleState {
                    count: p.samples,
                    ..wgpu::MultisampleState::default()
                },
                fragment: Some(wgpu::FragmentState {
                    module: p.module,
                    entry_point: Some(p.fs),
                    compilation_options: wgpu::PipelineCompilationOptions::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: COLOR_FORMAT,
                        blend: p.blend,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        Pipelines {
            pixy_floor: make(P {
                label: "pixy floor",
                layout: &floor_pl,
                module: &floor_sm,
                vs: "vs_floor",
                fs: "fs_floor",
                buffers: &[],
                topology: wgpu::PrimitiveTopology::TriangleStrip,
                blend: None,
                depth: None,
                samples: 1,
            }),
            pixy_overlay: make(P {
                label: "pixy overlays",
                layout: &camera_pl,
                module: &overlay_sm,
                vs: "vs_overlay",
                fs: "fs_overlay",
                buffers: &overlay_vb,
                topology: wgpu::PrimitiveTopology::TriangleList,
                blend: Some(alpha_blend),
                depth: None,
                samples: 1,
            }),
            pixy_overlay_add: make(P {
                label: "pixy additive overlays",
                layout: &camera_pl,
                module: &overlay_sm,
                vs: "vs_overlay",
                fs: "fs_overlay",
                buffers: &overlay_vb,
                topology: wgpu::PrimitiveTopology::TriangleList,
                blend: Some(add_blend),
                depth: None,
                samples: 1,
            }),
            pixy_mesh: make(P {
                label: "pixy obstacles",
                layout: &camera_pl,
                module: &mesh_sm,
                vs: "vs_mesh",
                fs: "fs_lit",
                buffers: &mesh_vb,
                topology: wgpu::PrimitiveTopology::TriangleList,
                blend: None,
                depth: Some(depth(true, wgpu::CompareFunction::Less)),
                samples: 1,
            }),
            overview_floor: make(P {
                label: "overview floor",
                layout: &floor_pl,
                module: &floor_sm,
                vs: "vs_floor",
                fs: "fs_floor",
                buffers: &[],
                topology: wgpu::PrimitiveTopology::TriangleStrip,
                blend: None,
                depth: Some(depth(true, wgpu::CompareFunction::LessEqual)),
                samples: overview_samples,
            }),
            overview_body: make(P {
                label: "overview body",
                layout: &camera_pl,
                module: &mesh_sm,
                vs: "vs_mesh",
                fs: "fs_lit",
                buffers: &mesh_vb,
                topology: wgpu::PrimitiveTopology::TriangleList,
                blend: None,
                depth: Some(depth(true, wgpu::CompareFunction::Less)),
                samples: overview_samples,
            }),
            overview_lines: make(P {
                label: "overview footprints",
                layout: &camera_pl,
                module: &mesh_sm,
                vs: "vs_mesh",
                fs: "fs_unlit",
                buffers: &mesh_vb,
                topology: wgpu::PrimitiveTopology::TriangleList,
                blend: None,
                depth: Some(depth(false, wgpu::CompareFunction::Always)),
                samples: overview_samples,
            }),
        }
    }

    /// The levels of a `w` x `h` floor picture and the first one the device (and `limit`)
    /// takes.
    fn floor_levels(ctx: &GpuContext, w: u32, h: u32, limit: u32) -> (Vec<(u32, u32)>, usize) {
        let dims = mip_sizes(w, h);
        let max = ctx
            .device
            .limits()
            .max_texture_dimension_2d
            .min(limit)
            .max(1);
        let first_level = dims
            .iter()
            .position(|&(w, h)| w <= max && h <= max)
            .unwrap_or(dims.len() - 1);
        (dims, first_level)
    }

    /// The floor `spec`, to be uploaded at the first render that samples it.
    fn pending_floor(ctx: &GpuContext, spec: FloorSpec, limit: u32) -> FloorGpu {
        let (w, h) = spec.image.rgba.dimensions();
        let (dims, first_level) = Self::floor_levels(ctx, w, h, limit);
        FloorGpu {
            size: spec.size,
            above: None,
            dims,
            first_level,
            texture: None,
            pending: Some(spec.image.rgba),
        }
    }

    fn upload_floor(
        ctx: &GpuContext,
        layout: &wgpu::BindGroupLayout,
        samplers: &Samplers,
        spec: Cow<'_, FloorSpec>,
        limit: u32,
    ) -> Result<FloorGpu, RenderError> {
        let size = spec.size;
        let picture: Cow<'_, RgbaImage> = match spec {
            Cow::Borrowed(s) => Cow::Borrowed(&s.image.rgba),
            Cow::Owned(s) => Cow::Owned(s.image.rgba),
        };
        let (w, h) = picture.dimensions();
        let (dims, first_level) = Self::floor_levels(ctx, w, h, limit);
        let texture = Self::upload_texture(ctx, layout, samplers, picture, &dims, first_level)?;
        Ok(FloorGpu {
            size,
            above: None,
            dims,
            first_level,
            texture: Some(texture),
            pending: None,
        })
    }

    /// Makes the floor texture of `picture` (levels `dims`, from `first_level` on) and
    /// uploads its mip chain.
    fn upload_texture(
        ctx: &GpuContext,
        layout: &wgpu::BindGroupLayout,
        samplers: &Samplers,
        picture: Cow<'_, RgbaImage>,
        dims: &[(u32, u32)],
        first_level: usize,
    ) -> Result<FloorTexture, RenderError> {
        let n = dims.len();
        let (base_w, base_h) = dims[first_level];
        let texture = ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("floor"),
            size: wgpu::Extent3d {
                width: base_w,
                height: base_h,
                depth_or_array_layers: 1,
            },
            mip_level_count: (dims.len() - first_level) as u32,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: FLOOR_FORMAT,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        // Down the chain one level at a time: each level is uploaded, the next made from it,
        // and then it is dropped (an owned picture too), so no more than two levels (and a
        // borrowed picture) are ever in memory beside the texture.
        let mut level = picture;
        for (k, &size) in dims.iter().enumerate() {
            debug_assert_eq!(level.dimensions(), size);
            // A large floor takes seconds to upload: a run asked to stop ends here.
            crate::stop::check()?;
            if k >= first_level {
                Self::write_floor_rect(
                    ctx,
                    &texture,
                    (k - first_level) as u32,
                    &level,
                    TexelRect {
                        x0: 0,
                        y0: 0,
                        x1: level.width(),
                        y1: level.height(),
                    },
                );
            }
            if k + 1 < n {
                level = Cow::Owned(next_mip(&level));
            }
        }
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        let group = |sampler: &wgpu::Sampler| {
            ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("floor"),
                layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: wgpu::BindingResource::TextureView(&view),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: wgpu::BindingResource::Sampler(sampler),
                    },
                ],
            })
        };
        let bind_group = group(&samplers.trilinear);
        let bind_group_aniso = group(&samplers.anisotropic);
        Ok(FloorTexture {
            texture,
            bind_group,
            bind_group_aniso,
        })
    }

    /// Uploads a floor picture that waits for its first use (see
    /// [`Self::new_taking_floor`]); nothing when the texture is there.
    fn ensure_floor_texture(&mut self) -> Result<(), RenderError> {
        let Some(picture) = self.floor.pending.take() else {
            return Ok(());
        };
        let texture = Self::upload_texture(
            &self.ctx,
            &self.floor_layout,
            &self.samplers,
            Cow::Owned(picture),
            &self.floor.dims,
            self.floor.first_level,
        )?;
        self.floor.texture = Some(texture);
        self.floor_generation += 1;
        Ok(())
    }

    /// Whether the floor texture is on the GPU (a floor the renderer took waits for the
    /// first render that samples it).
    pub fn floor_uploaded(&self) -> bool {
        self.floor.texture.is_some()
    }

    /// Uploads texels `r` of `level` into mip level `mip_level`, in bands of at most 16 MiB
    /// so that no staging buffer grows with the floor's size. Ends early, the level part
    /// written, once the run's stop token is set (the caller then ends the run).
    fn write_floor_rect(
        ctx: &GpuContext,
        texture: &wgpu::Texture,
        mip_level: u32,
        level: &RgbaImage,
        r: TexelRect,
    ) {
        if r.is_empty() {
            return;
        }
        // Small bands: each is copied twice on its way (here and into the staging buffer), and
        // both copies are in memory beside the whole texture.
        const BAND_BYTES: u32 = 1 << 20;
        let row_bytes = r.width() * 4;
        let band_rows = (BAND_BYTES / row_bytes).max(1);
        let pitch = level.width() as usize * 4;
        let raw = level.as_raw();
        let mut y0 = r.y0;
        let mut band = Vec::new();
        while y0 < r.y1 && !crate::stop::requested() {
            let y1 = (y0 + band_rows).min(r.y1);
            band.clear();
            for y in y0..y1 {
                let start = y as usize * pitch + r.x0 as usize * 4;
                band.extend_from_slice(&raw[start..start + row_bytes as usize]);
            }
            ctx.queue.write_texture(
                wgpu::TexelCopyTextureInfo {
                    texture,
                    mip_level,
                    origin: wgpu::Origin3d {
                        x: r.x0,
                        y: y0,
                        z: 0,
                    },
                    aspect: wgpu::TextureAspect::All,
                },
                &band,
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(row_bytes),
                    rows_per_image: Some(y1 - y0),
                },
                wgpu::Extent3d {
                    width: r.width(),
                    height: y1 - y0,
                    depth_or_array_layers: 1,
                },
            );
            // Submit and finish each band: its staging copy is freed then, not all at the end.
            ctx.queue.submit(std::iter::empty());
            let _ = ctx.device.poll(wgpu::PollType::wait_indefinitely());
            y0 = y1;
        }
    }

    /// The adapter in use, for log headers and summaries.
    pub fn adapter_info(&self) -> &AdapterInfo {
        self.ctx.info()
    }

    /// The GPU context.
    pub fn context(&self) -> &GpuContext {
        &self.ctx
    }

    /// Floor extent, m.
    pub fn floor_size(&self) -> [f64; 2] {
        self.floor.size
    }

    /// Texel size of the floor texture actually on the GPU, m (larger than the image's when
    /// the image exceeds the device's texture size limit and coarser mip levels are used).
    pub fn floor_texel_size(&self) -> f64 {
        let used = self.floor.dims[self.floor.first_level].0;
        self.floor.size[0] / f64::from(used)
    }

    /// Caps the floor texture at `max_side` texels per side (to save GPU memory) and
    /// re-uploads `floor` (the renderer keeps no copy of the floor picture); images larger
    /// than that (or than the device allows) use their first mip level that fits, see
    /// [`Self::floor_texel_size`].
    pub fn set_floor_texture_limit(
        &mut self,
        max_side: u32,
        floor: &FloorSpec,
    ) -> Result<(), RenderError> {
        self.floor_limit = max_side.max(1);
        self.set_floor(floor)
    }

    /// The colour shown beyond the floor's edge (8-bit RGB).
    pub fn background(&self) -> [u8; 3] {
        self.background
    }

    /// Whether an overview camera that does not move (`TopDown`, `Fixed`) draws the floor
    /// once and starts each frame from a copy of it, redrawing it only when the floor, the
    /// background or the camera changes; on by default, and never on wgpu's GL backend
    /// (there the targets it needs gave wrong frames). The frames are the same bytes
    /// either way (the floor's samples are the bits its own draw writes, and no later draw
    /// blends with them); off, every frame draws its floor (for tests and comparisons).
    pub fn set_overview_floor_cache(&mut self, on: bool) {
        self.overview_floor_cache = on && self.floor_cache_supported;
        if !on {
            if let Some(t) = self.overview.as_mut() {
                t.floor_cache = None;
            }
        }
    }

    /// Sets the colour shown beyond the floor's edge (8-bit RGB).
    pub fn set_background(&mut self, rgb: [u8; 3]) {
        self.background = rgb;
    }

    /// Replaces the floor (picture, size, mips) and uploads it.
    pub fn set_floor(&mut self, floor: &FloorSpec) -> Result<(), RenderError> {
        floor.validate()?;
        let device = self.ctx.device.clone();
        let gpu = scoped(&device, "uploading the floor", || {
            Self::upload_floor(
                &self.ctx,
                &self.floor_layout,
                &self.samplers,
                Cow::Borrowed(floor),
                self.floor_limit,
            )
        })?;
        self.floor = gpu;
        self.floor_generation += 1;
        Ok(())
    }

    /// Re-uploads the texels of `rect` from `image` (same size as the current floor), e.g.
    /// after a fault was painted into it, recomputing the mip levels that depend on them.
    /// Outside `rect`, `image` must hold what the floor holds now (the texels next to `rect`
    /// enter its coarser levels).
    pub fn update_floor_region(
        &mut self,
        image: &FloorImage,
        rect: TexelRect,
    ) -> Result<(), RenderError> {
        let cur = self.floor.dims[0];
        self.floor_generation += 1;
        if image.rgba.dimensions() != cur {
            return Err(RenderError::InvalidFloor(format!(
                "updated floor image is {:?} texels, the floor is {:?}; use set_floor to resize",
                image.rgba.dimensions(),
                cur
            )));
        }
        if let Some(pending) = self.floor.pending.as_mut() {
            // Not uploaded yet: the waiting picture takes the new texels (outside `rect` it
            // holds those of `image` already), and its chain is made at the upload.
            let r = rect.clamped(cur.0, cur.1);
            let pitch = cur.0 as usize * 4;
            let (a, b) = (r.x0 as usize * 4, r.x1 as usize * 4);
            let src = image.rgba.as_raw();
            let dst: &mut [u8] = pending;
            for y in r.y0 as usize..r.y1 as usize {
                let row = y * pitch;
                dst[row + a..row + b].copy_from_slice(&src[row + a..row + b]);
            }
            return Ok(());
        }
        // Made from `image` on the first update: outside `rect` it is the floor on the GPU,
        // and inside it the update below recomputes the same texels.
        let above = self
            .floor
            .above
            .get_or_insert_with(|| build_mips_above(&image.rgba));
        let rects = update_mips_above(above, &image.rgba, rect);
        let above = &*above;
        let device = self.ctx.device.clone();
        // (The field itself, not `uploaded`: `above` holds the mips borrowed.)
        let texture = match self.floor.texture.as_ref() {
            Some(t) => &t.texture,
            None => {
                return Err(RenderError::InvalidFloor(
                    "the floor texture was not uploaded".to_string(),
                ))
            }
        };
        scoped(&device, "updating the floor", || {
            for (k, r) in rects.iter().enumerate().skip(self.floor.first_level) {
                let level = if k == 0 { &image.rgba } else { &above[k - 1] };
                Self::write_floor_rect(
                    &self.ctx,
                    texture,
                    (k - self.floor.first_level) as u32,
                    level,
                    *r,
                );
            }
            Ok(())
        })
    }

    fn clear_color(&self) -> wgpu::Color {
        let c = self.background.map(|v| f64::from(v) / 255.0);
        wgpu::Color {
            r: c[0],
            g: c[1],
            b: c[2],
            a: 1.0,
        }
    }

    fn write_uniform(&self, slot: u64, u: &CameraUniform) {
        self.ctx.queue.write_buffer(
            &self.uniforms,
            slot * self.uniform_stride,
            bytemuck::bytes_of(u),
        );
    }

    /// Makes the Pixy2 target fit `sizes`. A target that is large enough is kept (only the
    /// layout of the part read back changes): the sensor models' pass-1 views change size
    /// by a few pixels from frame to frame, and a new texture, depth buffer and readback
    /// buffer every frame cost more than the render. A target made to grow gets 1/8 more room
    /// on each side; the first is made to measure (the ideal camera's views never change).
    fn ensure_pixy_target(&mut self, sizes: [[u32; 2]; 3]) -> Result<(), RenderError> {
        let width = sizes.iter().map(|s| s[0]).max().unwrap_or(1);
        let height: u32 = sizes.iter().map(|s| s[1]).sum();
        let offsets = [0, sizes[0][1], sizes[0][1] + sizes[1][1]];
        if let Some(t) = self.pixy.as_mut() {
            if t.sizes == sizes {
                return Ok(());
            }
            if width <= t.capacity[0] && height <= t.capacity[1] {
                t.layout = ReadbackLayout::new(width, height, 4)?;
                t.sizes = sizes;
                t.offsets = offsets;
                return Ok(());
            }
        }
        let max = self.ctx.device.limits().max_texture_dimension_2d;
        if width > max || height > max {
            return Err(RenderError::InvalidInput(format!(
                "three camera images stacked need {width} x {height} px; this adapter allows {max}"
            )));
        }
        let capacity = match &self.pixy {
            Some(t) => [
                (width + width / 8).max(t.capacity[0]).min(max),
                (height + height / 8).max(t.capacity[1]).min(max),
            ],
            None => [width, height],
        };
        let device = &self.ctx.device;
        let texture = target_texture(
            device,
            "pixy views",
            capacity,
            COLOR_FORMAT,
            1,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        );
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        let depth_view = target_texture(
            device,
            "pixy depth",
            capacity,
            DEPTH_FORMAT,
            1,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        )
        .create_view(&wgpu::TextureViewDescriptor::default());
        let full = ReadbackLayout::new(capacity[0], capacity[1], 4)?;
        let buffer = readback_buffer(&self.ctx, "pixy readback", &full);
        self.pixy = Some(PixyTarget {
            sizes,
            capacity,
            offsets,
            view,
            depth_view,
            texture,
            layout: ReadbackLayout::new(width, height, 4)?,
            buffer,
        });
        Ok(())
    }

    /// Renders the three Pixy2 views in one command submission with one readback: the three
    /// images share one texture, stacked top to bottom in three viewports. Overlays of each
    /// camera are blended in the same pass.
    pub fn render_pixy(&mut self, cams: &[PixyCamera; 3]) -> Result<[RgbaImage; 3], RenderError> {
        let mut out: [RgbaImage; 3] = Default::default();
        self.render_pixy_into(cams, &mut out)?;
        Ok(out)
    }

    /// [`Self::render_pixy`] into `out`, reusing its images' memory (a run renders a frame
    /// every 1/60 s: fresh megabyte buffers each time cost page faults).
    pub fn render_pixy_into(
        &mut self,
        cams: &[PixyCamera; 3],
        out: &mut [RgbaImage; 3],
    ) -> Result<(), RenderError> {
        super::camera::validate_cameras(cams)?;
        let sizes = sizes_of(cams);
        let device = self.ctx.device.clone();
        let result = scoped(&device, "rendering the Pixy2 views", || {
            self.ensure_floor_texture()?;
            self.ensure_pixy_target(sizes)?;
            self.draw_pixy(cams, out)
        });
        if matches!(
            result,
            Err(RenderError::Gpu { .. } | RenderError::Readback(_))
        ) {
            // Make the target afresh next time rather than reuse a possibly broken one.
            self.pixy = None;
        }
        result
    }

    /// Camera `c`'s overlays (instances `range` of `buf`), in order, one draw per run of
    /// overlays with the same blending, in the current viewport.
    fn draw_overlays(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        c: &PixyCamera,
        range: &Range<u32>,
        offset: u32,
        buf: Option<&wgpu::Buffer>,
    ) {
        let (false, Some(buf)) = (range.is_empty(), buf) else {
            return;
        };
        pass.set_vertex_buffer(0, buf.slice(..));
        let first = range.start;
        let mut k = 0usize;
        while k < c.overlays.len() {
            let mode = c.overlays[k].blend;
            let run = c.overlays[k..]
                .iter()
                .take_while(|o| o.blend == mode)
                .count();
            pass.set_pipeline(match mode {
                OverlayBlend::Over => &self.pipes.pixy_overlay,
                OverlayBlend::Add => &self.pipes.pixy_overlay_add,
            });
            pass.set_bind_group(0, &self.uniform_group, &[offset]);
            let s = first + k as u32;
            pass.draw(0..6, s..s + run as u32);
            k += run;
        }
    }

    fn draw_pixy(
        &mut self,
        cams: &[PixyCamera; 3],
        out: &mut [RgbaImage; 3],
    ) -> Result<(), RenderError> {
        let floor_size = self.floor.size;
        for (i, c) in cams.iter().enumerate() {
            let u = CameraUniform::new(&c.view_proj(), c.resolution, floor_size);
            self.write_uniform(i as u64, &u);
        }
        let mut instances: Vec<OverlayInstance> = Vec::new();
        let mut ranges: [Range<u32>; 3] = [0..0, 0..0, 0..0];
        for (i, c) in cams.iter().enumerate() {
            let start = instances.len() as u32;
            instances.extend(c.overlays.iter().map(OverlayInstance::new));
            ranges[i] = start..instances.len() as u32;
        }
        let clear = self.clear_color();
        let overlay_buffer = self
            .overlay_buf
            .upload(&self.ctx, bytemuck::cast_slice(&instances))
            .cloned();
        let target = self.pixy.as_ref().ok_or(ReadbackError::NoTarget("Pixy2"))?;
        let floor = self.floor.uploaded()?;
        let mut encoder = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("pixy views"),
            });
        // Without obstacles: one pass, floor then overlays (the frames of earlier versions,
        // byte for byte). With obstacles: the floor, then the obstacle meshes with depth,
        // then the overlays (lens effects lie over everything), in three passes.
        let mesh_buffer = if self.obstacle_mesh.is_empty() {
            None
        } else {
            self.mesh_buf
                .upload(&self.ctx, bytemuck::cast_slice(&self.obstacle_mesh))
                .cloned()
        };
        let mesh_n = self.obstacle_mesh.len() as u32;
        let split = mesh_buffer.is_some();
        let viewport = |pass: &mut wgpu::RenderPass<'_>, i: usize, c: &PixyCamera| {
            let [w, h] = c.resolution;
            let y = target.offsets[i];
            pass.set_viewport(0.0, y as f32, w as f32, h as f32, 0.0, 1.0);
            pass.set_scissor_rect(0, y, w, h);
        };
        let color = |load: wgpu::LoadOp<wgpu::Color>| {
            [Some(wgpu::RenderPassColorAttachment {
                view: &target.view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load,
                    store: wgpu::StoreOp::Store,
                },
            })]
        };
        {
            let attachments = color(wgpu::LoadOp::Clear(clear));
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("pixy views"),
                color_attachments: &attachments,
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            for (i, c) in cams.iter().enumerate() {
                viewport(&mut pass, i, c);
                let offset = (i as u64 * self.uniform_stride) as u32;
                pass.set_pipeline(&self.pipes.pixy_floor);
                pass.set_bind_group(0, &self.uniform_group, &[offset]);
                pass.set_bind_group(1, &floor.bind_group, &[]);
                pass.draw(0..4, 0..1);
                if !split {
                    self.draw_overlays(&mut pass, c, &ranges[i], offset, overlay_buffer.as_ref());
                }
            }
        }
        if let Some(buf) = mesh_buffer.as_ref() {
            {
                let attachments = color(wgpu::LoadOp::Load);
                let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("pixy obstacles"),
                    color_attachments: &attachments,
                    depth_stencil_attachment: Some(cleared_depth(&target.depth_view)),
                    timestamp_writes: None,
                    occlusion_query_set: None,
                    multiview_mask: None,
                });
                pass.set_vertex_buffer(0, buf.slice(..));
                pass.set_pipeline(&self.pipes.pixy_mesh);
                for (i, c) in cams.iter().enumerate() {
                    viewport(&mut pass, i, c);
                    let offset = (i as u64 * self.uniform_stride) as u32;
                    pass.set_bind_group(0, &self.uniform_group, &[offset]);
                    pass.draw(0..mesh_n, 0..1);
                }
            }
            let attachments = color(wgpu::LoadOp::Load);
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("pixy overlays"),
                color_attachments: &attachments,
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            for (i, c) in cams.iter().enumerate() {
                viewport(&mut pass, i, c);
                let offset = (i as u64 * self.uniform_stride) as u32;
                self.draw_overlays(&mut pass, c, &ranges[i], offset, overlay_buffer.as_ref());
            }
        }
        let layout = target.layout;
        copy_to_readback(&mut encoder, &target.texture, &target.buffer, &layout);
        self.ctx.queue.submit(Some(encoder.finish()));
        let offsets = target.offsets;
        with_mapped(&self.ctx, &target.buffer, layout.buffer_size(), |bytes| {
            for (i, img) in out.iter_mut().enumerate() {
                let [w, h] = sizes_of(cams)[i];
                let mut px = std::mem::take(img).into_raw();
                layout.unpad_region_into(bytes, 0..w, offsets[i]..offsets[i] + h, &mut px)?;
                *img = to_image(w, h, px)?;
            }
            Ok(())
        })
    }

    fn ensure_overview_target(&mut self, resolution: [u32; 2]) -> Result<(), RenderError> {
        if self
            .overview
            .as_ref()
            .is_some_and(|t| t.resolution == resolution)
        {
            return Ok(());
        }
        let [w, h] = resolution;
        let max = self.ctx.device.limits().max_texture_dimension_2d;
        if w > max || h > max {
            return Err(RenderError::InvalidInput(format!(
                "overview of {w} x {h} px exceeds this adapter's limit of {max}"
            )));
        }
        let tex = |label: &str, format, samples, usage| {
            target_texture(&self.ctx.device, label, resolution, format, samples, usage)
        };
        let samples = self.overview_samples;
        // COPY_DST: a frame may start from a copy of the floor cache.
        let target = if self.floor_cache_supported {
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_DST
        } else {
            wgpu::TextureUsages::RENDER_ATTACHMENT
        };
        let resolve = tex(
            "overview",
            COLOR_FORMAT,
            1,
            target | wgpu::TextureUsages::COPY_SRC,
        );
        let view = |t: &wgpu::Texture| t.create_view(&wgpu::TextureViewDescriptor::default());
        let msaa = (samples > 1).then(|| {
            let t = tex("overview msaa", COLOR_FORMAT, samples, target);
            let v = view(&t);
            (t, v)
        });
        let depth = tex("overview depth", DEPTH_FORMAT, samples, target);
        let depth_view = view(&depth);
        let resolve_view = view(&resolve);
        let layout = ReadbackLayout::new(w, h, 4)?;
        let buffer = readback_buffer(&self.ctx, "overview readback", &layout);
        self.overview = Some(OverviewTarget {
            resolution,
            msaa,
            resolve,
            resolve_view,
            depth,
            depth_view,
            layout,
            buffer,
            floor_cache: None,
        });
        Ok(())
    }

    /// Renders the overview: floor, line, robot body (chassis, wheels, heading marker) and the
    /// camera footprints as outlines drawn on top.
    pub fn render_overview(
        &mut self,
        cam: &OverviewCamera,
        robot: &RobotDraw,
    ) -> Result<RgbaImage, RenderError> {
        cam.validate()?;
        robot.validate()?;
        let device = self.ctx.device.clone();
        let result = scoped(&device, "rendering the overview", || {
            self.ensure_floor_texture()?;
            self.ensure_overview_target(cam.resolution)?;
            self.draw_overview(cam, robot)
        });
        if matches!(
            result,
            Err(RenderError::Gpu { .. } | RenderError::Readback(_))
        ) {
            self.overview = None;
        }
        result
    }

    fn draw_overview(
        &mut self,
        cam: &OverviewCamera,
        robot: &RobotDraw,
    ) -> Result<RgbaImage, RenderError> {
        let (vp, mpp) = cam.view_proj(self.floor.size, &robot.pose);
        let u = CameraUniform::new(&vp, cam.resolution, self.floor.size);
        self.write_uniform(OVERVIEW_SLOT, &u);
        let mut body = body_mesh(robot);
        body.extend_from_slice(&self.obstacle_mesh);
        let lines = footprint_mesh(robot, cam.outline_px * mpp);
        let mut verts = body.clone();
        verts.extend_from_slice(&lines);
        let body_n = body.len() as u32;
        let total = verts.len() as u32;
        let mesh_buffer = self
            .mesh_buf
            .upload(&self.ctx, bytemuck::cast_slice(&verts))
            .cloned();
        let clear = self.clear_color();
        let anisotropic = !matches!(cam.placement, OverviewPlacement::TopDown { .. });
        // A camera that follows the robot sees another floor every frame: a cache of it would
        // only add a copy.
        let cached =
            self.overview_floor_cache && !matches!(cam.placement, OverviewPlacement::Follow { .. });
        let key = FloorCacheKey {
            floor_generation: self.floor_generation,
            uniform: bytemuck::bytes_of(&u).to_vec(),
            background: self.background,
            anisotropic,
        };
        if let Some(t) = self.overview.as_mut() {
            if cached && t.floor_cache.is_none() {
                t.floor_cache = Some(FloorCache::new(
                    &self.ctx.device,
                    t.resolution,
                    self.overview_samples,
                ));
            }
        }
        let target = self
            .overview
            .as_ref()
            .ok_or(ReadbackError::NoTarget("overview"))?;
        let floor = self.floor.uploaded()?;
        let floor_group = if anisotropic {
            &floor.bind_group_aniso
        } else {
            &floor.bind_group
        };
        let offset = (OVERVIEW_SLOT * self.uniform_stride) as u32;
        let draw_floor = |pass: &mut wgpu::RenderPass<'_>| {
            pass.set_pipeline(&self.pipes.overview_floor);
            pass.set_bind_group(0, &self.uniform_group, &[offset]);
            pass.set_bind_group(1, floor_group, &[]);
            pass.draw(0..4, 0..1);
        };
        let mut encoder = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("overview"),
            });
        let cache = target.floor_cache.as_ref().filter(|_| cached);
        let stale = cache.is_some_and(|c| c.key.as_ref() != Some(&key));
        if let Some(c) = cache {
            if stale {
                let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("overview floor cache"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: &c.color_view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Clear(clear),
                            store: wgpu::StoreOp::Store,
                        },
                    })],
                    depth_stencil_attachment: Some(depth_attachment(
                        &c.depth_view,
                        wgpu::LoadOp::Clear(1.0),
                        wgpu::StoreOp::Store,
                    )),
                    timestamp_writes: None,
                    occlusion_query_set: None,
                    multiview_mask: None,
                });
                draw_floor(&mut pass);
            }
            let color = target.msaa.as_ref().map_or(&target.resolve, |m| &m.0);
            let size = c.color.size();
            encoder.copy_texture_to_texture(c.color.as_image_copy(), color.as_image_copy(), size);
            encoder.copy_texture_to_texture(
                c.depth.as_image_copy(),
                target.depth.as_image_copy(),
                size,
            );
        }
        {
            let (view, resolve_target) = match &target.msaa {
                Some((_, msaa)) => (msaa, Some(&target.resolve_view)),
                None => (&target.resolve_view, None),
            };
            let (load, depth_load) = match cache {
                Some(_) => (wgpu::LoadOp::Load, wgpu::LoadOp::Load),
                None => (wgpu::LoadOp::Clear(clear), wgpu::LoadOp::Clear(1.0)),
            };
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("overview"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view,
                    depth_slice: None,
                    resolve_target,
                    ops: wgpu::Operations {
                        load,
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(depth_attachment(
                    &target.depth_view,
                    depth_load,
                    wgpu::StoreOp::Discard,
                )),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            if cache.is_none() {
                draw_floor(&mut pass);
            }
            if let Some(buf) = mesh_buffer.as_ref() {
                pass.set_vertex_buffer(0, buf.slice(..));
                if body_n > 0 {
                    pass.set_pipeline(&self.pipes.overview_body);
                    pass.set_bind_group(0, &self.uniform_group, &[offset]);
                    pass.draw(0..body_n, 0..1);
                }
                if total > body_n {
                    pass.set_pipeline(&self.pipes.overview_lines);
                    pass.set_bind_group(0, &self.uniform_group, &[offset]);
                    pass.draw(body_n..total, 0..1);
                }
            }
        }
        let layout = target.layout;
        copy_to_readback(&mut encoder, &target.resolve, &target.buffer, &layout);
        self.ctx.queue.submit(Some(encoder.finish()));
        let image = with_mapped(&self.ctx, &target.buffer, layout.buffer_size(), |bytes| {
            to_image(layout.width, layout.height, layout.unpad(bytes)?)
        });
        if stale {
            if let Some(c) = self.overview.as_mut().and_then(|t| t.floor_cache.as_mut()) {
                c.key = Some(key);
            }
        }
        image
    }
}

impl FloorCache {
    /// Textures for the floor of a `resolution` overview with `samples` samples per pixel.
    fn new(device: &wgpu::Device, resolution: [u32; 2], samples: u32) -> Self {
        let usage = wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC;
        let tex =
            |label: &str, format| target_texture(device, label, resolution, format, samples, usage);
        let color = tex("overview floor cache", COLOR_FORMAT);
        let depth = tex("overview floor cache depth", DEPTH_FORMAT);
        Self {
            color_view: color.create_view(&wgpu::TextureViewDescriptor::default()),
            depth_view: depth.create_view(&wgpu::TextureViewDescriptor::default()),
            color,
            depth,
            key: None,
        }
    }
}

fn sizes_of(cams: &[PixyCamera; 3]) -> [[u32; 2]; 3] {
    [cams[0].resolution, cams[1].resolution, cams[2].resolution]
}

// The renderer can move to another thread (e.g. a render worker).
const _: fn() = || {
    fn is_send<T: Send>() {}
    is_send::<Renderer>();
};

/// Records the copy of a whole texture into its readback buffer, with the padded row layout
/// that [`ReadbackLayout`] owns.
fn copy_to_readback(
    encoder: &mut wgpu::CommandEncoder,
    texture: &wgpu::Texture,
    buffer: &wgpu::Buffer,
    layout: &ReadbackLayout,
) {
    encoder.copy_texture_to_buffer(
        texture.as_image_copy(),
        wgpu::TexelCopyBufferInfo {
            buffer,
            layout: layout.buffer_layout(),
        },
        wgpu::Extent3d {
            width: layout.width,
            height: layout.height,
            depth_or_array_layers: 1,
        },
    );
}
