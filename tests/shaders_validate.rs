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
    let mut known: Vec<String> = Shader::ALL.iter().map(|s| s.file_name().to_string()).collect();
    known.sort();
    assert_eq!(files, known, "shaders/ and Shader::ALL disagree");
}

#[test]
fn registry_sources_match_files_on_disk() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    for &shader in Shader::ALL {
        let on_disk = std::fs::read_to_string(dir.join(shader.file_name())).unwrap();
        assert_eq!(
            on_disk,
            shader.own_source(),
            "{} differs from the compiled-in copy",
            shader.file_name()
        );
        let mut module: String = shader.includes().iter().map(|s| s.own_source()).collect();
        module.push_str(shader.own_source());
        assert_eq!(
            module,
            shader.source(),
            "{}: the module is its includes, then itself",
            shader.file_name()
        );
    }
}

/// The size of WGSL struct `name` in `shader`.
fn wgsl_struct_size(shader: Shader, name: &str) -> usize {
    let module = validate(shader).unwrap_or_else(|e| panic!("{e}"));
    let (_, ty) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("{} has no struct {name}", shader.file_name()));
    match &ty.inner {
        naga::TypeInner::Struct { span, .. } => *span as usize,
        other => panic!("{name} in {} is {other:?}", shader.file_name()),
    }
}

#[test]
fn each_uniform_is_the_wgsl_struct_of_its_name() {
    use mvlift::gpu::kernels::{adam, batchnorm, linear, loss, residual};
    use std::mem::size_of;
    let uniforms = [
        (Shader::Linear, "LinearDims", size_of::<linear::LinearDims>()),
        (Shader::BatchNorm, "BatchnormDims", size_of::<batchnorm::BatchnormDims>()),
        (Shader::BatchNorm, "DropoutUniform", size_of::<batchnorm::DropoutUniform>()),
        (Shader::BatchNorm, "StepUniform", size_of::<batchnorm::StepUniform>()),
        (Shader::Residual, "ResidualParams", size_of::<residual::ResidualParams>()),
        (Shader::Adam, "AdamUniform", size_of::<adam::AdamUniform>()),
        (Shader::Loss, "LossParams", size_of::<loss::LossParams>()),
    ];
    for (shader, name, rust) in uniforms {
        assert_eq!(
            wgsl_struct_size(shader, name),
            rust,
            "{}: struct {name} and its Rust twin differ in size",
            shader.file_name()
        );
    }
}

/// Every kernel's entry point, bindings and override constants, as the registry of
/// `gpu::kernels` declares them, exist in its shader with the same binding numbers and uses, and
/// every entry point of every shader is in the registry.
#[test]
fn each_kernel_binds_what_its_shader_declares() {
    use mvlift::gpu::kernel::Binding;
    use mvlift::gpu::kernels::{KernelId, KernelSpec};
    for &shader in Shader::ALL {
        let module = validate(shader).unwrap_or_else(|e| panic!("{e}"));
        for e in &module.entry_points {
            let registered = |spec: &KernelSpec| {
                (spec.shader == shader || shader.includes().contains(&spec.shader))
                    && spec.entry == e.name
            };
            let known = KernelId::ALL
                .iter()
                .flat_map(|k| std::iter::once(k.spec()).chain(k.subgroup_spec()))
                .any(registered);
            assert!(
                known,
                "{}: entry point {} is not in the kernel registry",
                shader.file_name(),
                e.name
            );
        }
    }
    for (i, &k) in KernelId::ALL.iter().enumerate() {
        assert_eq!(k as usize, i, "KernelId::ALL is in declaration order");
    }
    // Every kernel, and the subgroup entry point of every product.
    let specs =
        KernelId::ALL.iter().flat_map(|k| std::iter::once(k.spec()).chain(k.subgroup_spec()));
    for spec in specs {
        let module = validate(spec.shader).unwrap_or_else(|e| panic!("{e}"));
        let file = spec.shader.file_name();
        let info = naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{file}: {e}"));
        let index = module
            .entry_points
            .iter()
            .position(|e| e.name == spec.entry)
            .unwrap_or_else(|| panic!("{file} has no entry point {}", spec.entry));
        // The globals this entry point uses, by binding number (entry points of one shader may
        // give one number to different variables).
        let uses = info.get_entry_point(index);
        let used: Vec<(u32, naga::AddressSpace)> = module
            .global_variables
            .iter()
            .filter(|&(h, _)| !uses[h].is_empty())
            .filter_map(|(_, v)| v.binding.as_ref().map(|b| (b.binding, v.space)))
            .collect();
        for &(slot, _) in &used {
            assert!(
                spec.slots.iter().any(|&(s, _)| s == slot),
                "{file}: {} uses binding {slot}, which its bindings struct lacks",
                spec.entry
            );
        }
        for &(slot, kind) in spec.slots {
            let &(_, space) = used.iter().find(|&&(b, _)| b == slot).unwrap_or_else(|| {
                panic!(
                    "{file}: {} binds slot {slot}, which the entry point does not use",
                    spec.entry
                )
            });
            let ok = match (kind, space) {
                (Binding::Uniform, naga::AddressSpace::Uniform) => true,
                (Binding::Read, naga::AddressSpace::Storage { access }) => {
                    !access.contains(naga::StorageAccess::STORE)
                }
                (Binding::ReadWrite, naga::AddressSpace::Storage { access }) => {
                    access.contains(naga::StorageAccess::STORE)
                }
                _ => false,
            };
            assert!(
                ok,
                "{file}: {} binds slot {slot} as {kind:?}, the shader declares {space:?}",
                spec.entry
            );
        }
        for &(name, _) in spec.overrides {
            assert!(
                module.overrides.iter().any(|(_, o)| o.name.as_deref() == Some(name)),
                "{file} has no override {name} ({})",
                spec.entry
            );
        }
    }
}

/// No kernel binds more storage buffers per stage than a context asks of its adapter, which is
/// no more than wgpu's default limits (WebGPU's guaranteed 8): every adapter runs the same kernels.
#[test]
fn every_kernel_fits_the_portable_storage_buffer_limit() {
    use mvlift::gpu::context::NEEDED_STORAGE_BUFFERS;
    use mvlift::gpu::kernels::KernelId;
    assert!(NEEDED_STORAGE_BUFFERS <= wgpu::Limits::default().max_storage_buffers_per_shader_stage);
    for &k in KernelId::ALL {
        assert!(
            k.storage_buffers() <= NEEDED_STORAGE_BUFFERS,
            "{k:?} binds {} storage buffers, more than {NEEDED_STORAGE_BUFFERS}",
            k.storage_buffers()
        );
    }
}
