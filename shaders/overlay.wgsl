// Screen-space overlays on a Pixy2 view (lens occlusion, glare), one instance per shape.
// Coordinates are pixels of the camera's image: origin top-left, y down.

struct Camera {
    view_proj: mat4x4<f32>,
    // xy: image (viewport) size in pixels.
    image_size: vec4<f32>,
    floor_size: vec4<f32>,
};

@group(0) @binding(0) var<uniform> cam: Camera;

struct Instance {
    // Quad drawn: x0, y0, x1, y1 (px); nothing outside it changes.
    @location(0) bounds: vec4<f32>,
    // Disc: cx, cy, radius, 0. Rect: x0, y0, x1, y1 (px).
    @location(1) geom: vec4<f32>,
    // x: kind (0 disc, 1 rect); y: edge transition width (px, >= 1).
    @location(2) kind_width: vec4<f32>,
    // Linear rgb 0..1 and opacity.
    @location(3) color: vec4<f32>,
};

struct VsOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) px: vec2<f32>,
    @location(1) @interpolate(flat, either) geom: vec4<f32>,
    @location(2) @interpolate(flat, either) kind_width: vec4<f32>,
    @location(3) @interpolate(flat, either) color: vec4<f32>,
};

@vertex
fn vs_overlay(@builtin(vertex_index) vi: u32, inst: Instance) -> VsOut {
    // Two triangles: (0,0) (1,0) (1,1) / (0,0) (1,1) (0,1).
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(0.0, 0.0), vec2<f32>(1.0, 0.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(0.0, 0.0), vec2<f32>(1.0, 1.0), vec2<f32>(0.0, 1.0),
    );
    let c = corners[vi];
    let px = mix(inst.bounds.xy, inst.bounds.zw, c);
    let ndc = vec2<f32>(px.x / cam.image_size.x * 2.0 - 1.0, 1.0 - px.y / cam.image_size.y * 2.0);
    var out: VsOut;
    out.pos = vec4<f32>(ndc, 0.0, 1.0);
    out.px = px;
    out.geom = inst.geom;
    out.kind_width = inst.kind_width;
    out.color = inst.color;
    return out;
}

// Signed distance (px) from p to the shape's edge, negative inside.
fn shape_distance(p: vec2<f32>, kind: f32, g: vec4<f32>) -> f32 {
    if kind < 0.5 {
        return length(p - g.xy) - g.z;
    }
    let centre = (g.xy + g.zw) * 0.5;
    let half = abs(g.zw - g.xy) * 0.5;
    let q = abs(p - centre) - half;
    return length(max(q, vec2<f32>(0.0))) + min(max(q.x, q.y), 0.0);
}

@fragment
fn fs_overlay(in: VsOut) -> @location(0) vec4<f32> {
    let d = shape_distance(in.px, in.kind_width.x, in.geom);
    let w = in.kind_width.y;
    let cover = 1.0 - smoothstep(-0.5 * w, 0.5 * w, d);
    let a = cover * in.color.a;
    if a <= 0.0 {
        discard;
    }
    return vec4<f32>(in.color.rgb, a);
}
