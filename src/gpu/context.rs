//! The headless wgpu runtime: instance, adapter choice, device, and error capture.
//!
//! Adapter choice: the adapter whose name contains `MVLIFT_ADAPTER` (or `--adapter NAME`) when one
//! is given, otherwise the most capable one (discrete GPU > integrated > virtual > CPU). The chosen
//! adapter is printed once. Validation and out-of-memory errors are captured with error scopes
//! (and, as a fallback, the uncaptured-error hook) and returned as [`Error::Gpu`].

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use crate::error::{Error, Result};
use crate::gpu::shaders::Shader;

/// The limits mvlift asks of an adapter; a missing one is reported by name. Every kernel binds at
/// most `NEEDED_STORAGE_BUFFERS`, the 8 of wgpu's default limits (WebGPU's guaranteed minimum), so
/// that every adapter runs the same kernels (`tests/shaders_validate.rs` holds the registry to it).
pub const NEEDED_STORAGE_BUFFERS: u32 = 8;
pub const NEEDED_INVOCATIONS: u32 = 256;

pub struct Context {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub adapter: wgpu::Adapter,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
    /// Errors that escaped every error scope (the device's uncaptured-error hook).
    uncaptured: Arc<Mutex<Vec<String>>>,
    /// Shader modules compiled so far, one per shader file.
    modules: Mutex<HashMap<Shader, wgpu::ShaderModule>>,
    /// Pipelines built so far, each with its bind-group layout ([`Context::pipeline`]).
    pipelines: Mutex<HashMap<PipelineKey, Pipeline>>,
}

/// A compute pipeline and the bind-group layout it was built with.
pub type Pipeline = (wgpu::ComputePipeline, wgpu::BindGroupLayout);

/// What tells two pipelines apart: the shader, and a key naming the entry point, its layout and
/// its override constants (`gpu::kernel::Kernel`'s).
type PipelineKey = (Shader, String);

/// Checks that an adapter offers what mvlift's kernels need; the error names the limit.
pub fn check_limits(adapter: &str, have: &wgpu::Limits) -> Result<()> {
    let need = [
        (
            "max_storage_buffers_per_shader_stage",
            have.max_storage_buffers_per_shader_stage,
            NEEDED_STORAGE_BUFFERS,
        ),
        (
            "max_compute_invocations_per_workgroup",
            have.max_compute_invocations_per_workgroup,
            NEEDED_INVOCATIONS,
        ),
        ("max_compute_workgroup_size_x", have.max_compute_workgroup_size_x, NEEDED_INVOCATIONS),
    ];
    for (limit, have_v, need_v) in need {
        if have_v < need_v {
            return Err(Error::Limit {
                adapter: adapter.into(),
                limit: limit.into(),
                have: have_v as u64,
                need: need_v as u64,
            });
        }
    }
    Ok(())
}

/// Ranks adapter types: higher is preferred.
fn rank(ty: wgpu::DeviceType) -> u32 {
    match ty {
        wgpu::DeviceType::DiscreteGpu => 4,
        wgpu::DeviceType::IntegratedGpu => 3,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 1,
        wgpu::DeviceType::Cpu => 0,
    }
}

impl Context {
    /// Creates a context on the adapter whose name contains `filter` (case-insensitive), or the
    /// `MVLIFT_ADAPTER` environment variable when `filter` is `None`, or the most capable adapter.
    pub fn new(filter: Option<&str>) -> Result<Context> {
        let env_filter = std::env::var("MVLIFT_ADAPTER").ok().filter(|s| !s.is_empty());
        let filter = filter.map(str::to_string).or(env_filter);
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
        if adapters.is_empty() {
            return Err(Error::NoAdapter(
                "wgpu found no adapter (install a Vulkan driver; for a CPU-only machine Mesa's lavapipe: \
                 apt-get install mesa-vulkan-drivers)"
                    .into(),
            ));
        }
        let names: Vec<String> = adapters.iter().map(|a| a.get_info().name).collect();
        let adapter = match &filter {
            Some(f) => {
                let f_low = f.to_lowercase();
                adapters
                    .into_iter()
                    .find(|a| a.get_info().name.to_lowercase().contains(&f_low))
                    .ok_or_else(|| {
                        Error::NoAdapter(format!(
                            "no adapter name contains `{f}`; available: {}",
                            names.join(", ")
                        ))
                    })?
            }
            None => adapters
                .into_iter()
                .max_by_key(|a| rank(a.get_info().device_type))
                .expect("adapters is not empty"),
        };
        Self::from_adapter(adapter)
    }

    fn from_adapter(adapter: wgpu::Adapter) -> Result<Context> {
        let info = adapter.get_info();
        let have = adapter.limits();
        check_limits(&info.name, &have)?;
        // Ask for the adapter's own buffer sizes so the paper-sized model fits, and its own
        // workgroup sizes and memory so that the linear tiles it can run are candidates there
        // (`gpu::kernels::linear_tile`: each checked against these, the smallest fit WebGPU's
        // defaults); everything else, the storage buffers per stage included, at the portable
        // defaults, which every kernel fits: the same kernels run on every adapter.
        let limits = wgpu::Limits {
            max_storage_buffer_binding_size: have.max_storage_buffer_binding_size,
            max_buffer_size: have.max_buffer_size,
            max_compute_workgroups_per_dimension: have.max_compute_workgroups_per_dimension,
            max_compute_workgroup_storage_size: have.max_compute_workgroup_storage_size,
            max_compute_invocations_per_workgroup: have.max_compute_invocations_per_workgroup,
            max_compute_workgroup_size_x: have.max_compute_workgroup_size_x,
            max_compute_workgroup_size_y: have.max_compute_workgroup_size_y,
            ..wgpu::Limits::default()
        };
        // Timestamps for the benchmark; subgroup operations for the `/subgroup` linear tiles
        // (candidates only where the adapter has them, `gpu::kernels::linear_tile`).
        let wanted = wgpu::Features::TIMESTAMP_QUERY
            | wgpu::Features::TIMESTAMP_QUERY_INSIDE_ENCODERS
            | wgpu::Features::SUBGROUP;
        let features = adapter.features() & wanted;
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("mvlift"),
            required_features: features,
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| {
            Error::NoAdapter(format!("adapter `{}`: device request failed: {e}", info.name))
        })?;
        let uncaptured = Arc::new(Mutex::new(Vec::new()));
        let sink = uncaptured.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            sink.lock().unwrap_or_else(|p| p.into_inner()).push(e.to_string());
        }));
        Ok(Context {
            device,
            queue,
            adapter,
            info,
            limits,
            uncaptured,
            modules: Mutex::new(HashMap::new()),
            pipelines: Mutex::new(HashMap::new()),
        })
    }

    /// The compiled module of `shader`, compiled on first use.
    pub fn module(&self, shader: Shader) -> wgpu::ShaderModule {
        let mut modules = self.modules.lock().unwrap_or_else(|p| p.into_inner());
        modules
            .entry(shader)
            .or_insert_with(|| {
                self.device.create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some(shader.file_name()),
                    source: wgpu::ShaderSource::Wgsl(shader.source().into()),
                })
            })
            .clone()
    }

    /// The pipeline of `shader` cached under `key`, built by `build` on first use: a kernel of
    /// the registry (`gpu::kernels::KernelId`, a product also per `ProductVariant`) is built
    /// once per context, however many networks and losses use it.
    pub fn pipeline(
        &self,
        shader: Shader,
        key: String,
        build: impl FnOnce() -> Result<Pipeline>,
    ) -> Result<Pipeline> {
        let mut pipelines = self.pipelines.lock().unwrap_or_else(|p| p.into_inner());
        let key = (shader, key);
        if let Some(p) = pipelines.get(&key) {
            return Ok(p.clone());
        }
        let built = build()?;
        pipelines.insert(key, built.clone());
        Ok(built)
    }

    /// Compiles `source` as `shader` for every kernel this context builds from now on (kernels
    /// built before keep the compiled-in source; the pipelines cached from it are dropped). The
    /// planted-bug script (`scripts/plant-shader-bugs.py`) runs the built tests on a changed
    /// shader this way, through `tests/common`, instead of rebuilding them for every change. A
    /// test hook: only with the `test-hooks` feature.
    #[cfg(feature = "test-hooks")]
    pub fn replace_shader_source(&self, shader: Shader, source: &str) -> Result<()> {
        let module =
            self.scoped(&format!("compiling a replacement {}", shader.file_name()), || {
                self.device.create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some(shader.file_name()),
                    source: wgpu::ShaderSource::Wgsl(source.into()),
                })
            })?;
        self.modules.lock().unwrap_or_else(|p| p.into_inner()).insert(shader, module);
        self.pipelines.lock().unwrap_or_else(|p| p.into_inner()).retain(|(s, _), _| *s != shader);
        Ok(())
    }

    /// The fewest invocations a subgroup of this device has, when the device has subgroup
    /// operations (`None` otherwise).
    pub fn subgroup_min_size(&self) -> Option<u32> {
        self.device
            .features()
            .contains(wgpu::Features::SUBGROUP)
            .then_some(self.info.subgroup_min_size)
    }

    /// Whether the adapter renders in software on the CPU (lavapipe / llvmpipe, WARP, SwiftShader):
    /// there the CPU backend does the same work faster on the same cores.
    pub fn is_software(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    /// One line naming the adapter: name, backend, type, driver.
    pub fn describe(&self) -> String {
        let i = &self.info;
        format!(
            "{} ({:?}, {:?}, driver {} {})",
            i.name, i.backend, i.device_type, i.driver, i.driver_info
        )
    }

    /// Runs `f` inside validation and out-of-memory error scopes and returns the first error
    /// captured, naming `during`.
    pub fn scoped<T>(&self, during: &str, f: impl FnOnce() -> T) -> Result<T> {
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let out = f();
        let v = pollster::block_on(validation.pop());
        let o = pollster::block_on(oom.pop());
        if let Some(e) = v.or(o) {
            return Err(Error::Gpu { during: during.into(), msg: e.to_string() });
        }
        self.check(during)?;
        Ok(out)
    }

    /// Returns any error that escaped the error scopes since the last check.
    pub fn check(&self, during: &str) -> Result<()> {
        let mut errs = self.uncaptured.lock().unwrap_or_else(|p| p.into_inner());
        if errs.is_empty() {
            return Ok(());
        }
        let msg = errs.join("; ");
        errs.clear();
        Err(Error::Gpu { during: during.into(), msg })
    }

    /// Blocks until every submitted command has finished.
    pub fn wait(&self, during: &str) -> Result<()> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::Gpu { during: during.into(), msg: e.to_string() })?;
        Ok(())
    }
}
