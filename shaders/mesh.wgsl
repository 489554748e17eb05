// Robot body (lit) and footprint outlines (unlit) in the overview, positions in {G} (m).

struct Camera {
    view_proj: mat4x4<f32>,
    image_size: vec4<f32>,
    floor_size: vec4<f32>,
};

@group(0) @binding(0) var<uniform> cam: Camera;

struct VsIn {
    @location(0) pos: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec4<f32>,
};

struct VsOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) color: vec4<f32>,
};

@vertex
fn vs_mesh(v: VsIn) -> VsOut {
    var out: VsOut;
    out.pos = cam.view_proj * vec4<f32>(v.pos, 1.0);
    out.normal = v.normal;
    out.color = v.color;
    return out;
}

// Fixed sun from the south-east, high up; ambient keeps faces facing away readable.
@fragment
fn fs_lit(in: VsOut) -> @location(0) vec4<f32> {
    let n = normalize(in.normal);
    let l = normalize(vec3<f32>(0.35, -0.45, 0.82));
    let k = 0.45 + 0.55 * max(dot(n, l), 0.0);
    return vec4<f32>(in.color.rgb * k, 1.0);
}

@fragment
fn fs_unlit(in: VsOut) -> @location(0) vec4<f32> {
    return vec4<f32>(in.color.rgb, 1.0);
}
