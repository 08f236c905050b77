@compute @workgroup_size(${wg})
fn ${entry}(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= ocp_cfg.n) {
        return;
    }${set_registers}
