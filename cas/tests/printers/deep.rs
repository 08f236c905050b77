//! Printing very deep expressions without recursion.

use super::ctx_xyz;
use ocp_cas::parse::parse_sympy;
use ocp_cas::print::{self, Lang};

/// Runs `f` on a thread with a small stack, so that any recursion along the expression depth
/// would overflow.
fn on_small_stack(f: impl FnOnce() + Send + 'static) {
    std::thread::Builder::new().stack_size(256 * 1024).spawn(f).unwrap().join().unwrap();
}

const DEPTH: usize = 10_000;

#[test]
fn ten_thousand_nested_sines_print_in_every_language() {
    on_small_stack(|| {
        let (mut c, [x, _, _]) = ctx_xyz();
        let mut e = x;
        for _ in 0..DEPTH {
            e = c.sin(e);
        }
        let rust = print::rust(&c, e);
        assert!(rust.starts_with("x.sin().sin()") && rust.ends_with(".sin()"));
        assert_eq!(rust.len(), 1 + 6 * DEPTH);
        let cc = print::c(&c, e);
        assert_eq!(cc, format!("{}x{}", "sin(".repeat(DEPTH), ")".repeat(DEPTH)));
        assert_eq!(print::wgsl(&c, e), cc);
        let latex = print::latex(&c, e);
        assert_eq!(latex, format!("{}x{}", "\\sin\\left(".repeat(DEPTH), "\\right)".repeat(DEPTH)));
        let sympy = print::sympy(&c, e);
        assert_eq!(sympy, cc);
        // The reader is iterative too.
        assert_eq!(parse_sympy(&mut c, &sympy).unwrap(), e);
    });
}

#[test]
fn deep_mixed_expressions_print_in_every_language() {
    on_small_stack(|| {
        let (mut c, [x, y, _]) = ctx_xyz();
        let third = c.rational(1, 3);
        let mut e = x;
        for i in 0..DEPTH as i64 {
            let k = c.int(i);
            e = match i % 6 {
                0 => c.sin(e),
                1 => {
                    let p = c.mul2(e, y);
                    c.add2(p, k)
                }
                2 => {
                    let cond = c.lt(y, k);
                    c.select(cond, e, x)
                }
                3 => {
                    let one = c.one();
                    let s = c.add2(e, one);
                    c.pow(s, third)
                }
                4 => c.abs(e),
                _ => {
                    let cond = c.lt(e, k);
                    c.mul2(cond, y)
                }
            };
        }
        for lang in [Lang::Rust, Lang::C, Lang::Wgsl, Lang::Latex, Lang::Sympy] {
            let s = print::print(&c, e, lang);
            assert!(s.len() > 5 * DEPTH, "{lang:?}");
        }
        let text = print::sympy(&c, e);
        assert_eq!(parse_sympy(&mut c, &text).unwrap(), e);
    });
}
