// Floor: a textured quad covering [0, size.x] x [0, size.y] of {G} at z = 0.
// The texture is a map seen from above, north up: uv (0, 0) is the north-west corner.

struct Camera {
    // World (m) -> clip.
    view_proj: mat4x4<f32>,
    // xy: image (viewport) size in pixels.
    image_size: vec4<f32>,
    // xy: floor size in metres.
    floor_size: vec4<f32>,
};

@group(0) @binding(0) var<uniform> cam: Camera;
@group(1) @binding(0) var floor_tex: texture_2d<f32>;
@group(1) @binding(1) var floor_smp: sampler;

struct VsOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

// Four vertices as a triangle strip: (0,0) (1,0) (0,1) (1,1) in floor units.
@vertex
fn vs_floor(@builtin(vertex_index) vi: u32) -> VsOut {
    let corner = vec2<f32>(f32(vi & 1u), f32((vi >> 1u) & 1u));
    let world = corner * cam.floor_size.xy;
    var out: VsOut;
    out.pos = cam.view_proj * vec4<f32>(world, 0.0, 1.0);
    out.uv = vec2<f32>(corner.x, 1.0 - corner.y);
    return out;
}

@fragment
fn fs_floor(in: VsOut) -> @location(0) vec4<f32> {
    let c = textureSample(floor_tex, floor_smp, in.uv);
    return vec4<f32>(c.rgb, 1.0);
}
