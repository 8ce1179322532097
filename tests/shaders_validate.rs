//! Every WGSL file is parsed and validated by naga, without a GPU, and every file in `shaders/` is
//! in the registry.

use mvlift::gpu::shaders::{validate, Shader};

#[test]
fn every_shader_parses_and_validates() {
    for &shader in Shader::ALL {
        if let Err(e) = validate(shader) {
            panic!("{e}");
        }
    }
}

#[test]
fn registry_covers_every_file_in_shaders_dir() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".wgsl"))
        .collect();
    files.sort();
    let mut known: Vec<String> = Shader::ALL.iter().flat_map(|s| s.files()).map(|f| f.to_string()).collect();
    known.sort();
    known.dedup();
    assert_eq!(files, known, "shaders/ and Shader::ALL disagree");
}

#[test]
fn registry_sources_match_files_on_disk() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    for &shader in Shader::ALL {
        let on_disk: String = shader.files().iter().map(|f| std::fs::read_to_string(dir.join(f)).unwrap()).collect();
        assert_eq!(on_disk, shader.source(), "{} differs from the compiled-in copy", shader.file_name());
    }
}
