//! The abstract syntax tree of a `.ocp` file. Every node carries the byte [`Span`] of its source
//! text so that every later diagnostic can point at it. The AST is exactly what was written: no
//! name resolution, no evaluation (that is [`crate::elaborate`]'s job).

/// A byte range `start..end` in the source text.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Span {
    /// First byte.
    pub start: usize,
    /// One past the last byte.
    pub end: usize,
}

impl Span {
    /// The span `start..end`.
    pub fn new(start: usize, end: usize) -> Span {
        Span { start, end }
    }

    /// The smallest span covering both.
    pub fn to(self, other: Span) -> Span {
        Span { start: self.start.min(other.start), end: self.end.max(other.end) }
    }
}

/// A name as written.
#[derive(Clone, Debug, PartialEq)]
pub struct Ident {
    /// The name.
    pub name: String,
    /// Where it is written.
    pub span: Span,
}

/// Unary operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UnOp {
    /// `-a`
    Neg,
    /// `not a`
    Not,
}

/// Binary operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinOp {
    /// `a + b`
    Add,
    /// `a - b`
    Sub,
    /// `a * b` (scalar, scalar × array, or matrix product)
    Mul,
    /// `a / b`
    Div,
    /// `a ^ b`
    Pow,
    /// `a == b`
    Eq,
    /// `a != b`
    Ne,
    /// `a < b`
    Lt,
    /// `a <= b`
    Le,
    /// `a > b`
    Gt,
    /// `a >= b`
    Ge,
    /// `a and b`
    And,
    /// `a or b`
    Or,
}

impl BinOp {
    /// The operator as written.
    pub fn symbol(self) -> &'static str {
        match self {
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Pow => "^",
            BinOp::Eq => "==",
            BinOp::Ne => "!=",
            BinOp::Lt => "<",
            BinOp::Le => "<=",
            BinOp::Gt => ">",
            BinOp::Ge => ">=",
            BinOp::And => "and",
            BinOp::Or => "or",
        }
    }
}

/// An expression.
#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    /// What kind of expression.
    pub kind: ExprKind,
    /// Its source text.
    pub span: Span,
}

impl Drop for Expr {
    /// Drops without recursion, so a generated expression with 100,000 terms (a left-deep tree)
    /// cannot overflow the stack.
    fn drop(&mut self) {
        fn take_children(k: &mut ExprKind, out: &mut Vec<Expr>) {
            match std::mem::replace(k, ExprKind::Num(0.0)) {
                ExprKind::Num(_) | ExprKind::Bool(_) | ExprKind::Var(_) => {}
                ExprKind::Call(_, args) => out.extend(args),
                ExprKind::Index(b, idx) => {
                    out.push(*b);
                    out.extend(idx);
                }
                ExprKind::Unary(_, a) | ExprKind::Norm(a) => out.push(*a),
                ExprKind::Binary(_, a, b) => {
                    out.push(*a);
                    out.push(*b);
                }
                ExprKind::If(c, a, b) => {
                    out.push(*c);
                    out.push(*a);
                    out.push(*b);
                }
                ExprKind::Matrix(rows) => out.extend(rows.into_iter().flatten()),
            }
        }
        if matches!(self.kind, ExprKind::Num(_) | ExprKind::Bool(_) | ExprKind::Var(_)) {
            return;
        }
        let mut stack = Vec::new();
        take_children(&mut self.kind, &mut stack);
        while let Some(mut e) = stack.pop() {
            take_children(&mut e.kind, &mut stack);
        }
    }
}

/// Expression kinds.
#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    /// A number literal.
    Num(f64),
    /// `true` or `false`.
    Bool(bool),
    /// A name.
    Var(Ident),
    /// `f(a, b, …)`.
    Call(Ident, Vec<Expr>),
    /// `a[i]` or `a[i, j]`.
    Index(Box<Expr>, Vec<Expr>),
    /// Unary operation.
    Unary(UnOp, Box<Expr>),
    /// Binary operation.
    Binary(BinOp, Box<Expr>, Box<Expr>),
    /// `if c then a else b`.
    If(Box<Expr>, Box<Expr>, Box<Expr>),
    /// `[a, b; c, d]` (rows separated by `;`), `[a, b, c]` (one row: a vector), `[[…], […]]`.
    Matrix(Vec<Vec<Expr>>),
    /// `|a|`: absolute value of a scalar, Euclidean norm of a vector.
    Norm(Box<Expr>),
}

/// `name = value`.
#[derive(Clone, Debug, PartialEq)]
pub struct Binding {
    /// The bound name.
    pub name: Ident,
    /// The value.
    pub value: Expr,
    /// The whole binding.
    pub span: Span,
}

/// One factor of a unit: `name^exp`, multiplied or divided in.
#[derive(Clone, Debug, PartialEq)]
pub struct UnitAtom {
    /// `true` when it divides (`/ s`).
    pub divide: bool,
    /// Unit name (`kg`, `m`, `deg`, …).
    pub name: String,
    /// Exponent (1 when not written).
    pub exp: i32,
}

/// A physical unit such as `kg*m^2` or `m/s^2`.
#[derive(Clone, Debug, PartialEq)]
pub struct Unit {
    /// Factors in order.
    pub atoms: Vec<UnitAtom>,
    /// Where it is written.
    pub span: Span,
}

/// `name = value [unit] [adaptive]` in a `param` or `reference` declaration.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamItem {
    /// Parameter name.
    pub name: Ident,
    /// Default value (a constant expression; may be a vector or matrix).
    pub value: Expr,
    /// Optional unit.
    pub unit: Option<Unit>,
    /// `adaptive`: the parameter is a column of the regressor (adaptive control).
    pub adaptive: Option<Span>,
    /// The whole item.
    pub span: Span,
}

/// `for i in lo..hi { body }`.
#[derive(Clone, Debug, PartialEq)]
pub struct ForBlock<T> {
    /// Loop variable.
    pub var: Ident,
    /// First value.
    pub lo: Expr,
    /// Last value (excluded unless `inclusive`).
    pub hi: Expr,
    /// `..=` rather than `..`.
    pub inclusive: bool,
    /// Statements repeated for each value.
    pub body: Vec<T>,
    /// The whole loop.
    pub span: Span,
}

/// A whole `.ocp` file.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct File {
    /// Top-level items in order.
    pub items: Vec<Item>,
}

/// Top-level items.
#[derive(Clone, Debug, PartialEq)]
pub enum Item {
    /// `const a = 1, b = 2`.
    Const(Vec<Binding>),
    /// A model.
    Model(Model),
    /// A problem.
    Problem(Problem),
    /// A scenario.
    Scenario(Scenario),
}

/// `model NAME { … }`.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// Model name.
    pub name: Ident,
    /// Body.
    pub stmts: Vec<ModelStmt>,
    /// The whole block.
    pub span: Span,
}

/// `name` or `name[n]` in a `state` declaration.
#[derive(Clone, Debug, PartialEq)]
pub struct StateItem {
    /// Name.
    pub name: Ident,
    /// Length, for a vector.
    pub shape: Option<Expr>,
    /// The whole item.
    pub span: Span,
}

/// `name[n] in [lo, hi]` in an `input` declaration.
#[derive(Clone, Debug, PartialEq)]
pub struct InputItem {
    /// Name.
    pub name: Ident,
    /// Length, for a vector.
    pub shape: Option<Expr>,
    /// Bounds.
    pub bounds: Option<(Expr, Expr)>,
    /// The whole item.
    pub span: Span,
}

/// `der x = e` or `der x[i] = e`.
#[derive(Clone, Debug, PartialEq)]
pub struct Der {
    /// The state.
    pub target: Ident,
    /// Index into a vector state.
    pub index: Option<Expr>,
    /// Right-hand side.
    pub value: Expr,
    /// The whole statement.
    pub span: Span,
}

/// Statements of a model body.
#[derive(Clone, Debug, PartialEq)]
pub enum ModelStmt {
    /// `param …`.
    Param(Vec<ParamItem>),
    /// `state …`.
    State(Vec<StateItem>),
    /// `input …`.
    Input(Vec<InputItem>),
    /// `der …`.
    Der(Der),
    /// `let …`.
    Let(Vec<Binding>),
    /// `const …`.
    Const(Vec<Binding>),
    /// `gravity [gx, gy, gz]`.
    Gravity(Expr, Span),
    /// `chain { … }`.
    Chain(Chain),
    /// `actuator kind(input) { … }`.
    Actuator(Actuator),
    /// `for i in a..b { der …; let … }`.
    For(ForBlock<ModelStmt>),
}

/// `chain [standard|modified] { … }`.
#[derive(Clone, Debug, PartialEq)]
pub struct Chain {
    /// DH convention as written (default: standard).
    pub convention: Option<(String, Span)>,
    /// Elements from base to tip.
    pub items: Vec<ChainItem>,
    /// The whole block.
    pub span: Span,
}

/// One entry of a chain.
#[derive(Clone, Debug, PartialEq)]
pub enum ChainItem {
    /// A joint or body.
    Elem(ChainElem),
    /// A loop generating elements.
    For(ForBlock<ChainItem>),
}

/// Kinds of chain elements.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ElemKind {
    /// Revolute joint with a DH row.
    Revolute,
    /// Prismatic joint with a DH row.
    Prismatic,
    /// Fixed DH transform with a body.
    Fixed,
    /// Constant-curvature continuum joint (chapter 3): two coordinates (u, v).
    Continuum,
    /// Rigid link between continuum joints (translation along the local z axis).
    Rigid,
}

/// `revolute [name] { a = …, alpha = …, … }`.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainElem {
    /// Kind.
    pub kind: ElemKind,
    /// Optional name.
    pub name: Option<Ident>,
    /// Properties.
    pub props: Props,
    /// The whole element.
    pub span: Span,
}

/// A `{ key = value, … }` block.
#[derive(Clone, Debug, PartialEq)]
pub struct Props {
    /// Entries in order.
    pub items: Vec<Prop>,
    /// The braces.
    pub span: Span,
}

/// `key = value`.
#[derive(Clone, Debug, PartialEq)]
pub struct Prop {
    /// Key.
    pub key: Ident,
    /// Value.
    pub value: PropValue,
    /// The whole entry.
    pub span: Span,
}

/// A property value: a keyword or an expression.
#[derive(Clone, Debug, PartialEq)]
pub enum PropValue {
    /// `standard`, `revolute`, `linear`, …
    Word(String, Span),
    /// Anything else.
    Expr(Expr),
}

impl PropValue {
    /// Where the value is written.
    pub fn span(&self) -> Span {
        match self {
            PropValue::Word(_, s) => *s,
            PropValue::Expr(e) => e.span,
        }
    }
}

/// Actuator kinds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActuatorKind {
    /// Joint torques are the inputs.
    Torque,
    /// Joint impedance `Kp (q_cmd − q) − Kd q̇` (App. A, eq. A.3): inputs are commanded positions.
    Impedance,
    /// First-order pressure dynamics `ṗ = α (p_ref − p)`, torque `K_prs p` (eqs. 4.1–4.2).
    Pressure,
}

/// `actuator kind(input) { … }`.
#[derive(Clone, Debug, PartialEq)]
pub struct Actuator {
    /// Kind.
    pub kind: ActuatorKind,
    /// The model input it consumes.
    pub input: Ident,
    /// Settings.
    pub props: Option<Props>,
    /// The whole declaration.
    pub span: Span,
}

/// `problem NAME for MODEL { … }`.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    /// Problem name.
    pub name: Ident,
    /// The model it controls.
    pub model: Ident,
    /// Body.
    pub stmts: Vec<ProblemStmt>,
    /// The whole block.
    pub span: Span,
}

/// `expr` or `expr in [lo, hi]` after `subject to`.
#[derive(Clone, Debug, PartialEq)]
pub struct Constraint {
    /// Constrained expression (a comparison when there are no bounds).
    pub expr: Expr,
    /// Bounds.
    pub bounds: Option<(Expr, Expr)>,
    /// The whole constraint.
    pub span: Span,
}

/// Knot interpolation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interp {
    /// Piecewise linear between knots (eq. 5.19).
    Linear,
    /// Cubic spline through the knots (App. A).
    Cubic,
}

/// Input parameterization over the horizon.
#[derive(Clone, Debug, PartialEq)]
pub enum Parameterization {
    /// One free input per step.
    Full,
    /// `knots(p, linear|cubic)`.
    Knots {
        /// Number of knots.
        count: Expr,
        /// Interpolation (default linear).
        interp: Option<(Interp, Span)>,
    },
    /// `hold(p)`: move blocking into p blocks.
    Hold(Expr),
}

/// `solver kind(arg, …) { … }`.
#[derive(Clone, Debug, PartialEq)]
pub struct SolverSpec {
    /// `qp`, `empc`, `nempc`, `mppi`, `ddp`.
    pub kind: Ident,
    /// Positional words such as `dense`, `clarabel`.
    pub args: Vec<Ident>,
    /// Settings.
    pub props: Option<Props>,
    /// The whole statement.
    pub span: Span,
}

/// Statements of a problem body.
#[derive(Clone, Debug, PartialEq)]
pub enum ProblemStmt {
    /// `horizon T`.
    Horizon(Expr, Span),
    /// `step dt`.
    Step(Expr, Span),
    /// `reference name = default, …`.
    Reference(Vec<ParamItem>),
    /// `minimize stage_cost`.
    Minimize(Expr, Span),
    /// `terminal cost`.
    Terminal(Expr, Span),
    /// `subject to …`.
    Subject(Vec<Constraint>),
    /// `inputs …`.
    Inputs(Parameterization, Span),
    /// `solver …`.
    Solver(SolverSpec),
    /// `let …`.
    Let(Vec<Binding>),
    /// `const …`.
    Const(Vec<Binding>),
}

/// `name *= factor` in `mismatch`.
#[derive(Clone, Debug, PartialEq)]
pub struct Scale {
    /// Parameter name.
    pub name: Ident,
    /// Multiplier.
    pub factor: Expr,
    /// The whole entry.
    pub span: Span,
}

/// Which rate a `*_rate` statement sets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RateKind {
    /// Controller rate in Hz.
    Control,
    /// Plant integration rate in Hz.
    Plant,
}

/// `scenario NAME for PROBLEM { … }`.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// Scenario name.
    pub name: Ident,
    /// The problem it runs.
    pub problem: Ident,
    /// Body.
    pub stmts: Vec<ScenarioStmt>,
    /// The whole block.
    pub span: Span,
}

/// Statements of a scenario body.
#[derive(Clone, Debug, PartialEq)]
pub enum ScenarioStmt {
    /// `duration seconds`.
    Duration(Expr, Span),
    /// `initial q = …, qd = …`.
    Initial(Vec<Binding>),
    /// `at t  reference = value, …` (a goal schedule entry).
    At(Expr, Vec<Binding>, Span),
    /// `mismatch m *= 1.2, …`.
    Mismatch(Vec<Scale>),
    /// `disturbance input = value, …` (added to the named model input; may depend on time `t`).
    Disturbance(Vec<Binding>),
    /// `noise state = std, …` (measurement noise).
    Noise(Vec<Binding>),
    /// `control_rate hz` / `plant_rate hz`.
    Rate(RateKind, Expr, Span),
    /// `seed n`.
    Seed(Expr, Span),
}
