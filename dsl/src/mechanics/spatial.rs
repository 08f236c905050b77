//! Spatial algebra on CAS expressions: 3-vectors, rotations, relative poses, twists and wrenches
//! (six-vectors ordered linear then angular, in the coordinates of the frame they belong to), and
//! rigid-body inertias about a frame's origin.
//!
//! Conventions: a [`Pose`] is a child frame in its parent's coordinates (`x_parent = R x_child +
//! p`); the twist of a frame is `(v, ω)`, the velocity of its origin and its angular velocity,
//! both in its own coordinates; a wrench `(f, n)` is a force and a moment about the origin of the
//! frame it is expressed in.

use ocp_cas::{Context, ExprId};

/// A 3-vector.
pub type Vec3 = [ExprId; 3];
/// A 3 × 3 matrix, row-major.
pub type Mat3 = [[ExprId; 3]; 3];
/// A twist `(v, ω)` or a wrench `(f, n)`.
pub type Six = [ExprId; 6];

/// `a × b`.
pub fn cross(ctx: &mut Context, a: &Vec3, b: &Vec3) -> Vec3 {
    let f = |c: &mut Context, x: ExprId, y: ExprId, z: ExprId, t: ExprId| {
        let p = c.mul2(x, y);
        let q = c.mul2(z, t);
        c.sub(p, q)
    };
    [f(ctx, a[1], b[2], a[2], b[1]), f(ctx, a[2], b[0], a[0], b[2]), f(ctx, a[0], b[1], a[1], b[0])]
}

/// `a + b`.
pub fn add3(ctx: &mut Context, a: &Vec3, b: &Vec3) -> Vec3 {
    [0, 1, 2].map(|i| ctx.add2(a[i], b[i]))
}

/// `s a`.
pub fn scale3(ctx: &mut Context, s: ExprId, a: &Vec3) -> Vec3 {
    [0, 1, 2].map(|i| ctx.mul2(s, a[i]))
}

/// `a · b`.
pub fn dot3(ctx: &mut Context, a: &Vec3, b: &Vec3) -> ExprId {
    ctx.dot(a, b)
}

/// `m v`.
pub fn matvec(ctx: &mut Context, m: &Mat3, v: &Vec3) -> Vec3 {
    [0, 1, 2].map(|i| ctx.dot(&m[i], v))
}

/// `mᵀ v`.
pub fn tmatvec(ctx: &mut Context, m: &Mat3, v: &Vec3) -> Vec3 {
    [0, 1, 2].map(|i| {
        let col = [m[0][i], m[1][i], m[2][i]];
        ctx.dot(&col, v)
    })
}

/// `a b`.
pub fn matmul(ctx: &mut Context, a: &Mat3, b: &Mat3) -> Mat3 {
    [0, 1, 2].map(|i| {
        [0, 1, 2].map(|j| {
            let t: Vec<ExprId> = (0..3).map(|k| ctx.mul2(a[i][k], b[k][j])).collect();
            ctx.add(&t)
        })
    })
}

/// The identity.
pub fn eye(ctx: &mut Context) -> Mat3 {
    let (z, o) = (ctx.zero(), ctx.one());
    [[o, z, z], [z, o, z], [z, z, o]]
}

/// The rotation by `t` about z (cos and sin snapped at multiples of π/2).
pub fn rot_z(ctx: &mut Context, t: ExprId) -> Mat3 {
    let (c, s) = super::rigid::snapped_cos_sin(ctx, t);
    let (z, o) = (ctx.zero(), ctx.one());
    let ns = ctx.neg(s);
    [[c, ns, z], [s, c, z], [z, z, o]]
}

/// The rotation by `t` about x (cos and sin snapped at multiples of π/2).
pub fn rot_x(ctx: &mut Context, t: ExprId) -> Mat3 {
    let (c, s) = super::rigid::snapped_cos_sin(ctx, t);
    let (z, o) = (ctx.zero(), ctx.one());
    let ns = ctx.neg(s);
    [[o, z, z], [z, c, ns], [z, s, c]]
}

fn split(x: &Six) -> (Vec3, Vec3) {
    ([x[0], x[1], x[2]], [x[3], x[4], x[5]])
}

fn join(a: Vec3, b: Vec3) -> Six {
    [a[0], a[1], a[2], b[0], b[1], b[2]]
}

/// `a + b`.
pub fn add6(ctx: &mut Context, a: &Six, b: &Six) -> Six {
    [0, 1, 2, 3, 4, 5].map(|i| ctx.add2(a[i], b[i]))
}

/// `s a`.
pub fn scale6(ctx: &mut Context, s: ExprId, a: &Six) -> Six {
    [0, 1, 2, 3, 4, 5].map(|i| ctx.mul2(s, a[i]))
}

/// The zero six-vector.
pub fn zero6(ctx: &mut Context) -> Six {
    [ctx.zero(); 6]
}

/// The motion cross product `ad_V ξ = (ω × ξ_v + v × ξ_ω, ω × ξ_ω)`.
pub fn ad(ctx: &mut Context, twist: &Six, xi: &Six) -> Six {
    let (v, w) = split(twist);
    let (xv, xw) = split(xi);
    let a = cross(ctx, &w, &xv);
    let b = cross(ctx, &v, &xw);
    let lin = add3(ctx, &a, &b);
    let ang = cross(ctx, &w, &xw);
    join(lin, ang)
}

/// The rate of change of a momentum `h = (P, L)` carried by a frame of twist `(v, ω)`:
/// `(ω × P, ω × L + v × P)`; the Newton–Euler wrench is `ḣ` plus this.
pub fn momentum_bias(ctx: &mut Context, twist: &Six, h: &Six) -> Six {
    let (v, w) = split(twist);
    let (p, l) = split(h);
    let lin = cross(ctx, &w, &p);
    let a = cross(ctx, &w, &l);
    let b = cross(ctx, &v, &p);
    let ang = add3(ctx, &a, &b);
    join(lin, ang)
}

/// A child frame in its parent's coordinates.
#[derive(Clone, Copy, Debug)]
pub struct Pose {
    /// Rotation of the child in the parent.
    pub r: Mat3,
    /// Position of the child's origin in the parent.
    pub p: Vec3,
}

impl Pose {
    /// The identity pose.
    pub fn identity(ctx: &mut Context) -> Pose {
        let z = ctx.zero();
        Pose { r: eye(ctx), p: [z; 3] }
    }

    /// A translation by `p`.
    pub fn translation(ctx: &mut Context, p: Vec3) -> Pose {
        Pose { r: eye(ctx), p }
    }

    /// The parent frame's twist seen by the child frame rigidly attached to it:
    /// `(Rᵀ (v + ω × p), Rᵀ ω)`.
    pub fn twist_to_child(&self, ctx: &mut Context, twist: &Six) -> Six {
        let (v, w) = split(twist);
        let wp = cross(ctx, &w, &self.p);
        let vp = add3(ctx, &v, &wp);
        let lin = tmatvec(ctx, &self.r, &vp);
        let ang = tmatvec(ctx, &self.r, &w);
        join(lin, ang)
    }

    /// A six-vector's two halves rotated into the parent's axes: `(R a, R b)` (a twist or a
    /// wrench about the child's origin, expressed in the parent's orientation).
    pub fn rotate(&self, ctx: &mut Context, x: &Six) -> Six {
        let (a, b) = split(x);
        join(matvec(ctx, &self.r, &a), matvec(ctx, &self.r, &b))
    }

    /// A wrench about the child's origin in the parent's axes, moved to the parent's origin:
    /// `(f, n + p × f)`.
    pub fn shift_wrench(&self, ctx: &mut Context, wrench: &Six) -> Six {
        let (f, n) = split(wrench);
        let pf = cross(ctx, &self.p, &f);
        let ang = add3(ctx, &n, &pf);
        join(f, ang)
    }

    /// A wrench expressed in the child frame, expressed in the parent: `(R f, R n + p × R f)`.
    pub fn wrench_to_parent(&self, ctx: &mut Context, wrench: &Six) -> Six {
        let rotated = self.rotate(ctx, wrench);
        self.shift_wrench(ctx, &rotated)
    }
}

/// A rigid-body inertia about a frame's origin, in that frame's coordinates: mass, first moment
/// `m c` (c the centre of mass) and rotational inertia about the origin.
#[derive(Clone, Copy, Debug)]
pub struct SpatialInertia {
    /// Mass.
    pub mass: ExprId,
    /// First moment `m c`.
    pub moment: Vec3,
    /// Rotational inertia about the origin (symmetric).
    pub rot: Mat3,
}

impl SpatialInertia {
    /// No mass.
    pub fn zero(ctx: &mut Context) -> SpatialInertia {
        let z = ctx.zero();
        SpatialInertia { mass: z, moment: [z; 3], rot: [[z; 3]; 3] }
    }

    /// A body of mass `m` with centre of mass `com` and inertia `inertia` (row-major) about it.
    pub fn from_body(ctx: &mut Context, m: ExprId, com: &Vec3, inertia: &[ExprId; 9]) -> SpatialInertia {
        let moment = scale3(ctx, m, com);
        let cc = dot3(ctx, com, com);
        let rot = [0, 1, 2].map(|i| {
            [0, 1, 2].map(|j| {
                let ccij = ctx.mul2(com[i], com[j]);
                let shift = if i == j { ctx.sub(cc, ccij) } else { ctx.neg(ccij) };
                let ms = ctx.mul2(m, shift);
                ctx.add2(inertia[i * 3 + j], ms)
            })
        });
        SpatialInertia { mass: m, moment, rot }
    }

    /// `self + o`.
    pub fn add(&self, ctx: &mut Context, o: &SpatialInertia) -> SpatialInertia {
        SpatialInertia {
            mass: ctx.add2(self.mass, o.mass),
            moment: add3(ctx, &self.moment, &o.moment),
            rot: [0, 1, 2].map(|i| [0, 1, 2].map(|j| ctx.add2(self.rot[i][j], o.rot[i][j]))),
        }
    }

    /// The momentum of a twist: `(m v − c × ω, c × v + J ω)`.
    pub fn apply(&self, ctx: &mut Context, twist: &Six) -> Six {
        let (v, w) = split(twist);
        let mv = scale3(ctx, self.mass, &v);
        let cw = cross(ctx, &self.moment, &w);
        let lin = [0, 1, 2].map(|i| ctx.sub(mv[i], cw[i]));
        let cv = cross(ctx, &self.moment, &v);
        let jw = matvec(ctx, &self.rot, &w);
        let ang = add3(ctx, &cv, &jw);
        join(lin, ang)
    }

    /// The same inertia in the axes of the parent of `pose` (still about the child's origin):
    /// `c' = R c`, `J' = R J Rᵀ`.
    pub fn rotate(&self, ctx: &mut Context, pose: &Pose) -> SpatialInertia {
        let moment = matvec(ctx, &pose.r, &self.moment);
        let rj = matmul(ctx, &pose.r, &self.rot);
        let rot = [0, 1, 2].map(|i| {
            [0, 1, 2].map(|j| {
                let t: Vec<ExprId> = (0..3).map(|k| ctx.mul2(rj[i][k], pose.r[j][k])).collect();
                ctx.add(&t)
            })
        });
        SpatialInertia { mass: self.mass, moment, rot }
    }

    /// The same inertia about a point at `−p` (the parent's origin, axes unchanged):
    /// `c' = c + m p`, `J' = J + m (|p|² I − p pᵀ) + 2 (p · c) I − p cᵀ − c pᵀ`.
    pub fn shift(&self, ctx: &mut Context, p: &Vec3) -> SpatialInertia {
        let c = self.moment;
        let mp = scale3(ctx, self.mass, p);
        let moment = add3(ctx, &c, &mp);
        let pp = dot3(ctx, p, p);
        let pc = dot3(ctx, p, &c);
        let two = ctx.int(2);
        let rot = [0, 1, 2].map(|i| {
            [0, 1, 2].map(|j| {
                let pipj = ctx.mul2(p[i], p[j]);
                let a = ctx.mul2(p[i], c[j]);
                let b = ctx.mul2(c[i], p[j]);
                let mut shift = ctx.neg(pipj);
                let ab = ctx.add2(a, b);
                let mut cross_terms = ctx.neg(ab);
                if i == j {
                    shift = ctx.add2(shift, pp);
                    let t = ctx.mul2(two, pc);
                    cross_terms = ctx.add2(cross_terms, t);
                }
                let ms = ctx.mul2(self.mass, shift);
                ctx.add(&[self.rot[i][j], ms, cross_terms])
            })
        });
        SpatialInertia { mass: self.mass, moment, rot }
    }

    /// The same body described about the parent's origin in the parent's coordinates, this
    /// inertia being about the child frame of `pose`: [`SpatialInertia::rotate`], then
    /// [`SpatialInertia::shift`] by `p`.
    pub fn to_parent(&self, ctx: &mut Context, pose: &Pose) -> SpatialInertia {
        let r = self.rotate(ctx, pose);
        r.shift(ctx, &pose.p)
    }
}
