//! The GPU engine's buffers: a buffer with its size ([`Buf`], grown to the next power of two), the
//! data layout's length, the bind group of the shader's bindings (see the table in the
//! [module docs](super)), and what was last uploaded ([`Uploaded`], [`changed_range`]) so that
//! unchanged data is not sent again.

/// A buffer with its size in bytes.
pub(super) struct Buf {
    pub(super) buffer: wgpu::Buffer,
    pub(super) size: u64,
}

/// What the engine last uploaded, to skip unchanged data.
#[derive(Default)]
pub(super) struct Uploaded {
    pub(super) config: Option<[u32; 12]>,
    pub(super) phi: Vec<f32>,
    pub(super) data: Vec<f32>,
    pub(super) data_valid: bool,
}

pub(super) const USAGE_IN: wgpu::BufferUsages = wgpu::BufferUsages::STORAGE.union(wgpu::BufferUsages::COPY_DST);

pub(super) fn make_buffer(device: &wgpu::Device, label: &str, size: u64, usage: wgpu::BufferUsages) -> Buf {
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
pub(super) fn data_len(nx: usize, nu: usize, np: usize, nr: usize) -> usize {
    ocp_runtime::gpu::data_layout(nx, nu, np, nr).len
}

/// The bind group: the config uniform (0), the storage buffers 1–5, 7 and 8 in order, the pass
/// uniform (6).
pub(super) fn bind(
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
pub(super) fn changed_range(a: &[f32], b: &[f32]) -> Option<(usize, usize)> {
    let first = a.iter().zip(b).position(|(x, y)| x.to_bits() != y.to_bits())?;
    let last = a.iter().zip(b).rposition(|(x, y)| x.to_bits() != y.to_bits())?;
    Some((first, last + 1))
}
