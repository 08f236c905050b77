//! [`GpuEngine`]: the adapter, the device with its error and loss handlers, the shader's
//! pipelines and bind group layout, the buffers, all made once in [`GpuEngine::with_options`].

use super::buffers::{bind, data_len, make_buffer, Buf, Uploaded, USAGE_IN};
use super::shader::{GpuAdapter, GpuOptions, GpuShader};
use crate::control::{GpuError, MpcError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The GPU rollout engine; see the [module docs](super).
pub struct GpuEngine {
    pub(super) device: wgpu::Device,
    pub(super) queue: wgpu::Queue,
    pub(super) info: wgpu::AdapterInfo,
    pub(super) layout: wgpu::BindGroupLayout,
    pub(super) model_pipeline: wgpu::ComputePipeline,
    pub(super) affine_pipeline: wgpu::ComputePipeline,
    pub(super) uniform: wgpu::Buffer,
    pub(super) population: Buf,
    pub(super) phi: Buf,
    pub(super) data: Buf,
    pub(super) costs: Buf,
    pub(super) staging: Buf,
    pub(super) state: Buf,
    pub(super) phases: Buf,
    pub(super) program: Buf,
    pub(super) registers: Buf,
    pub(super) phase_align: u64,
    pub(super) phase_key: Option<(usize, usize, usize)>,
    pub(super) bind_group: wgpu::BindGroup,
    pub(super) shader: GpuShader,
    pub(super) max_binding: u64,
    pub(super) max_groups: u32,
    pub(super) timeout: Duration,
    pub(super) setup: Duration,
    /// First uncaptured wgpu error or device loss; once set, the engine refuses work.
    pub(super) failure: Arc<Mutex<Option<String>>>,
    pub(super) uploaded: Uploaded,
    pub(super) pop32: Vec<f32>,
    pub(super) data32: Vec<f32>,
    pub(super) phi32: Vec<f32>,
    pub(super) out32: Vec<f32>,
}

/// The adapter for `options`: no DEBUG flag (wgpu sets it in debug builds; with it, naga writes
/// SPIR-V line information, which costs time quadratic in the source length — minutes for the
/// orange arm's 10 MB shader), no validation layer; software adapters refused when
/// `options.hardware_only`.
fn request_adapter(options: &GpuOptions) -> Result<wgpu::Adapter, GpuError> {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.flags = wgpu::InstanceFlags::empty();
    let instance = wgpu::Instance::new(desc);
    let power_preference =
        if options.high_performance { wgpu::PowerPreference::HighPerformance } else { wgpu::PowerPreference::LowPower };
    let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
        power_preference,
        force_fallback_adapter: false,
        compatible_surface: None,
        ..Default::default()
    }))
    .map_err(|e| GpuError::NoAdapter(e.to_string()))?;
    let info = adapter.get_info();
    if options.hardware_only && info.device_type == wgpu::DeviceType::Cpu {
        return Err(GpuError::NoAdapter(format!("only a software adapter ({}) is available", info.name)));
    }
    Ok(adapter)
}

impl GpuEngine {
    /// The adapter an engine with `options` would use, without compiling anything
    /// ([`GpuError::NoAdapter`] when there is none, or only a software one and
    /// `options.hardware_only`).
    pub fn probe(options: &GpuOptions) -> Result<GpuAdapter, GpuError> {
        let info = request_adapter(options)?.get_info();
        Ok(GpuAdapter { software: info.device_type == wgpu::DeviceType::Cpu, name: info.name })
    }

    /// An engine on the first adapter wgpu offers (default [`GpuOptions`]).
    pub fn new(shader: GpuShader) -> Result<GpuEngine, GpuError> {
        GpuEngine::with_options(shader, &GpuOptions::default())
    }

    /// An engine with explicit settings.
    pub fn with_options(shader: GpuShader, options: &GpuOptions) -> Result<GpuEngine, GpuError> {
        let start = Instant::now();
        if shader.nx == 0 {
            return Err(GpuError::Invalid("a model needs at least one state".into()));
        }
        if !(1..=1024).contains(&shader.workgroup_size) {
            return Err(GpuError::Invalid(format!("workgroup size {} is not in 1..=1024", shader.workgroup_size)));
        }
        if shader.program.is_empty() != (shader.registers == 0) {
            return Err(GpuError::Invalid("an interpreter program needs registers, and registers a program".into()));
        }
        for e in [&shader.model_entry, &shader.affine_entry] {
            if !shader.source.contains(&format!("fn {e}(")) {
                return Err(GpuError::Invalid(format!("the source has no entry point `{e}`")));
            }
        }
        let adapter = request_adapter(options)?;
        let info = adapter.get_info();
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("ocp rollouts"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| GpuError::Device(e.to_string()))?;
        let failure: Arc<Mutex<Option<String>>> = Arc::new(Mutex::new(None));
        {
            let f = failure.clone();
            device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
                if let Ok(mut g) = f.lock() {
                    g.get_or_insert_with(|| e.to_string());
                }
            }));
            let f = failure.clone();
            device.set_device_lost_callback(move |reason, msg| {
                if let Ok(mut g) = f.lock() {
                    g.get_or_insert_with(|| format!("device lost ({reason:?}): {msg}"));
                }
            });
        }

        let scope_v = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let scope_i = device.push_error_scope(wgpu::ErrorFilter::Internal);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("ocp rollout shader"),
            source: wgpu::ShaderSource::Wgsl(shader.source.as_str().into()),
        });
        let storage = |binding: u32, read_only: bool| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("ocp rollout bindings"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                storage(1, true),
                storage(2, true),
                storage(3, true),
                storage(4, false),
                storage(5, false),
                wgpu::BindGroupLayoutEntry {
                    binding: 6,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: true,
                        min_binding_size: wgpu::BufferSize::new(16),
                    },
                    count: None,
                },
                storage(7, true),
                storage(8, false),
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("ocp rollout layout"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = |entry: &str| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: Some(&pipeline_layout),
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let model_pipeline = pipeline(&shader.model_entry);
        let affine_pipeline = pipeline(&shader.affine_entry);
        let internal = pollster::block_on(scope_i.pop());
        let validation = pollster::block_on(scope_v.pop());
        if let Some(e) = validation.or(internal) {
            return Err(GpuError::Shader(e.to_string()));
        }

        let uniform = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("ocp rollout config"),
            size: 48,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let nd = data_len(shader.nx, shader.nu, shader.np, shader.nr);
        let population = make_buffer(&device, "ocp population", 4096, USAGE_IN);
        let phi = make_buffer(&device, "ocp phi", 1024, USAGE_IN);
        let data = make_buffer(&device, "ocp data", 4 * nd as u64, USAGE_IN);
        let costs = make_buffer(&device, "ocp costs", 1024, wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC);
        let staging = make_buffer(
            &device,
            "ocp costs readback",
            1024,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        );
        let phase_align = u64::from(limits.min_uniform_buffer_offset_alignment).max(16);
        let state = make_buffer(&device, "ocp pass state", 1024, USAGE_IN);
        let phases =
            make_buffer(&device, "ocp passes", phase_align, wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST);
        if 4 * shader.program.len() as u64 > limits.max_storage_buffer_binding_size {
            return Err(GpuError::Invalid(format!(
                "the interpreter's program of {} words exceeds the adapter's storage binding limit",
                shader.program.len()
            )));
        }
        let program = make_buffer(&device, "ocp interpreter program", 4 * shader.program.len() as u64, USAGE_IN);
        if !shader.program.is_empty() {
            queue.write_buffer(&program.buffer, 0, bytemuck::cast_slice(&shader.program));
        }
        let registers = make_buffer(&device, "ocp interpreter registers", 1024, USAGE_IN);
        let storage = [&population, &phi, &data, &costs, &state, &program, &registers];
        let bind_group = bind(&device, &layout, &uniform, &storage, &phases);
        if let Some(e) = failure.lock().ok().and_then(|g| g.clone()) {
            return Err(GpuError::Shader(e));
        }
        let mut engine = GpuEngine {
            max_binding: limits.max_storage_buffer_binding_size,
            max_groups: limits.max_compute_workgroups_per_dimension,
            device,
            queue,
            info,
            layout,
            model_pipeline,
            affine_pipeline,
            uniform,
            population,
            phi,
            data,
            costs,
            staging,
            state,
            phases,
            program,
            registers,
            phase_align,
            phase_key: None,
            bind_group,
            shader,
            timeout: options.timeout,
            setup: start.elapsed(),
            failure,
            uploaded: Uploaded::default(),
            pop32: Vec::new(),
            data32: Vec::new(),
            phi32: Vec::new(),
            out32: Vec::new(),
        };
        engine.warm_up().map_err(GpuError::Shader)?;
        engine.setup = start.elapsed();
        Ok(engine)
    }

    /// Runs both pipelines once on an empty population: drivers may compile a pipeline only at
    /// its first dispatch (llvmpipe does), and that belongs to the set-up, not to a control step.
    fn warm_up(&mut self) -> Result<(), String> {
        let config = [0u32; 12];
        self.queue.write_buffer(&self.uniform, 0, bytemuck::cast_slice(&config));
        self.uploaded.config = Some(config);
        let mut enc =
            self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("ocp warm-up") });
        for pipeline in [&self.model_pipeline, &self.affine_pipeline] {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("ocp warm-up"),
                timestamp_writes: None,
            });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &self.bind_group, &[0]);
            pass.dispatch_workgroups(1, 1, 1);
        }
        let index = self.queue.submit(Some(enc.finish()));
        self.device
            .poll(wgpu::PollType::Wait { submission_index: Some(index), timeout: Some(self.timeout) })
            .map_err(|e| format!("warm-up: {e}"))?;
        match self.failed() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Time [`GpuEngine::new`] took: adapter, device, shader validation and the driver's
    /// compilation of both pipelines.
    pub fn setup_time(&self) -> Duration {
        self.setup
    }

    /// The shader's sizes and entry points.
    pub fn shader(&self) -> &GpuShader {
        &self.shader
    }

    /// Whether the adapter is a software rasterizer (lavapipe, WARP, SwiftShader).
    pub fn is_software(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    pub(super) fn failed(&self) -> Option<String> {
        self.failure.lock().ok().and_then(|g| g.clone())
    }

    pub(super) fn fail(&self, msg: String) -> MpcError {
        if let Ok(mut g) = self.failure.lock() {
            g.get_or_insert_with(|| msg.clone());
        }
        MpcError::Gpu(GpuError::Lost(msg))
    }

    /// Grows `buf` to hold `bytes`; true when it was reallocated.
    pub(super) fn grow(
        device: &wgpu::Device,
        buf: &mut Buf,
        bytes: u64,
        label: &str,
        usage: wgpu::BufferUsages,
    ) -> bool {
        if bytes <= buf.size {
            return false;
        }
        *buf = make_buffer(device, label, bytes, usage);
        true
    }
}
