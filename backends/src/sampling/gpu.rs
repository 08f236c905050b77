//! The GPU rollout engine: [`GpuEngine`] implements [`RolloutEngine`] with a WGSL rollout shader
//! on wgpu (Vulkan, Metal or DX12; on a machine without a GPU, Mesa's lavapipe — software
//! Vulkan — serves, for correctness rather than speed).
//!
//! The shader comes in as a plain [`GpuShader`] (source text, sizes, entry points): ocp-backends
//! does not depend on the code generator. `ocp_codegen::rollout::emit_rollout_shader` writes it
//! (see that module for the shader's binding layout, summarized here):
//!
//! | binding | buffer | written by `evaluate` |
//! |---|---|---|
//! | 0 | uniform: `n, horizon, knots, substeps, scheme, h, penalty, state_bounds, feedback` (48 bytes with padding) | when it changes |
//! | 1 | population (`f32`, individual-major) | every call |
//! | 2 | Φ (`f32`, `T × knots`) | when Φ changes |
//! | 3 | data: `[x0, u_prev, p, r, u_lo, u_hi, x_lo, x_hi, A, B, w]` (`f32`), then x̄ and K for feedback rollouts ([`super::RolloutFeedback`]) | the changed range only |
//! | 4 | costs (`f32`, one per individual) | by the shader; copied to a staging buffer and read back |
//! | 5 | per-individual state between passes (`[x0, x, acc, k, u, u_prev, J]`) | by the shader (multi-pass only) |
//! | 6 | uniform at a dynamic offset: the pass `(k, substep, stage)` | when the horizon, substeps or scheme change |
//! | 7 | the Tape interpreter's program (`u32`, [`GpuShader::program`]) | once, in [`GpuEngine::new`] |
//! | 8 | the interpreter's registers (`registers × n` `f32`) | by the shader (interpreted Tapes only) |
//!
//! Tapes too large for shader compilers (the orange arm's 90k-instruction right-hand side)
//! come as a program for a small interpreter in the shader rather than as code (see
//! `ocp_codegen::wgsl_interpreter`); the engine only binds the two buffers.
//!
//! Large models (the emitter decides, see [`GpuShader::model_passes`]) run the model step as one
//! dispatch per evaluation of `xdot` — `T × substeps × stages` dispatches in one compute pass —
//! so that no loop of the shader surrounds the huge body (shader compilers inline every call
//! and then spend superlinear time in loop passes over it). On lavapipe this was not enough for
//! the orange arm as straight-line code (llvmpipe wraps every compute shader in its own
//! per-workgroup invocation loop, and LLVM's loop passes over the 100k-instruction body took
//! more than 14 minutes); its right-hand side now comes as a program for the shader's Tape
//! interpreter (bindings 7 and 8), and the shader compiles in about a second.
//!
//! Pipelines (one per entry point: the model's own step and the affine step) are created once
//! in [`GpuEngine::new`], where the driver compiles the shader (for large models on lavapipe
//! this takes a while; [`GpuEngine::setup_time`] reports it). Buffers are created once and grow
//! (to the next power of two) when the population, horizon or knot count grows.
//!
//! Everything on the GPU is `f32`; each invocation rolls out one individual and accumulates its
//! own cost, so only the `N` costs come back (`f32 → f64`; a non-finite one is `+∞`).
//! Selection of parents stays on the CPU: a partial sort of at most a few thousand costs takes
//! microseconds, far less than a transfer would save.
//!
//! llvmpipe stops all loops of one shader invocation once they have iterated 65 535 times in
//! all (Mesa's `LP_MAX_TGSI_LOOP_ITERATIONS`), without any error: the looped model step of a
//! long horizon would come back with wrong costs. The shader checks at the end of every
//! invocation that a last loop still ran to its end and otherwise writes [`LOOPS_CUT_BITS`];
//! `evaluate` then returns an error naming the cause.
//!
//! Errors: bad input (sizes, settings) is an [`MpcError`] before anything is submitted; a
//! timeout, a lost device or an error reported by wgpu is `MpcError::Gpu(GpuError::Lost(…))`, and the
//! engine then refuses further work (create a new one). Nothing panics: wgpu's uncaptured-error
//! handler (which panics by default) is replaced by one that records the message.
//!
//! Without an adapter [`GpuEngine::new`] returns [`GpuError::NoAdapter`], so callers can fall
//! back to [`super::CpuEngine`] with a one-line notice.

use super::engine::{BatchDynamics, RolloutBatch, RolloutEngine};
use super::GpuError;
use crate::control::MpcError;
use crate::discretize::Scheme;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A rollout shader and its interface, as written by `ocp_codegen::rollout::emit_rollout_shader`
/// (its `RolloutShaderSource` has the same fields).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GpuShader {
    /// WGSL source.
    pub source: String,
    /// States.
    pub nx: usize,
    /// Inputs.
    pub nu: usize,
    /// Model parameters.
    pub np: usize,
    /// References of the cost.
    pub nr: usize,
    /// Entry point of the model's own step ([`BatchDynamics::Model`]).
    pub model_entry: String,
    /// Whether `model_entry` is the multi-pass entry point (one dispatch per `xdot` evaluation,
    /// state in binding 5, the pass in binding 6) rather than the horizon loop in one dispatch.
    pub model_passes: bool,
    /// Entry point of the affine step ([`BatchDynamics::Affine`]).
    pub affine_entry: String,
    /// Invocations per workgroup, as declared by both entry points.
    pub workgroup_size: u32,
    /// The Tape interpreter's program (binding 7), for Tapes the emitter left to the
    /// interpreter; empty when there are none.
    pub program: Vec<u32>,
    /// The interpreter's registers per individual (binding 8 holds `registers × n` floats);
    /// 0 when nothing is interpreted.
    pub registers: usize,
}

/// What [`GpuEngine::probe`] found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GpuAdapter {
    /// The adapter's name.
    pub name: String,
    /// Whether it is a software rasterizer (lavapipe, WARP, SwiftShader). On lavapipe, emit the
    /// rollout shader with the multi-pass model step (`passes_above_ops = 0`): its loop limit
    /// (see the [module docs](self)) then applies to one evaluation of the model, not to a
    /// whole rollout.
    pub software: bool,
}

/// Settings of a [`GpuEngine`].
#[derive(Clone, Debug)]
pub struct GpuOptions {
    /// Prefer a high-performance (discrete) adapter over a low-power one.
    pub high_performance: bool,
    /// Longest wait for one batch before `evaluate` gives up with an error.
    pub timeout: Duration,
    /// Refuse software adapters (lavapipe, WARP, SwiftShader) with [`GpuError::NoAdapter`]
    /// before compiling anything: for large models they are slower than the CPU engine and can
    /// take many minutes to compile the shader.
    pub hardware_only: bool,
}

impl Default for GpuOptions {
    fn default() -> Self {
        GpuOptions { high_performance: true, timeout: Duration::from_secs(120), hardware_only: false }
    }
}


/// A buffer with its size in bytes.
struct Buf {
    buffer: wgpu::Buffer,
    size: u64,
}

/// What the engine last uploaded, to skip unchanged data.
#[derive(Default)]
struct Uploaded {
    config: Option<[u32; 12]>,
    phi: Vec<f32>,
    data: Vec<f32>,
    data_valid: bool,
}

/// The GPU rollout engine; see the [module docs](self).
pub struct GpuEngine {
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    layout: wgpu::BindGroupLayout,
    model_pipeline: wgpu::ComputePipeline,
    affine_pipeline: wgpu::ComputePipeline,
    uniform: wgpu::Buffer,
    population: Buf,
    phi: Buf,
    data: Buf,
    costs: Buf,
    staging: Buf,
    state: Buf,
    phases: Buf,
    program: Buf,
    registers: Buf,
    phase_align: u64,
    phase_key: Option<(usize, usize, usize)>,
    bind_group: wgpu::BindGroup,
    shader: GpuShader,
    max_binding: u64,
    max_groups: u32,
    timeout: Duration,
    setup: Duration,
    /// First uncaptured wgpu error or device loss; once set, the engine refuses work.
    failure: Arc<Mutex<Option<String>>>,
    uploaded: Uploaded,
    pop32: Vec<f32>,
    data32: Vec<f32>,
    phi32: Vec<f32>,
    out32: Vec<f32>,
}

/// The cost bits an invocation writes when the driver stopped its loops early (llvmpipe stops
/// every loop of an invocation after 65 535 iterations in all, silently); the same value as
/// `ocp_codegen::rollout::LOOPS_CUT_BITS` (checked by `tests/tests/gpu_rollouts.rs`).
pub const LOOPS_CUT_BITS: u32 = 0x7fc0_1c07;

const USAGE_IN: wgpu::BufferUsages = wgpu::BufferUsages::STORAGE.union(wgpu::BufferUsages::COPY_DST);

fn make_buffer(device: &wgpu::Device, label: &str, size: u64, usage: wgpu::BufferUsages) -> Buf {
    let size = size.max(16).next_power_of_two();
    Buf {
        buffer: device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage,
            mapped_at_creation: false,
        }),
        size,
    }
}

/// The data buffer's length in `f32` for the given sizes (`[x0, u_prev, p, r, u_lo, u_hi, x_lo,
/// x_hi, A, B, w]`).
fn data_len(nx: usize, nu: usize, np: usize, nr: usize) -> usize {
    4 * nx + 3 * nu + np + nr + nx * nx + nx * nu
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

    fn failed(&self) -> Option<String> {
        self.failure.lock().ok().and_then(|g| g.clone())
    }

    fn fail(&self, msg: String) -> MpcError {
        if let Ok(mut g) = self.failure.lock() {
            g.get_or_insert_with(|| msg.clone());
        }
        MpcError::Gpu(GpuError::Lost(msg))
    }

    /// Grows `buf` to hold `bytes`; true when it was reallocated.
    fn grow(device: &wgpu::Device, buf: &mut Buf, bytes: u64, label: &str, usage: wgpu::BufferUsages) -> bool {
        if bytes <= buf.size {
            return false;
        }
        *buf = make_buffer(device, label, bytes, usage);
        true
    }

    fn check_batch(&self, b: &RolloutBatch<'_>) -> Result<(), MpcError> {
        let pb = b.problem;
        let s = &self.shader;
        let dims = [
            ("states", s.nx, pb.nx()),
            ("inputs", s.nu, pb.nu()),
            ("parameters", s.np, pb.params.len()),
            ("references", s.nr, pb.references.len()),
            ("input bounds", s.nu, pb.input_bounds.len()),
            ("state bounds", s.nx, pb.state_bounds.len()),
        ];
        for (what, expected, found) in dims {
            if expected != found {
                return Err(MpcError::Dimension { what, expected, found });
            }
        }
        if pb.horizon == 0 || b.knots == 0 {
            return Err(MpcError::Setting("the horizon and the knot count must be at least 1".into()));
        }
        if !(pb.dt > 0.0) || !pb.dt.is_finite() {
            return Err(MpcError::Setting(format!("the step must be positive and finite, not {}", pb.dt)));
        }
        if pb.substeps == 0 {
            return Err(MpcError::Setting("substeps must be at least 1".into()));
        }
        if !(pb.state_penalty >= 0.0) || !pb.state_penalty.is_finite() {
            return Err(MpcError::Setting("the state penalty must be finite and ≥ 0".into()));
        }
        if pb.params.iter().chain(&pb.references).any(|v| !v.is_finite()) {
            return Err(MpcError::NotFinite("parameters or references"));
        }
        for (what, bounds) in [("input", &pb.input_bounds), ("state", &pb.state_bounds)] {
            for (index, &(lo, hi)) in bounds.iter().enumerate() {
                if lo.is_nan() || hi.is_nan() || lo > hi {
                    return Err(MpcError::EmptyBound { what, index });
                }
            }
        }
        if u32::try_from(pb.horizon).is_err() || u32::try_from(pb.substeps).is_err() {
            return Err(MpcError::Setting("horizon or substeps beyond u32".into()));
        }
        Ok(())
    }

    /// Fills `data32` with the data buffer's contents.
    fn fill_data(&mut self, b: &RolloutBatch<'_>) {
        let pb = b.problem;
        let d = &mut self.data32;
        d.clear();
        let f = |v: &f64| *v as f32;
        d.extend(b.x0.iter().map(f));
        d.extend(b.u_prev.iter().map(f));
        d.extend(pb.params.iter().map(f));
        d.extend(pb.references.iter().map(f));
        d.extend(pb.input_bounds.iter().map(|b| b.0 as f32));
        d.extend(pb.input_bounds.iter().map(|b| b.1 as f32));
        d.extend(pb.state_bounds.iter().map(|b| b.0 as f32));
        d.extend(pb.state_bounds.iter().map(|b| b.1 as f32));
        let (nx, nu) = (pb.nx(), pb.nu());
        match b.dynamics {
            BatchDynamics::Affine(a) => {
                d.extend(a.a.iter().map(f));
                d.extend(a.b.iter().map(f));
                d.extend(a.w.iter().map(f));
            }
            BatchDynamics::Model => {
                // Keep whatever A, B, w were uploaded last (the model step does not read them).
                let n = nx * nx + nx * nu + nx;
                let start = d.len();
                if self.uploaded.data_valid && self.uploaded.data.len() >= start + n {
                    d.extend_from_slice(&self.uploaded.data[start..start + n]);
                } else {
                    d.resize(start + n, 0.0);
                }
            }
        }
        // feedback rollouts: x̄ and K after the fixed part (`OCP_OFF_FB` of the shader)
        if let Some(fb) = &b.feedback {
            d.extend(fb.states.iter().map(f));
            d.extend(fb.gains.iter().map(f));
        }
    }
}

/// The bind group: the config uniform (0), the storage buffers 1–5, 7 and 8 in order, the pass
/// uniform (6).
fn bind(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    uniform: &wgpu::Buffer,
    storage: &[&Buf; 7],
    phases: &Buf,
) -> wgpu::BindGroup {
    let mut entries = vec![wgpu::BindGroupEntry { binding: 0, resource: uniform.as_entire_binding() }];
    for (b, buf) in [1u32, 2, 3, 4, 5, 7, 8].into_iter().zip(storage) {
        entries.push(wgpu::BindGroupEntry { binding: b, resource: buf.buffer.as_entire_binding() });
    }
    entries.push(wgpu::BindGroupEntry {
        binding: 6,
        resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
            buffer: &phases.buffer,
            offset: 0,
            size: wgpu::BufferSize::new(16),
        }),
    });
    device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("ocp rollout bind group"),
        layout,
        entries: &entries,
    })
}

/// The first and one-past-last index where `a` and `b` differ (same lengths).
fn changed_range(a: &[f32], b: &[f32]) -> Option<(usize, usize)> {
    let first = a.iter().zip(b).position(|(x, y)| x.to_bits() != y.to_bits())?;
    let last = a.iter().zip(b).rposition(|(x, y)| x.to_bits() != y.to_bits())?;
    Some((first, last + 1))
}

impl RolloutEngine for GpuEngine {
    fn describe(&self) -> String {
        let i = &self.info;
        let driver = match (i.driver.is_empty(), i.driver_info.is_empty()) {
            (false, false) => format!(" ({} {})", i.driver, i.driver_info),
            (false, true) => format!(" ({})", i.driver),
            (true, false) => format!(" ({})", i.driver_info),
            (true, true) => String::new(),
        };
        format!("gpu: {}{driver} via {:?}", i.name, i.backend)
    }

    fn evaluate(&mut self, batch: &RolloutBatch<'_>, costs: &mut [f64]) -> Result<(), MpcError> {
        if let Some(e) = self.failed() {
            return Err(MpcError::Gpu(GpuError::Lost(e)));
        }
        batch.check()?;
        let n = batch.size();
        if costs.len() != n {
            return Err(MpcError::Dimension { what: "costs", expected: n, found: costs.len() });
        }
        self.check_batch(batch)?;
        if n == 0 {
            return Ok(());
        }
        let pb = batch.problem;
        let wg = self.shader.workgroup_size as usize;
        let groups = n.div_ceil(wg);
        if groups > self.max_groups as usize || u32::try_from(n).is_err() {
            return Err(MpcError::Setting(format!(
                "a population of {n} needs {groups} workgroups, more than the adapter's {}",
                self.max_groups
            )));
        }
        let pop_bytes = 4 * batch.population.len() as u64;
        let phi_bytes = 4 * batch.phi.len() as u64;
        let cost_bytes = 4 * n as u64;
        for (what, bytes) in [("population", pop_bytes), ("Φ", phi_bytes)] {
            if bytes > self.max_binding {
                return Err(MpcError::Setting(format!(
                    "the {what} needs {bytes} bytes, more than the adapter's storage binding limit {}",
                    self.max_binding
                )));
            }
        }

        // Buffers (grown as needed; a new buffer invalidates what was uploaded to the old one).
        let dev = &self.device;
        let mut rebind = false;
        rebind |= GpuEngine::grow(dev, &mut self.population, pop_bytes, "ocp population", USAGE_IN);
        if GpuEngine::grow(dev, &mut self.phi, phi_bytes, "ocp phi", USAGE_IN) {
            rebind = true;
            self.uploaded.phi.clear();
        }
        let cost_usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC;
        rebind |= GpuEngine::grow(dev, &mut self.costs, cost_bytes, "ocp costs", cost_usage);
        let staging_usage = wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST;
        GpuEngine::grow(dev, &mut self.staging, cost_bytes, "ocp costs readback", staging_usage);
        let passes = self.shader.model_passes && matches!(batch.dynamics, BatchDynamics::Model);
        let stages = if pb.scheme == Scheme::Rk4 { 4 } else { 1 };
        let n_passes = pb.horizon * pb.substeps * stages;
        if passes && (n_passes as u64).saturating_mul(self.phase_align) > u64::from(u32::MAX) {
            return Err(MpcError::Setting(format!("{n_passes} passes (horizon × substeps × stages) are too many")));
        }
        if passes {
            let s = &self.shader;
            let slen = 4 * s.nx + 2 * s.nu + 1;
            rebind |= GpuEngine::grow(dev, &mut self.state, 4 * (n * slen) as u64, "ocp pass state", USAGE_IN);
            let phase_usage = wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST;
            let bytes = n_passes as u64 * self.phase_align;
            if GpuEngine::grow(dev, &mut self.phases, bytes, "ocp passes", phase_usage) {
                rebind = true;
                self.phase_key = None;
            }
            let key = (pb.horizon, pb.substeps, stages);
            if self.phase_key != Some(key) {
                let stride = (self.phase_align / 4) as usize;
                let mut table = vec![0u32; n_passes * stride];
                let mut d = 0;
                for k in 0..pb.horizon {
                    for sub in 0..pb.substeps {
                        for st in 0..stages {
                            table[d * stride..d * stride + 3].copy_from_slice(&[k as u32, sub as u32, st as u32]);
                            d += 1;
                        }
                    }
                }
                self.queue.write_buffer(&self.phases.buffer, 0, bytemuck::cast_slice(&table));
                self.phase_key = Some(key);
            }
        }
        let s = &self.shader;
        let feedback_len = batch.feedback.as_ref().map_or(0, |fb| fb.states.len() + fb.gains.len());
        let data_bytes = 4 * (data_len(s.nx, s.nu, s.np, s.nr) + feedback_len) as u64;
        if data_bytes > self.max_binding {
            return Err(MpcError::Setting(format!(
                "the data and feedback need {data_bytes} bytes, more than the adapter's storage binding limit {}",
                self.max_binding
            )));
        }
        if GpuEngine::grow(dev, &mut self.data, data_bytes, "ocp data", USAGE_IN) {
            rebind = true;
            self.uploaded.data_valid = false;
        }
        let reg_bytes = 4 * (n as u64).saturating_mul(self.shader.registers as u64);
        if reg_bytes > self.max_binding {
            return Err(MpcError::Setting(format!(
                "the interpreter's registers for {n} individuals need {reg_bytes} bytes, more than the adapter's \
                 storage binding limit {}",
                self.max_binding
            )));
        }
        rebind |= GpuEngine::grow(dev, &mut self.registers, reg_bytes, "ocp interpreter registers", USAGE_IN);
        if rebind {
            let storage =
                [&self.population, &self.phi, &self.data, &self.costs, &self.state, &self.program, &self.registers];
            self.bind_group = bind(dev, &self.layout, &self.uniform, &storage, &self.phases);
        }

        // Uploads: the population always, the rest when it changed.
        self.pop32.clear();
        self.pop32.extend(batch.population.iter().map(|&v| v as f32));
        self.queue.write_buffer(&self.population.buffer, 0, bytemuck::cast_slice(&self.pop32));

        self.phi32.clear();
        self.phi32.extend(batch.phi.iter().map(|&v| v as f32));
        if self.phi32.len() != self.uploaded.phi.len() {
            self.queue.write_buffer(&self.phi.buffer, 0, bytemuck::cast_slice(&self.phi32));
            self.uploaded.phi.clone_from(&self.phi32);
        } else if let Some((a, z)) = changed_range(&self.phi32, &self.uploaded.phi) {
            self.queue.write_buffer(&self.phi.buffer, 4 * a as u64, bytemuck::cast_slice(&self.phi32[a..z]));
            self.uploaded.phi[a..z].copy_from_slice(&self.phi32[a..z]);
        }

        self.fill_data(batch);
        if !self.uploaded.data_valid || self.uploaded.data.len() != self.data32.len() {
            self.queue.write_buffer(&self.data.buffer, 0, bytemuck::cast_slice(&self.data32));
            self.uploaded.data.clone_from(&self.data32);
            self.uploaded.data_valid = true;
        } else if let Some((a, z)) = changed_range(&self.data32, &self.uploaded.data) {
            self.queue.write_buffer(&self.data.buffer, 4 * a as u64, bytemuck::cast_slice(&self.data32[a..z]));
            self.uploaded.data[a..z].copy_from_slice(&self.data32[a..z]);
        }

        let scheme = match pb.scheme {
            Scheme::Euler => 0u32,
            Scheme::SemiImplicitEuler => 1,
            Scheme::Rk4 => 2,
        };
        let bounded = pb.state_bounds.iter().any(|&(lo, hi)| lo.is_finite() || hi.is_finite());
        let h = (pb.dt / pb.substeps as f64) as f32;
        let config: [u32; 12] = [
            n as u32,
            pb.horizon as u32,
            batch.knots as u32,
            pb.substeps as u32,
            scheme,
            h.to_bits(),
            (pb.state_penalty as f32).to_bits(),
            u32::from(bounded),
            u32::from(batch.feedback.is_some()),
            0,
            0,
            0,
        ];
        if self.uploaded.config != Some(config) {
            self.queue.write_buffer(&self.uniform, 0, bytemuck::cast_slice(&config));
            self.uploaded.config = Some(config);
        }

        // Dispatch and read back.
        let pipeline = match batch.dynamics {
            BatchDynamics::Model => &self.model_pipeline,
            BatchDynamics::Affine(_) => &self.affine_pipeline,
        };
        let mut enc =
            self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("ocp rollouts") });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("ocp rollouts"),
                timestamp_writes: None,
            });
            pass.set_pipeline(pipeline);
            if passes {
                for d in 0..n_passes as u64 {
                    pass.set_bind_group(0, &self.bind_group, &[(d * self.phase_align) as u32]);
                    pass.dispatch_workgroups(groups as u32, 1, 1);
                }
            } else {
                pass.set_bind_group(0, &self.bind_group, &[0]);
                pass.dispatch_workgroups(groups as u32, 1, 1);
            }
        }
        enc.copy_buffer_to_buffer(&self.costs.buffer, 0, &self.staging.buffer, 0, cost_bytes);
        let index = self.queue.submit(Some(enc.finish()));
        let slice = self.staging.buffer.slice(..cost_bytes);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        let polled =
            self.device.poll(wgpu::PollType::Wait { submission_index: Some(index), timeout: Some(self.timeout) });
        if let Err(e) = polled {
            return Err(self.fail(format!("waiting for the rollouts: {e}")));
        }
        if let Some(e) = self.failed() {
            return Err(MpcError::Gpu(GpuError::Lost(e)));
        }
        match rx.recv_timeout(self.timeout) {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(self.fail(format!("reading the costs back: {e}"))),
            Err(_) => return Err(self.fail("the costs were not mapped in time".into())),
        }
        {
            let view = match slice.get_mapped_range() {
                Ok(v) => v,
                Err(e) => return Err(self.fail(format!("reading the costs back: {e}"))),
            };
            self.out32.clear();
            self.out32.extend_from_slice(bytemuck::cast_slice(&view));
        }
        self.staging.buffer.unmap();
        if let Some(i) = self.out32.iter().position(|v| v.to_bits() == LOOPS_CUT_BITS) {
            return Err(MpcError::Gpu(GpuError::Lost(format!(
                "the driver stopped the rollout loops of individual {i} early ({} runs at most 65 535 loop \
                 iterations per shader invocation); use a shorter horizon, fewer substeps, a model step of one \
                 dispatch per evaluation (`passes_above_ops`), or the CPU engine",
                self.info.name
            ))));
        }
        for (c, &v) in costs.iter_mut().zip(&self.out32) {
            *c = if v.is_finite() { f64::from(v) } else { f64::INFINITY };
        }
        Ok(())
    }
}
