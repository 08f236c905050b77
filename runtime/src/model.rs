//! The model traits every controller runs on.
//!
//! Two layers: [`Kernels`] is what a compiled model provides — the raw functions of
//! `ocp_dsl::kernels` (ẋ and its Jacobians for free-form models; M, C q̇, g, the dynamics and
//! Jacobian terms and the regressor for mechanical ones) — implemented by the Tape interpreter
//! (`ocp_backends::interpreter::TapeKernels`) and by every generated model. [`Model`] is what
//! controllers call (ẋ, A and B, forward dynamics, …); [`CompiledModel`] builds it once from any
//! [`Kernels`], so the solve of `M q̈ = b` and the assembly of A and B exist once for both paths.

use crate::error::ModelError;
use crate::float;
use crate::info::{KernelKind, ModelInfo};
use crate::lanes::Lanes;
use crate::linalg::{cholesky_in_place, cholesky_solve};
use alloc::sync::Arc;
use alloc::vec;
use alloc::vec::Vec;

/// Checks that `s` has length `n`.
pub fn check_len(what: &str, s: &[f64], n: usize) -> Result<(), ModelError> {
    if s.len() == n {
        Ok(())
    } else {
        Err(ModelError::dimension(what, n, s.len()))
    }
}

/// `Ok` when every value is finite, else [`ModelError::NotFinite`] naming `what`.
fn all_finite(what: &'static str, values: &[f64]) -> Result<(), ModelError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(ModelError::NotFinite { what })
    }
}

/// The raw compiled functions of a model (see `ocp_dsl::kernels` for each kernel's argument
/// groups). Implemented by the Tape interpreter and by generated code.
pub trait Kernels: Send + Sync {
    /// Scratch memory for one thread.
    type Workspace: Send;
    /// Names, sizes and defaults.
    fn info(&self) -> ModelInfo;
    /// A fresh workspace (allocates; create one per thread and reuse it).
    fn workspace(&self) -> Self::Workspace;
    /// ẋ computed by the kernels themselves, when they can (generated mechanical models solve
    /// `M q̈ = b` with fixed-size loops); `None` leaves the assembly to [`CompiledModel`].
    fn xdot(
        &self,
        _x: &[f64],
        _u: &[f64],
        _p: &[f64],
        _xdot: &mut [f64],
        _ws: &mut Self::Workspace,
    ) -> Option<Result<(), ModelError>> {
        None
    }
    /// Whether [`Kernels::xdot_lanes`] is provided.
    fn has_lanes(&self) -> bool {
        false
    }
    /// ẋ of [`LANES`](crate::lanes::LANES) states at once (see [`Model::xdot_lanes`]); `None`
    /// when the kernels have no lane version.
    fn xdot_lanes(
        &self,
        _x: &[Lanes],
        _u: &[Lanes],
        _p: &[Lanes],
        _xdot: &mut [Lanes],
        _ws: &mut Vec<Lanes>,
    ) -> Option<Result<(), ModelError>> {
        None
    }
    /// Runs kernel `kind`: `inputs` and `outputs` are its argument groups in order, each of its
    /// declared length.
    fn run(
        &self,
        kind: KernelKind,
        inputs: &[&[f64]],
        outputs: &mut [&mut [f64]],
        ws: &mut Self::Workspace,
    ) -> Result<(), ModelError>;
}

/// A dynamic model as controllers see it. Matrices are row-major.
pub trait Model: Send + Sync {
    /// Scratch memory for one thread.
    type Workspace: Send;
    /// Names, sizes and defaults.
    fn info(&self) -> &ModelInfo;
    /// A fresh workspace (allocates; create one per thread and reuse it).
    fn workspace(&self) -> Self::Workspace;
    /// ẋ = f(x, u, p).
    fn xdot(
        &self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        xdot: &mut [f64],
        ws: &mut Self::Workspace,
    ) -> Result<(), ModelError>;
    /// Whether [`Model::xdot_lanes`] is provided (generated mechanical models).
    fn has_lanes(&self) -> bool {
        false
    }
    /// ẋ of [`LANES`](crate::lanes::LANES) states at once, one per SIMD lane: `x`, `u`, `p` and
    /// `xdot` hold lane vectors of the usual lengths, `ws` is scratch the model sizes itself.
    /// `None` when the model has no lane kernel; callers then evaluate lane by lane with
    /// [`Model::xdot`]. An error (some lane's mass matrix is not positive definite) does not say
    /// which lane: redo the lanes one by one.
    fn xdot_lanes(
        &self,
        _x: &[Lanes],
        _u: &[Lanes],
        _p: &[Lanes],
        _xdot: &mut [Lanes],
        _ws: &mut Vec<Lanes>,
    ) -> Option<Result<(), ModelError>> {
        None
    }
    /// ẋ, A = ∂f/∂x (`nx × nx`) and B = ∂f/∂u (`nx × nu`).
    #[allow(clippy::too_many_arguments)]
    fn jacobians(
        &self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        xdot: &mut [f64],
        a: &mut [f64],
        b: &mut [f64],
        ws: &mut Self::Workspace,
    ) -> Result<(), ModelError>;
    /// M(q), `dof × dof`.
    fn mass_matrix(&self, q: &[f64], p: &[f64], m: &mut [f64], ws: &mut Self::Workspace) -> Result<(), ModelError>;
    /// C(q, q̇) q̇.
    fn coriolis(
        &self,
        q: &[f64],
        qd: &[f64],
        p: &[f64],
        cqd: &mut [f64],
        ws: &mut Self::Workspace,
    ) -> Result<(), ModelError>;
    /// g(q), the torque that holds the robot.
    fn gravity(&self, q: &[f64], p: &[f64], g: &mut [f64], ws: &mut Self::Workspace) -> Result<(), ModelError>;
    /// q̈ = M⁻¹ (τ − C q̇ − g − D q̇ − K q) at state x and input u.
    fn forward_dynamics(
        &self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        qdd: &mut [f64],
        ws: &mut Self::Workspace,
    ) -> Result<(), ModelError>;
    /// The regressor `Y` (`dof × columns`) and parameter-free part `f₀` of
    /// `M q̈_ref + C q̇_ref + g + D q̇ + K q = Y a + f₀`.
    #[allow(clippy::too_many_arguments)]
    fn regressor(
        &self,
        q: &[f64],
        qd: &[f64],
        qd_ref: &[f64],
        qdd_ref: &[f64],
        p: &[f64],
        y: &mut [f64],
        known: &mut [f64],
        ws: &mut Self::Workspace,
    ) -> Result<(), ModelError>;
}

/// A shared model is a model (controllers and rollout engines can hold the same one).
impl<M: Model + ?Sized> Model for Arc<M> {
    type Workspace = M::Workspace;
    fn info(&self) -> &ModelInfo {
        (**self).info()
    }
    fn workspace(&self) -> Self::Workspace {
        (**self).workspace()
    }
    fn xdot(
        &self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        xdot: &mut [f64],
        ws: &mut Self::Workspace,
    ) -> Result<(), ModelError> {
        (**self).xdot(x, u, p, xdot, ws)
    }
    fn has_lanes(&self) -> bool {
        (**self).has_lanes()
    }
    fn xdot_lanes(
        &self,
        x: &[Lanes],
        u: &[Lanes],
        p: &[Lanes],
        xdot: &mut [Lanes],
        ws: &mut Vec<Lanes>,
    ) -> Option<Result<(), ModelError>> {
        (**self).xdot_lanes(x, u, p, xdot, ws)
    }
    fn jacobians(
        &self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        xdot: &mut [f64],
        a: &mut [f64],
        b: &mut [f64],
        ws: &mut Self::Workspace,
    ) -> Result<(), ModelError> {
        (**self).jacobians(x, u, p, xdot, a, b, ws)
    }
    fn mass_matrix(&self, q: &[f64], p: &[f64], m: &mut [f64], ws: &mut Self::Workspace) -> Result<(), ModelError> {
        (**self).mass_matrix(q, p, m, ws)
    }
    fn coriolis(
        &self,
        q: &[f64],
        qd: &[f64],
        p: &[f64],
        cqd: &mut [f64],
        ws: &mut Self::Workspace,
    ) -> Result<(), ModelError> {
        (**self).coriolis(q, qd, p, cqd, ws)
    }
    fn gravity(&self, q: &[f64], p: &[f64], g: &mut [f64], ws: &mut Self::Workspace) -> Result<(), ModelError> {
        (**self).gravity(q, p, g, ws)
    }
    fn forward_dynamics(
        &self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        qdd: &mut [f64],
        ws: &mut Self::Workspace,
    ) -> Result<(), ModelError> {
        (**self).forward_dynamics(x, u, p, qdd, ws)
    }
    fn regressor(
        &self,
        q: &[f64],
        qd: &[f64],
        qd_ref: &[f64],
        qdd_ref: &[f64],
        p: &[f64],
        y: &mut [f64],
        known: &mut [f64],
        ws: &mut Self::Workspace,
    ) -> Result<(), ModelError> {
        (**self).regressor(q, qd, qd_ref, qdd_ref, p, y, known, ws)
    }
}

/// A [`Model`] built from any [`Kernels`]: the interpreted path is `CompiledModel<TapeKernels>`,
/// a generated model is `CompiledModel<its Kernels type>`.
/// Its results are finite: where a kernel gives NaN or ±∞ (or the arguments are not finite), the
/// call returns [`ModelError::NotFinite`] instead (the lane path, [`Model::xdot_lanes`], is not
/// checked).
#[derive(Clone, Debug)]
pub struct CompiledModel<K> {
    kernels: K,
    info: ModelInfo,
}

/// Scratch of a [`CompiledModel`]: the kernels' own workspace and the buffers of the forward
/// dynamics and Jacobian assembly.
#[derive(Clone, Debug)]
pub struct CompiledWorkspace<W> {
    kernel: W,
    m: Vec<f64>,
    b: Vec<f64>,
    rates: Vec<f64>,
    rx: Vec<f64>,
    ru: Vec<f64>,
    sx: Vec<f64>,
    su: Vec<f64>,
    col: Vec<f64>,
    xp: Vec<f64>,
    fp: Vec<f64>,
    fm: Vec<f64>,
}

impl<K: Kernels> CompiledModel<K> {
    /// Wraps `kernels`.
    pub fn new(kernels: K) -> Self {
        let info = kernels.info();
        CompiledModel { kernels, info }
    }

    /// The wrapped kernels.
    pub fn kernels(&self) -> &K {
        &self.kernels
    }

    fn unsupported(&self, what: &'static str) -> ModelError {
        ModelError::Unsupported { model: self.info.name.clone(), what }
    }

    fn dof(&self, what: &'static str) -> Result<usize, ModelError> {
        self.info.dof.ok_or_else(|| self.unsupported(what))
    }

    fn check_xup(&self, x: &[f64], u: &[f64], p: &[f64]) -> Result<(), ModelError> {
        check_len("x", x, self.info.nx())?;
        check_len("u", u, self.info.nu())?;
        check_len("p", p, self.info.np())
    }

    /// M and b into the workspace, M factored; q̈ left in `ws.b`.
    fn solve_dynamics(
        &self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        ws: &mut CompiledWorkspace<K::Workspace>,
    ) -> Result<usize, ModelError> {
        let n = self.dof("forward dynamics")?;
        let CompiledWorkspace { kernel, m, b, rates, .. } = ws;
        self.kernels.run(KernelKind::DynamicsTerms, &[x, u, p], &mut [m, b, rates], kernel)?;
        cholesky_in_place(m, n).map_err(|e| ModelError::MassMatrixNotPositiveDefinite { pivot: e.pivot })?;
        cholesky_solve(m, n, b);
        Ok(n)
    }

    /// ẋ without the checks of [`Model::xdot`].
    fn xdot_values(
        &self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        xdot: &mut [f64],
        ws: &mut CompiledWorkspace<K::Workspace>,
    ) -> Result<(), ModelError> {
        if self.info.dof.is_none() {
            return self.kernels.run(KernelKind::Xdot, &[x, u, p], &mut [xdot], &mut ws.kernel);
        }
        if let Some(done) = self.kernels.xdot(x, u, p, xdot, &mut ws.kernel) {
            return done;
        }
        let n = self.solve_dynamics(x, u, p, ws)?;
        xdot[..n].copy_from_slice(&x[n..2 * n]);
        xdot[n..2 * n].copy_from_slice(&ws.b);
        xdot[2 * n..].copy_from_slice(&ws.rates);
        Ok(())
    }

    /// ẋ, A and B without the checks of [`Model::jacobians`].
    #[allow(clippy::too_many_arguments)]
    fn jacobian_values(
        &self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        xdot: &mut [f64],
        a: &mut [f64],
        b: &mut [f64],
        ws: &mut CompiledWorkspace<K::Workspace>,
    ) -> Result<(), ModelError> {
        let (nx, nu) = (self.info.nx(), self.info.nu());
        if self.info.dof.is_none() {
            if self.info.has(KernelKind::Jacobians) {
                return self.kernels.run(KernelKind::Jacobians, &[x, u, p], &mut [xdot, a, b], &mut ws.kernel);
            }
            self.xdot(x, u, p, xdot, ws)?;
            return self.numeric_jacobians(x, u, p, a, b, ws);
        }
        if !self.info.has(KernelKind::JacobianTerms) {
            self.xdot(x, u, p, xdot, ws)?;
            return self.numeric_jacobians(x, u, p, a, b, ws);
        }
        // The Cholesky factor of M is needed below: assemble ẋ here, not in the kernels.
        let n = self.solve_dynamics(x, u, p, ws)?;
        xdot[..n].copy_from_slice(&x[n..2 * n]);
        xdot[n..2 * n].copy_from_slice(&ws.b);
        xdot[2 * n..].copy_from_slice(&ws.rates);
        // ws.m holds the Cholesky factor of M and xdot[n..2n] is q̈.
        let CompiledWorkspace { kernel, m, rx, ru, sx, su, col, .. } = ws;
        let qdd = &xdot[n..2 * n];
        self.kernels.run(KernelKind::JacobianTerms, &[x, u, qdd, p], &mut [rx, ru, sx, su], kernel)?;
        a.fill(0.0);
        b.fill(0.0);
        for i in 0..n {
            a[i * nx + n + i] = 1.0;
        }
        // ∂q̈/∂(x, u) = M⁻¹ ∂r/∂(x, u), one column at a time.
        for (width, src, dst) in [(nx, &*rx, &mut *a), (nu, &*ru, &mut *b)] {
            for j in 0..width {
                for i in 0..n {
                    col[i] = src[i * width + j];
                }
                cholesky_solve(m, n, col);
                for i in 0..n {
                    dst[(n + i) * width + j] = col[i];
                }
            }
        }
        let na = nx - 2 * n;
        for i in 0..na {
            a[(2 * n + i) * nx..(2 * n + i + 1) * nx].copy_from_slice(&sx[i * nx..(i + 1) * nx]);
            b[(2 * n + i) * nu..(2 * n + i + 1) * nu].copy_from_slice(&su[i * nu..(i + 1) * nu]);
        }
        Ok(())
    }

    /// Central differences of ẋ, for models whose Jacobian kernel was left out (over budget).
    #[allow(clippy::too_many_arguments)]
    fn numeric_jacobians(
        &self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        a: &mut [f64],
        b: &mut [f64],
        ws: &mut CompiledWorkspace<K::Workspace>,
    ) -> Result<(), ModelError> {
        let (nx, nu) = (self.info.nx(), self.info.nu());
        let mut xp = core::mem::take(&mut ws.xp);
        let mut fp = core::mem::take(&mut ws.fp);
        let mut fm = core::mem::take(&mut ws.fm);
        let result = (|| {
            for j in 0..nx + nu {
                xp.clear();
                xp.extend_from_slice(x);
                xp.extend_from_slice(u);
                let h = float::cbrt(f64::EPSILON) * float::abs(xp[j]).max(1.0);
                let v = xp[j];
                xp[j] = v + h;
                self.xdot(&xp[..nx], &xp[nx..], p, &mut fp, ws)?;
                xp[j] = v - h;
                self.xdot(&xp[..nx], &xp[nx..], p, &mut fm, ws)?;
                for i in 0..nx {
                    let d = (fp[i] - fm[i]) / (2.0 * h);
                    if j < nx {
                        a[i * nx + j] = d;
                    } else {
                        b[i * nu + (j - nx)] = d;
                    }
                }
            }
            Ok(())
        })();
        ws.xp = xp;
        ws.fp = fp;
        ws.fm = fm;
        result
    }
}

impl<K: Kernels> Model for CompiledModel<K> {
    type Workspace = CompiledWorkspace<K::Workspace>;

    fn info(&self) -> &ModelInfo {
        &self.info
    }

    fn workspace(&self) -> Self::Workspace {
        let (nx, nu) = (self.info.nx(), self.info.nu());
        let n = self.info.dof.unwrap_or(0);
        let na = nx.saturating_sub(2 * n);
        CompiledWorkspace {
            kernel: self.kernels.workspace(),
            m: vec![0.0; n * n],
            b: vec![0.0; n],
            rates: vec![0.0; na],
            rx: vec![0.0; n * nx],
            ru: vec![0.0; n * nu],
            sx: vec![0.0; na * nx],
            su: vec![0.0; na * nu],
            col: vec![0.0; n],
            xp: Vec::with_capacity(nx + nu),
            fp: vec![0.0; nx],
            fm: vec![0.0; nx],
        }
    }

    fn has_lanes(&self) -> bool {
        self.kernels.has_lanes()
    }

    fn xdot_lanes(
        &self,
        x: &[Lanes],
        u: &[Lanes],
        p: &[Lanes],
        xdot: &mut [Lanes],
        ws: &mut Vec<Lanes>,
    ) -> Option<Result<(), ModelError>> {
        self.kernels.xdot_lanes(x, u, p, xdot, ws)
    }

    fn xdot(
        &self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        xdot: &mut [f64],
        ws: &mut Self::Workspace,
    ) -> Result<(), ModelError> {
        self.check_xup(x, u, p)?;
        check_len("xdot", xdot, self.info.nx())?;
        self.xdot_values(x, u, p, xdot, ws)?;
        all_finite("ẋ", xdot)
    }

    fn jacobians(
        &self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        xdot: &mut [f64],
        a: &mut [f64],
        b: &mut [f64],
        ws: &mut Self::Workspace,
    ) -> Result<(), ModelError> {
        let (nx, nu) = (self.info.nx(), self.info.nu());
        self.check_xup(x, u, p)?;
        check_len("xdot", xdot, nx)?;
        check_len("a", a, nx * nx)?;
        check_len("b", b, nx * nu)?;
        self.jacobian_values(x, u, p, xdot, a, b, ws)?;
        all_finite("ẋ", xdot)?;
        all_finite("Jacobian A = ∂f/∂x", a)?;
        all_finite("Jacobian B = ∂f/∂u", b)
    }

    fn mass_matrix(&self, q: &[f64], p: &[f64], m: &mut [f64], ws: &mut Self::Workspace) -> Result<(), ModelError> {
        let n = self.dof("mass matrix")?;
        check_len("q", q, n)?;
        check_len("p", p, self.info.np())?;
        check_len("m", m, n * n)?;
        self.kernels.run(KernelKind::MassMatrix, &[q, p], &mut [m], &mut ws.kernel)?;
        all_finite("mass matrix M", m)
    }

    fn coriolis(
        &self,
        q: &[f64],
        qd: &[f64],
        p: &[f64],
        cqd: &mut [f64],
        ws: &mut Self::Workspace,
    ) -> Result<(), ModelError> {
        let n = self.dof("Coriolis vector")?;
        check_len("q", q, n)?;
        check_len("qd", qd, n)?;
        check_len("p", p, self.info.np())?;
        check_len("cqd", cqd, n)?;
        self.kernels.run(KernelKind::Coriolis, &[q, qd, p], &mut [cqd], &mut ws.kernel)?;
        all_finite("Coriolis vector C q̇", cqd)
    }

    fn gravity(&self, q: &[f64], p: &[f64], g: &mut [f64], ws: &mut Self::Workspace) -> Result<(), ModelError> {
        let n = self.dof("gravity vector")?;
        check_len("q", q, n)?;
        check_len("p", p, self.info.np())?;
        check_len("g", g, n)?;
        self.kernels.run(KernelKind::Gravity, &[q, p], &mut [g], &mut ws.kernel)?;
        all_finite("gravity vector g", g)
    }

    fn forward_dynamics(
        &self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        qdd: &mut [f64],
        ws: &mut Self::Workspace,
    ) -> Result<(), ModelError> {
        let n = self.dof("forward dynamics")?;
        self.check_xup(x, u, p)?;
        check_len("qdd", qdd, n)?;
        let mut full = core::mem::take(&mut ws.fp);
        full.resize(self.info.nx(), 0.0);
        let done = match self.kernels.xdot(x, u, p, &mut full, &mut ws.kernel) {
            Some(r) => r.map(|()| qdd.copy_from_slice(&full[n..2 * n])),
            None => self.solve_dynamics(x, u, p, ws).map(|_| qdd.copy_from_slice(&ws.b)),
        };
        ws.fp = full;
        done?;
        all_finite("q̈", qdd)
    }

    fn regressor(
        &self,
        q: &[f64],
        qd: &[f64],
        qd_ref: &[f64],
        qdd_ref: &[f64],
        p: &[f64],
        y: &mut [f64],
        known: &mut [f64],
        ws: &mut Self::Workspace,
    ) -> Result<(), ModelError> {
        let n = self.dof("regressor")?;
        if !self.info.has(KernelKind::Regressor) {
            return Err(self.unsupported("regressor (no adaptive parameters, or not linear in them)"));
        }
        for (what, s) in [("q", q), ("qd", qd), ("qd_ref", qd_ref), ("qdd_ref", qdd_ref)] {
            check_len(what, s, n)?;
        }
        check_len("p", p, self.info.np())?;
        check_len("y", y, n * self.info.regressor_columns.len())?;
        check_len("known", known, n)?;
        self.kernels.run(KernelKind::Regressor, &[q, qd, qd_ref, qdd_ref, p], &mut [y, known], &mut ws.kernel)?;
        all_finite("regressor Y", y)?;
        all_finite("regressor's known part f₀", known)
    }
}
