//! A compute kernel: one entry point of one shader, with an explicit bind-group layout so that bind
//! groups can be built once and reused for every step.

use crate::error::Result;
use crate::gpu::context::{Context, Pipeline};
use crate::gpu::shaders::Shader;

/// How an entry point uses a binding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Binding {
    Uniform,
    Read,
    ReadWrite,
}

pub struct Kernel {
    pub name: String,
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
    slots: Vec<(u32, Binding)>,
}

impl Kernel {
    /// A kernel with explicit binding numbers and pipeline-overridable constants; its pipeline
    /// is built once per context ([`Context::pipeline`]).
    pub fn with_slots(
        ctx: &Context,
        shader: Shader,
        entry: &str,
        slots: &[(u32, Binding)],
        constants: &[(&str, f64)],
    ) -> Result<Kernel> {
        let name = format!("{}::{entry}", shader.file_name());
        let key = format!("{entry} {slots:?} {constants:?}");
        let (pipeline, layout) = ctx.pipeline(shader, key, || {
            ctx.scoped(&format!("building kernel {name}"), || {
                build_pipeline(ctx, shader, &name, entry, slots, constants)
            })
        })?;
        Ok(Kernel { name, pipeline, layout, slots: slots.to_vec() })
    }

    /// A bind group over binding resources, one per binding in kernel order (a bindings
    /// struct's `resources()`, `gpu::kernels`). Panics on a count mismatch: that is a programming
    /// error, not a data error.
    pub fn bind_resources(
        &self,
        ctx: &Context,
        resources: &[wgpu::BindingResource<'_>],
    ) -> wgpu::BindGroup {
        assert_eq!(
            resources.len(),
            self.slots.len(),
            "kernel {} takes {} bindings",
            self.name,
            self.slots.len()
        );
        let entries: Vec<wgpu::BindGroupEntry> = self
            .slots
            .iter()
            .zip(resources)
            .map(|(&(binding, _), r)| wgpu::BindGroupEntry { binding, resource: r.clone() })
            .collect();
        ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(&self.name),
            layout: &self.layout,
            entries: &entries,
        })
    }

    /// Records one dispatch of this kernel into a compute pass.
    pub fn dispatch(
        &self,
        pass: &mut wgpu::ComputePass<'_>,
        bind_group: &wgpu::BindGroup,
        groups: [u32; 3],
    ) {
        if groups.contains(&0) {
            return;
        }
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, bind_group, &[]);
        pass.dispatch_workgroups(groups[0], groups[1], groups[2]);
    }
}

/// The pipeline of `entry` in `shader` with an explicit bind-group layout of `slots`.
fn build_pipeline(
    ctx: &Context,
    shader: Shader,
    name: &str,
    entry: &str,
    slots: &[(u32, Binding)],
    constants: &[(&str, f64)],
) -> Pipeline {
    let module = ctx.module(shader);
    let entries: Vec<wgpu::BindGroupLayoutEntry> = slots
        .iter()
        .map(|&(binding, kind)| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: binding_type(kind),
            count: None,
        })
        .collect();
    let layout = ctx.device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(name),
        entries: &entries,
    });
    let pipeline_layout = ctx.device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(name),
        bind_group_layouts: &[Some(&layout)],
        immediate_size: 0,
    });
    let pipeline = ctx.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(name),
        layout: Some(&pipeline_layout),
        module: &module,
        entry_point: Some(entry),
        compilation_options: wgpu::PipelineCompilationOptions { constants, ..Default::default() },
        cache: None,
    });
    (pipeline, layout)
}

fn binding_type(kind: Binding) -> wgpu::BindingType {
    let buffer =
        |ty| wgpu::BindingType::Buffer { ty, has_dynamic_offset: false, min_binding_size: None };
    match kind {
        Binding::Uniform => buffer(wgpu::BufferBindingType::Uniform),
        Binding::Read => buffer(wgpu::BufferBindingType::Storage { read_only: true }),
        Binding::ReadWrite => buffer(wgpu::BufferBindingType::Storage { read_only: false }),
    }
}

/// Workgroups for `n` elements of a 1D kernel of `wg` invocations laid over a 2D grid (kernels
/// compute `i = gid.x + gid.y * num_workgroups.x * wg`), keeping each dimension under the limit.
pub fn groups_1d(n: usize, wg: u32) -> [u32; 3] {
    let groups = n.div_ceil(wg as usize) as u32;
    const MAX: u32 = 65535;
    if groups <= MAX {
        [groups, 1, 1]
    } else {
        [MAX, groups.div_ceil(MAX), 1]
    }
}
