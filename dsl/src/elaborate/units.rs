//! Physical units written after parameter and reference values: their scale to SI and their
//! text.

use crate::ast;

/// Scale factor to SI of a written unit.
pub(crate) fn unit_scale(u: &ast::Unit) -> f64 {
    let mut s = 1.0f64;
    for a in &u.atoms {
        let f: f64 = match a.name.as_str() {
            "mm" => 1e-3,
            "cm" => 1e-2,
            "ms" => 1e-3,
            "deg" => std::f64::consts::PI / 180.0,
            "kPa" => 1e3,
            "MPa" => 1e6,
            "bar" => 1e5,
            _ => 1.0,
        };
        let f = f.powi(a.exp);
        s = if a.divide { s / f } else { s * f };
    }
    s
}

/// The unit as text, e.g. `kg*m^2`.
pub(crate) fn unit_text(u: &ast::Unit) -> String {
    let mut out = String::new();
    for (i, a) in u.atoms.iter().enumerate() {
        if i > 0 {
            out.push(if a.divide { '/' } else { '*' });
        }
        out.push_str(&a.name);
        if a.exp != 1 {
            out.push_str(&format!("^{}", a.exp));
        }
    }
    out
}
