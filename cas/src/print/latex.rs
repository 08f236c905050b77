//! The LaTeX printer; see the [module docs](super) for the conventions.

use super::engine::{expand, float_text, relation, select_chain, Exp, Mode, Out, Parts, Prec, Style, Term};
use super::spelling::{Spelling, LATEX as SPELLING};
use crate::expr::{CmpOp, Context, ExprId, Fn1, Node};
use crate::num::Num;

/// The LaTeX printer.
pub(super) struct Latex;

/// Greek letter names and their LaTeX commands (capitals without a command of their own are
/// the Latin letters they look like).
const GREEK: &[(&str, &str)] = &[
    ("Alpha", "A"),
    ("Beta", "B"),
    ("Chi", "X"),
    ("Delta", "\\Delta"),
    ("Epsilon", "E"),
    ("Eta", "H"),
    ("Gamma", "\\Gamma"),
    ("Iota", "I"),
    ("Kappa", "K"),
    ("Lambda", "\\Lambda"),
    ("Mu", "M"),
    ("Nu", "N"),
    ("Omega", "\\Omega"),
    ("Omicron", "O"),
    ("Phi", "\\Phi"),
    ("Pi", "\\Pi"),
    ("Psi", "\\Psi"),
    ("Rho", "P"),
    ("Sigma", "\\Sigma"),
    ("Tau", "T"),
    ("Theta", "\\Theta"),
    ("Upsilon", "\\Upsilon"),
    ("Xi", "\\Xi"),
    ("Zeta", "Z"),
    ("alpha", "\\alpha"),
    ("beta", "\\beta"),
    ("chi", "\\chi"),
    ("delta", "\\delta"),
    ("epsilon", "\\epsilon"),
    ("eta", "\\eta"),
    ("gamma", "\\gamma"),
    ("iota", "\\iota"),
    ("kappa", "\\kappa"),
    ("lambda", "\\lambda"),
    ("lamda", "\\lambda"),
    ("mu", "\\mu"),
    ("nu", "\\nu"),
    ("omega", "\\omega"),
    ("omicron", "o"),
    ("phi", "\\phi"),
    ("pi", "\\pi"),
    ("psi", "\\psi"),
    ("rho", "\\rho"),
    ("sigma", "\\sigma"),
    ("tau", "\\tau"),
    ("theta", "\\theta"),
    ("upsilon", "\\upsilon"),
    ("varepsilon", "\\varepsilon"),
    ("varphi", "\\varphi"),
    ("varpi", "\\varpi"),
    ("varrho", "\\varrho"),
    ("varsigma", "\\varsigma"),
    ("vartheta", "\\vartheta"),
    ("xi", "\\xi"),
    ("zeta", "\\zeta"),
];

/// A symbol name typeset for LaTeX math mode: the part before the first `_` is the base, the
/// `_`-separated rest a comma-separated subscript (`q_ref_1` → `q_{\mathrm{ref},1}`); a name of
/// letters followed by digits subscripts the digits (`x12` → `x_{12}`); Greek letter names
/// become commands (`theta` → `\theta`, `Omega_z` → `\Omega_{z}`); other multi-letter parts are
/// upright (`vel` → `\mathrm{vel}`). LaTeX special characters are escaped.
pub fn latex_symbol(name: &str) -> String {
    let parts: Vec<&str> = name.split('_').collect();
    if parts.iter().any(|p| p.is_empty()) {
        // Leading, trailing or doubled underscores: no subscript structure to show.
        return format!("\\mathrm{{{}}}", escape(name));
    }
    if parts.len() == 1 {
        let split = name.trim_end_matches(|c: char| c.is_ascii_digit());
        if !split.is_empty() && split.len() < name.len() && split.chars().all(|c| c.is_alphabetic()) {
            return format!("{}_{{{}}}", latex_part(split), &name[split.len()..]);
        }
        return latex_part(name);
    }
    let subs: Vec<String> = parts[1..].iter().map(|p| latex_part(p)).collect();
    format!("{}_{{{}}}", latex_part(parts[0]), subs.join(","))
}

/// One `_`-free part of a name.
fn latex_part(p: &str) -> String {
    if let Ok(i) = GREEK.binary_search_by(|(g, _)| (*g).cmp(p)) {
        return GREEK[i].1.to_string();
    }
    if p.chars().count() == 1 || p.chars().all(|c| c.is_ascii_digit()) {
        escape(p)
    } else {
        format!("\\mathrm{{{}}}", escape(p))
    }
}

/// Escapes LaTeX special characters.
fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '\\' => out.push_str("\\backslash{}"),
            '{' | '}' | '#' | '$' | '%' | '&' | '_' => {
                out.push('\\');
                out.push(ch)
            }
            '~' => out.push_str("\\sim{}"),
            '^' => out.push_str("\\hat{}"),
            c => out.push(c),
        }
    }
    out
}

/// True when the printed factor `t` starts with a digit (so juxtaposition would merge numbers).
fn starts_with_digit(ctx: &Context, t: &Term) -> bool {
    match t {
        Term::Num(_) => true,
        Term::PowNum(b, e) => ctx.as_num(*b).is_some_and(|n| !n.is_negative()) && !is_root(*e),
        Term::Node(id) | Term::MulAbs(id, _) => match ctx.node(*id) {
            Node::Num(_) => true,
            Node::Pow(b, e) => ctx.as_num(*b).is_some_and(|n| !n.is_negative()) && !ctx.as_num(*e).is_some_and(is_root),
            _ => false,
        },
    }
}

/// Exponents printed as roots: `1/q` for `q` in 2..=9.
fn is_root(e: Num) -> bool {
    matches!(e, Num::Rat(r) if r.numer() == 1 && (2..=9).contains(&r.denom()))
}

impl Latex {
    /// Factors juxtaposed, with `\cdot` before a factor that starts with a digit.
    fn juxtapose(&mut self, ctx: &Context, ts: &[Term], mode: Mode, out: &mut Out) {
        if let [t] = ts {
            out.e(*t, Prec::Lowest, mode);
            return;
        }
        for (i, t) in ts.iter().enumerate() {
            if i > 0 {
                out.s(if starts_with_digit(ctx, t) { " \\cdot " } else { " " });
            }
            out.e(*t, Prec::Power, mode);
        }
    }
}

impl Style for Latex {
    fn spelling(&self) -> &'static Spelling {
        &SPELLING
    }

    fn relation_at_top(&self) -> bool {
        true
    }

    fn literal(&mut self, n: Num, _mode: Mode, out: &mut Out) -> Prec {
        match n {
            Num::Rat(r) if r.is_integer() => out.t(r.numer().to_string()),
            Num::Rat(r) => out.t(format!("\\frac{{{}}}{{{}}}", r.numer(), r.denom())),
            Num::Float(x) if !x.is_finite() => out.t(float_text(&SPELLING, x, |_| String::new())),
            Num::Float(x) => {
                let s = format!("{x:?}");
                if let Some((m, e)) = s.split_once('e') {
                    out.t(format!("{m} \\cdot 10^{{{e}}}"));
                    return Prec::Product;
                }
                out.t(s);
            }
        }
        Prec::Atom
    }

    fn product(&mut self, ctx: &Context, parts: Parts, mode: Mode, out: &mut Out) -> Prec {
        let m = mode.num();
        if parts.den.is_empty() {
            if let [t] = parts.num[..] {
                return expand(self, ctx, t, mode, out);
            }
            self.juxtapose(ctx, &parts.num, m, out);
            return Prec::Product;
        }
        out.s("\\frac{");
        if parts.num.is_empty() {
            out.s("1");
        } else {
            self.juxtapose(ctx, &parts.num, m, out);
        }
        out.s("}{");
        self.juxtapose(ctx, &parts.den, m, out);
        out.s("}");
        Prec::Product
    }

    fn power(&mut self, ctx: &Context, base: ExprId, exp: Exp, mode: Mode, out: &mut Out) -> Prec {
        let e = match exp {
            Exp::Num(e) if e == Num::ONE => return expand(self, ctx, Term::Node(base), mode, out),
            Exp::Num(Num::Rat(r)) if is_root(Num::Rat(r)) => {
                if r.denom() == 2 {
                    out.s("\\sqrt{");
                } else {
                    out.t(format!("\\sqrt[{}]{{", r.denom()));
                }
                out.node(base, Prec::Lowest, Mode::ARG);
                out.s("}");
                return Prec::Atom;
            }
            Exp::Num(e) => Term::Num(e),
            Exp::Node(e) => Term::Node(e),
        };
        out.node(base, Prec::Atom, mode.num());
        out.s("^{");
        out.e(e, Prec::Lowest, Mode::ARG);
        out.s("}");
        Prec::Power
    }

    fn custom_fn1(&mut self, _ctx: &Context, f: Fn1, a: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        if f == Fn1::Exp {
            out.s("e^{");
            out.node(a, Prec::Lowest, Mode::ARG);
            out.s("}");
            return Prec::Power;
        }
        debug_assert_eq!(f, Fn1::Abs, "exp and abs are LaTeX's own");
        out.s("\\left|");
        out.node(a, Prec::Lowest, Mode::ARG);
        out.s("\\right|");
        Prec::Atom
    }

    fn custom_stumpff(&mut self, _ctx: &Context, n: u32, s: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        out.t(format!("c_{{{n}}}\\left("));
        out.node(s, Prec::Lowest, Mode::ARG);
        out.s("\\right)");
        Prec::Atom
    }

    fn cmp_number(&mut self, _ctx: &Context, op: CmpOp, a: ExprId, b: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        out.s("\\left[");
        relation(&SPELLING, op, a, b, out);
        out.s("\\right]");
        Prec::Atom
    }

    fn select(&mut self, ctx: &Context, id: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        let (pairs, last) = select_chain(ctx, id);
        out.s("\\begin{cases} ");
        for (c, a) in pairs {
            out.node(a, Prec::Lowest, Mode::ARG);
            out.s(" & \\text{if } ");
            out.node(c, Prec::Lowest, Mode::COND);
            out.s(" \\\\ ");
        }
        out.node(last, Prec::Lowest, Mode::ARG);
        out.s(" & \\text{otherwise} \\end{cases}");
        Prec::Sum
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn greek_table_is_sorted() {
        assert!(GREEK.windows(2).all(|w| w[0].0 < w[1].0));
    }

    #[test]
    fn symbol_names() {
        assert_eq!(latex_symbol("x"), "x");
        assert_eq!(latex_symbol("q_1"), "q_{1}");
        assert_eq!(latex_symbol("x12"), "x_{12}");
        assert_eq!(latex_symbol("theta"), "\\theta");
        assert_eq!(latex_symbol("theta2"), "\\theta_{2}");
        assert_eq!(latex_symbol("Omega_z"), "\\Omega_{z}");
        assert_eq!(latex_symbol("q_ref_1"), "q_{\\mathrm{ref},1}");
        assert_eq!(latex_symbol("vel"), "\\mathrm{vel}");
        assert_eq!(latex_symbol("x_phi"), "x_{\\phi}");
        assert_eq!(latex_symbol("_x"), "\\mathrm{\\_x}");
        assert_eq!(latex_symbol("a#b"), "\\mathrm{a\\#b}");
        assert_eq!(latex_symbol("Alpha"), "A");
    }
}
