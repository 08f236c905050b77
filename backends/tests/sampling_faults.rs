//! Fault injection for the sampling controllers (EMPC, NEMPC, MPPI): every failure gives a finite
//! input inside the bounds and a status naming the cause.
//!
//! * a rollout engine that fails mid-run (a lost GPU, say): behind a `FallbackEngine` the CPU
//!   engine takes over, the step says `recovered` with the cause once, and later steps are
//!   solved; without a fallback every later step fails safely;
//! * a state where the model is not finite: EMPC's linearization fails, NEMPC's and MPPI's
//!   rollouts all diverge;
//! * a NaN state for EMPC (NEMPC and MPPI: `tests/nempc.rs`).

use ocp_backends::control::{Controller, MpcError, MpcStatus, NonlinearProblem};
use ocp_backends::lmpc::linearize::Discretization;
use ocp_backends::sampling::{
    CpuEngine, Evolution, EvolutionDynamics, EvolutionSettings, FallbackEngine, Mppi, MppiSettings, RolloutBatch,
    RolloutEngine,
};
use ocp_backends::{interpret, Model};
use ocp_dsl::cost::cost_kernels;
use ocp_dsl::kernels::KernelOptions;
use std::sync::Arc;

/// ẋ = v, v̇ = u − √x − eˣ/10⁴: finite for x ≥ 0, NaN for x < 0 (its linearization fails
/// there), and from x = 10 every rollout overflows whatever the input.
const FRAGILE: &str = "
model fragile {
  state x, v
  input u in [-1, 1]
  der x = v
  der v = u - sqrt(x) - exp(x^3)/10000
}
problem hold for fragile {
  horizon 10
  step 0.05
  minimize (x - 1)^2 + v^2 + 0.01*u^2
  subject to u in [-1, 1]
  inputs knots(2, linear)
}
";

fn load() -> (Arc<impl Model + Clone>, NonlinearProblem) {
    let mut program = ocp_dsl::check_source(FRAGILE).program.expect("valid");
    let cost = Arc::new(cost_kernels(&mut program, 0).expect("cost"));
    let pb = program.problems[0].clone();
    let m = program.models[0].clone();
    let model = interpret(&mut program, &m, &KernelOptions::default()).expect("kernels");
    let params = model.info().param_defaults.clone();
    (Arc::new(model), NonlinearProblem::new(cost, pb.horizon, pb.step, params, pb.input_bounds.clone()))
}

/// Passes batches to `inner` until `healthy` have been evaluated, then fails every call.
struct FailingEngine<E> {
    inner: E,
    healthy: usize,
    calls: usize,
}

impl<E: RolloutEngine> RolloutEngine for FailingEngine<E> {
    fn describe(&self) -> String {
        "gpu: a test device".into()
    }

    fn evaluate(&mut self, batch: &RolloutBatch<'_>, costs: &mut [f64]) -> Result<(), MpcError> {
        self.calls += 1;
        if self.calls > self.healthy {
            return Err(MpcError::Gpu(ocp_backends::sampling::GpuError::Lost("device lost (injected)".into())));
        }
        self.inner.evaluate(batch, costs)
    }
}

fn failing<M: Model + 'static>(model: &Arc<M>, healthy: usize, fallback: bool) -> Box<dyn RolloutEngine> {
    let bad = Box::new(FailingEngine { inner: CpuEngine::new(model.clone()), healthy, calls: 0 });
    if fallback {
        Box::new(FallbackEngine::new(bad, Box::new(CpuEngine::new(model.clone()))))
    } else {
        bad
    }
}

fn evolution<M: Model + 'static>(
    model: &Arc<M>,
    pb: &NonlinearProblem,
    dynamics: EvolutionDynamics,
    engine: Box<dyn RolloutEngine>,
) -> Evolution<M> {
    let settings = EvolutionSettings {
        population: 64,
        parents: 8,
        cold_generations: 1,
        dynamics,
        parameterization: ocp_dsl::ir::InputParameterization::LinearKnots(2),
        ..Default::default()
    };
    Evolution::new(model.clone(), pb.clone(), settings, engine).expect("controller")
}

fn mppi<M: Model + 'static>(model: &Arc<M>, pb: &NonlinearProblem, engine: Box<dyn RolloutEngine>) -> Mppi<M> {
    Mppi::new(model.clone(), pb.clone(), MppiSettings { samples: 64, ..Default::default() }, engine).expect("mppi")
}

fn assert_safe(c: &dyn Controller, u: &[f64], what: &str) {
    assert!(u.len() == 1 && u[0].is_finite() && (-1.0..=1.0).contains(&u[0]), "{} {what}: input {u:?}", c.name());
}

/// Five steps with the engine failing from the third batch on.
fn run_with_failing_engine(c: &mut dyn Controller) -> Vec<MpcStatus> {
    (0..5)
        .map(|_| {
            let s = c.control(&[0.5, 0.0]);
            assert_safe(c, &s.u, "after an engine failure");
            s.status
        })
        .collect()
}

fn controllers(
    model: &Arc<impl Model + Clone + 'static>,
    pb: &NonlinearProblem,
    fallback: bool,
) -> Vec<Box<dyn Controller>> {
    let empc = EvolutionDynamics::Linearized(Discretization::ZeroOrderHold);
    vec![
        Box::new(evolution(model, pb, empc, failing(model, 2, fallback))),
        Box::new(evolution(model, pb, EvolutionDynamics::Nonlinear, failing(model, 2, fallback))),
        Box::new(mppi(model, pb, failing(model, 2, fallback))),
    ]
}

#[test]
fn an_engine_failing_mid_run_hands_over_to_its_fallback_once() {
    let (model, pb) = load();
    for mut c in controllers(&model, &pb, true) {
        let st = run_with_failing_engine(&mut *c);
        let name = c.name().to_string();
        assert_eq!(st[..2], [MpcStatus::Solved, MpcStatus::Solved], "{name}: {st:?}");
        match &st[2] {
            MpcStatus::Recovered(why) => {
                for needle in ["gpu: a test device", "device lost (injected)", "from now on", "cpu"] {
                    assert!(why.contains(needle), "{name}: `{needle}` missing from {why}");
                }
            }
            other => panic!("{name}: the failing step gave {other:?}"),
        }
        assert!(st[3..].iter().all(|s| *s == MpcStatus::Solved), "{name}: after the hand-over {st:?}");
    }
}

#[test]
fn an_engine_failing_mid_run_without_a_fallback_fails_safely_every_step() {
    let (model, pb) = load();
    for mut c in controllers(&model, &pb, false) {
        let st = run_with_failing_engine(&mut *c);
        let name = c.name().to_string();
        assert_eq!(st[..2], [MpcStatus::Solved, MpcStatus::Solved], "{name}: {st:?}");
        for s in &st[2..] {
            assert!(matches!(s, MpcStatus::Failed(why) if why.contains("device lost")), "{name}: {s:?}");
        }
    }
}

#[test]
fn a_state_where_the_model_is_not_finite_fails_safely_naming_the_cause() {
    let (model, pb) = load();
    let cpu = || -> Box<dyn RolloutEngine> { Box::new(CpuEngine::new(model.clone())) };
    let empc = EvolutionDynamics::Linearized(Discretization::ZeroOrderHold);
    // x < 0: √x is NaN, so EMPC cannot linearize there
    let mut c = evolution(&model, &pb, empc, cpu());
    assert_eq!(c.control(&[0.5, 0.0]).status, MpcStatus::Solved);
    let s = c.control(&[-0.5, 0.0]);
    assert!(matches!(&s.status, MpcStatus::Failed(w) if w.contains("linearization failed")), "{:?}", s.status);
    assert_safe(&c, &s.u, "at a failed linearization");
    for x in [[f64::NAN, 0.0], [0.0, f64::NEG_INFINITY]] {
        let s = c.control(&x);
        assert!(matches!(&s.status, MpcStatus::Failed(w) if w.contains("not finite")), "{x:?}: {:?}", s.status);
        assert_safe(&c, &s.u, "at a NaN state");
    }
    // from x = 10 every rollout overflows, whatever the input
    let nempc: Box<dyn Controller> = Box::new(evolution(&model, &pb, EvolutionDynamics::Nonlinear, cpu()));
    let sampler: Box<dyn Controller> = Box::new(mppi(&model, &pb, cpu()));
    for mut c in [nempc, sampler] {
        assert_eq!(c.control(&[0.5, 0.0]).status, MpcStatus::Solved, "{}", c.name());
        let s = c.control(&[10.0, 0.0]);
        assert!(matches!(&s.status, MpcStatus::Failed(w) if w.contains("diverged")), "{}: {:?}", c.name(), s.status);
        assert_safe(&*c, &s.u, "when every rollout diverges");
        // and it recovers where the model is finite again
        assert_eq!(c.control(&[0.5, 0.0]).status, MpcStatus::Solved, "{} after divergence", c.name());
    }
}
