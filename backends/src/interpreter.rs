//! The interpreted path: [`Kernels`] evaluated by the `ocp_cas::Tape` interpreter. This is the
//! reference every generated model is tested against, and the CLI's engine (no compile step).

use ocp_cas::{Tape, TapeWorkspace};
use ocp_dsl::ir::{Model, Program};
use ocp_dsl::kernels::{model_kernels, Kernel, KernelError, KernelOptions, ModelKernels};
use ocp_runtime::{check_len, CompiledModel, KernelKind, Kernels, ModelError, ModelInfo};

/// The kernels of one model, interpreted.
#[derive(Clone, Debug)]
pub struct TapeKernels {
    model: ModelKernels,
}

/// Workspace of [`TapeKernels`]: one register file per kernel and the concatenated arguments.
#[derive(Clone, Debug)]
pub struct TapeKernelsWorkspace {
    regs: Vec<TapeWorkspace>,
    inputs: Vec<f64>,
    outputs: Vec<f64>,
}

impl TapeKernels {
    /// Interprets already built kernels.
    pub fn new(model: ModelKernels) -> Self {
        TapeKernels { model }
    }

    /// Builds and interprets the kernels of `model` from `program`.
    pub fn build(program: &mut Program, model: &Model, options: &KernelOptions) -> Result<Self, KernelError> {
        Ok(TapeKernels::new(model_kernels(&mut program.ctx, model, options)?))
    }

    /// The kernels.
    pub fn model_kernels(&self) -> &ModelKernels {
        &self.model
    }

    fn kernel(&self, kind: KernelKind) -> Result<(usize, &Kernel), ModelError> {
        self.model
            .kernels
            .iter()
            .enumerate()
            .find(|(_, k)| k.kind == kind)
            .ok_or(ModelError::Unsupported { model: self.model.info.name.clone(), what: kind.name() })
    }
}

/// The interpreted model of `model` in `program`, ready for controllers.
pub fn interpret(
    program: &mut Program,
    model: &Model,
    options: &KernelOptions,
) -> Result<CompiledModel<TapeKernels>, KernelError> {
    Ok(CompiledModel::new(TapeKernels::build(program, model, options)?))
}

impl Kernels for TapeKernels {
    type Workspace = TapeKernelsWorkspace;

    fn info(&self) -> ModelInfo {
        // The kinds of the kernels held (a caller may have changed the list after building it).
        let m = &self.model;
        ModelInfo { kernels: m.kernels.iter().map(|k| k.kind).collect(), ..m.info.clone() }
    }

    fn workspace(&self) -> TapeKernelsWorkspace {
        TapeKernelsWorkspace {
            regs: self.model.kernels.iter().map(|k| k.tape.workspace()).collect(),
            inputs: Vec::new(),
            outputs: Vec::new(),
        }
    }

    fn run(
        &self,
        kind: KernelKind,
        inputs: &[&[f64]],
        outputs: &mut [&mut [f64]],
        ws: &mut TapeKernelsWorkspace,
    ) -> Result<(), ModelError> {
        let (index, k) = self.kernel(kind)?;
        let arity = |what: &str, want: usize, got: usize| {
            if want == got {
                Ok(())
            } else {
                Err(ModelError::Dimension { what: format!("argument groups of {what}"), expected: want, got })
            }
        };
        arity(kind.name(), k.inputs.len(), inputs.len())?;
        arity(kind.name(), k.outputs.len(), outputs.len())?;
        ws.inputs.clear();
        for (arg, s) in k.inputs.iter().zip(inputs) {
            check_len(arg.name, s, arg.len)?;
            ws.inputs.extend_from_slice(s);
        }
        for (arg, s) in k.outputs.iter().zip(outputs.iter()) {
            check_len(arg.name, s, arg.len)?;
        }
        ws.outputs.resize(k.tape.n_outputs(), 0.0);
        let regs = match ws.regs.get_mut(index) {
            Some(r) => r,
            None => {
                ws.regs = self.model.kernels.iter().map(|k| k.tape.workspace()).collect();
                &mut ws.regs[index]
            }
        };
        eval(&k.tape, &ws.inputs, &mut ws.outputs, regs)?;
        let mut at = 0;
        for out in outputs.iter_mut() {
            let n = out.len();
            out.copy_from_slice(&ws.outputs[at..at + n]);
            at += n;
        }
        Ok(())
    }
}

fn eval(tape: &Tape, inputs: &[f64], outputs: &mut [f64], regs: &mut TapeWorkspace) -> Result<(), ModelError> {
    tape.eval(inputs, outputs, regs).map_err(|e| match e {
        ocp_cas::TapeError::Dimension { what, expected, got } => {
            ModelError::Dimension { what: what.to_string(), expected, got }
        }
        other => ModelError::Dimension { what: other.to_string(), expected: 0, got: 0 },
    })
}
