//! One batch on the GPU: [`RolloutEngine::evaluate`] for [`GpuEngine`] — checks, buffers grown,
//! the changed data uploaded, the passes dispatched, the costs read back.

use super::buffers::{bind, changed_range, data_len, USAGE_IN};
use super::engine::GpuEngine;
use super::shader::LOOPS_CUT_BITS;
use crate::control::{GpuError, MpcError};
use crate::discretize::Scheme;
use crate::sampling::batch::{BatchDynamics, RolloutBatch};
use crate::sampling::engine::RolloutEngine;

impl GpuEngine {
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
        // The fixed part in the runtime's one layout (`ocp_runtime::gpu::data_layout`).
        debug_assert_eq!(d.len(), ocp_runtime::gpu::data_layout(nx, nu, pb.params.len(), pb.references.len()).len);
        // feedback rollouts: x̄ and K after the fixed part (`OCP_OFF_FB` of the shader)
        if let Some(fb) = &b.feedback {
            d.extend(fb.states.iter().map(f));
            d.extend(fb.gains.iter().map(f));
        }
    }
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
