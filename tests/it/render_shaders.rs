//! Every WGSL file under `shaders/` parses and validates with naga (no GPU needed), is
//! embedded in the library, and has the entry points the pipelines use.

use std::collections::BTreeSet;
use std::path::Path;

use pixytrack::render::shaders;

fn validate(name: &str, src: &str) -> naga::Module {
    let module = naga::front::wgsl::parse_str(src)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string_with_path(src, name)));
    // Baseline capabilities only: the shaders must run on GL and software adapters too.
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::default(),
    )
    .validate(&module)
    .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string_with_path(src, name)));
    module
}

#[test]
fn every_shader_file_validates_and_is_embedded() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut on_disk = BTreeSet::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "wgsl") {
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            let src = std::fs::read_to_string(&path).unwrap();
            validate(&name, &src);
            let embedded = shaders::ALL
                .iter()
                .find(|(n, _)| *n == name)
                .unwrap_or_else(|| panic!("{name} is not in render::shaders::ALL"));
            assert_eq!(
                embedded.1, src,
                "{name}: embedded copy differs from the file"
            );
            on_disk.insert(name);
        }
    }
    let embedded: BTreeSet<String> = shaders::ALL.iter().map(|(n, _)| n.to_string()).collect();
    assert_eq!(on_disk, embedded);
    assert!(on_disk.len() >= 3);
}

#[test]
fn entry_points_exist() {
    let want = [
        (shaders::FLOOR, "floor.wgsl", vec!["vs_floor", "fs_floor"]),
        (
            shaders::OVERLAY,
            "overlay.wgsl",
            vec!["vs_overlay", "fs_overlay"],
        ),
        (
            shaders::MESH,
            "mesh.wgsl",
            vec!["vs_mesh", "fs_lit", "fs_unlit"],
        ),
    ];
    for (src, name, points) in want {
        let module = validate(name, src);
        let have: Vec<&str> = module
            .entry_points
            .iter()
            .map(|e| e.name.as_str())
            .collect();
        for p in points {
            assert!(
                have.contains(&p),
                "{name} lacks entry point {p}; has {have:?}"
            );
        }
    }
}

#[test]
fn a_broken_shader_is_rejected() {
    // The validator is really run: a type error must not slip through.
    let bad = "@fragment fn f() -> @location(0) vec4<f32> { return vec3<f32>(1.0); }";
    let module = naga::front::wgsl::parse_str(bad).unwrap();
    let r = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::default(),
    )
    .validate(&module);
    assert!(r.is_err());
}
