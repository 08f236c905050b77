//! Helpers shared by the chain-dynamics tests.

use ocp_cas::Context;
use ocp_dsl::ir::{Dynamics, Mechanism, Model};

/// The first model of `src` (which must check cleanly and be mechanical), its mechanism and a
/// copy of the program's context.
pub fn load(src: &str) -> (Context, Model, Mechanism) {
    let checked = ocp_dsl::check_source(src);
    let program = checked.program.unwrap_or_else(|| panic!("{:?}", checked.diagnostics));
    let model = program.models[0].clone();
    let Dynamics::Mechanical(mech) = &model.dynamics else { panic!("mechanical") };
    let mech = (**mech).clone();
    (program.ctx.clone(), model, mech)
}
