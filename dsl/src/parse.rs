//! From text to [`ast::File`]: the pest grammar (`ocp.pest`), a Pratt parser for expression
//! precedence, and syntax errors as [`Diagnostic`]s. After a syntax error the parser resumes at
//! the next top-level keyword, so one run reports an error per broken item.

use crate::ast::*;
use crate::diag::Diagnostic;
use pest::iterators::{Pair, Pairs};
use pest::pratt_parser::{Assoc, Op, PrattParser};
use pest::Parser as _;
use std::sync::OnceLock;

mod grammar {
    #![allow(missing_docs)]
    /// The pest parser generated from `ocp.pest`.
    #[derive(pest_derive::Parser)]
    #[grammar = "ocp.pest"]
    pub(super) struct Grammar;
}
use grammar::{Grammar, Rule};

/// Deepest nesting of brackets, and longest chain of operators that nest to the right (`^`,
/// prefix `-`/`not`), that a file may contain. Deeper input gets a diagnostic instead of
/// exhausting the parser's stack.
pub const MAX_NESTING: usize = 256;

/// Finds the first place where nesting exceeds [`MAX_NESTING`], skipping comments.
fn nesting_violation(source: &str) -> Option<(usize, &'static str)> {
    let b = source.as_bytes();
    let (mut depth, mut chain, mut ifs) = (0usize, 0usize, 0usize);
    // Whether the previous token ends an operand (so a following `-` is binary).
    let mut after_operand = false;
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        if c == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
            continue;
        }
        if c == b'/' && b.get(i + 1) == Some(&b'*') {
            let start = i;
            i += 2;
            while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                i += 1;
            }
            if i + 1 >= b.len() {
                return Some((start, "UNCLOSED_COMMENT"));
            }
            i += 2;
            continue;
        }
        match c {
            // `|a|`: opening when no operand precedes it, closing otherwise.
            b'|' if !after_operand => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Some((i, "brackets are nested"));
                }
            }
            b'|' => {
                depth = depth.saturating_sub(1);
            }
            b'(' | b'[' | b'{' => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Some((i, "brackets are nested"));
                }
                after_operand = false;
            }
            b')' | b']' | b'}' => {
                depth = depth.saturating_sub(1);
                after_operand = true;
            }
            b'^' => {
                chain += 1;
                after_operand = false;
            }
            b'-' if !after_operand => chain += 1,
            b'+' | b'-' | b'*' | b'/' | b',' | b';' | b'=' | b'<' | b'>' => {
                chain = 0;
                after_operand = false;
            }
            c if c.is_ascii_whitespace() => {}
            c if c.is_ascii_alphanumeric() || c == b'_' || c == b'.' => {
                let start = i;
                while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_' || b[i] == b'.') {
                    i += 1;
                }
                let word = &b[start..i];
                if word == b"not" {
                    chain += 1;
                    after_operand = false;
                } else if word == b"if" {
                    // `if` nests until its `else`; `else if` chains nest too.
                    ifs += 1;
                    if ifs > MAX_NESTING {
                        return Some((start, "`if` expressions are nested"));
                    }
                    after_operand = false;
                } else if word == b"else" {
                    let rest = &b[i..];
                    let next_word =
                        rest.iter().skip_while(|c| c.is_ascii_whitespace()).take(3).copied().collect::<Vec<u8>>();
                    let else_if = next_word.starts_with(b"if")
                        && !next_word.get(2).is_some_and(|c| c.is_ascii_alphanumeric() || *c == b'_');
                    if !else_if {
                        ifs = ifs.saturating_sub(1);
                    }
                    after_operand = false;
                } else if word == b"then" {
                    after_operand = false;
                } else {
                    if matches!(word, b"model" | b"problem" | b"scenario" | b"const") {
                        ifs = 0;
                    }
                    after_operand = true;
                }
                if chain > MAX_NESTING {
                    return Some((start, "operators are chained"));
                }
                continue;
            }
            _ => after_operand = false,
        }
        if chain > MAX_NESTING {
            return Some((i, "operators are chained"));
        }
        i += 1;
    }
    None
}

/// Parses a whole file. Returns the items that parsed and one diagnostic per syntax error.
pub fn parse_file(source: &str) -> (File, Vec<Diagnostic>) {
    let mut file = File::default();
    let mut diags = Vec::new();
    if let Some((pos, what)) = nesting_violation(source) {
        if what == "UNCLOSED_COMMENT" {
            diags.push(
                Diagnostic::error("unclosed block comment", Span::new(pos, pos + 2), "`/*` without `*/`")
                    .with_help("close the comment with `*/`"),
            );
            return (file, diags);
        }
        let end = pos + source[pos..].chars().next().map_or(0, char::len_utf8);
        diags.push(
            Diagnostic::error(format!("{what} more than {MAX_NESTING} deep"), Span::new(pos, end), "too deep")
                .with_help("split the expression with `let` definitions"),
        );
        return (file, diags);
    }
    let mut start = 0usize;
    // Bounded: every round either finishes or moves `start` forward.
    while start <= source.len() {
        let rest = &source[start..];
        match Grammar::parse(Rule::file, rest) {
            Ok(mut pairs) => {
                let top = pairs.next().expect("file rule");
                for p in top.into_inner() {
                    if p.as_rule() != Rule::EOI {
                        file.items.push(build_item(p, start, source));
                    }
                }
                break;
            }
            Err(e) => {
                let (pos, d) = syntax_error(&e, start, source);
                diags.push(d);
                // Keep the items before the broken one: re-parse the prefix up to the start of
                // the item containing the error.
                let item_start = last_item_start(source, start, pos);
                if item_start > start {
                    if let Ok(mut pairs) = Grammar::parse(Rule::file, &source[start..item_start]) {
                        for p in pairs.next().expect("file rule").into_inner() {
                            if p.as_rule() != Rule::EOI {
                                file.items.push(build_item(p, start, source));
                            }
                        }
                    }
                }
                match next_item_start(source, pos.max(item_start + 1)) {
                    Some(n) => start = n,
                    None => break,
                }
            }
        }
    }
    (file, diags)
}

const ITEM_KEYWORDS: [&str; 4] = ["model", "problem", "scenario", "const"];

fn is_item_start(source: &str, i: usize) -> bool {
    let at_line_start = i == 0 || source[..i].ends_with('\n');
    at_line_start
        && ITEM_KEYWORDS.iter().any(|k| {
            source[i..].starts_with(k) && source[i + k.len()..].chars().next().is_some_and(|c| c.is_whitespace())
        })
}

/// Start (at or after `from`) of the next line that begins with a top-level keyword.
fn next_item_start(source: &str, from: usize) -> Option<usize> {
    let mut i = from.min(source.len());
    while i < source.len() {
        if source.is_char_boundary(i) && is_item_start(source, i) {
            return Some(i);
        }
        i += 1;
    }
    None
}

/// The last item start in `[lo, pos]`, or `lo`.
fn last_item_start(source: &str, lo: usize, pos: usize) -> usize {
    let mut best = lo;
    let mut i = lo;
    while i <= pos.min(source.len().saturating_sub(1)) {
        if source.is_char_boundary(i) && is_item_start(source, i) {
            best = i;
        }
        i += 1;
    }
    best
}

fn rule_name(r: &Rule) -> Option<&'static str> {
    Some(match r {
        Rule::ident => "a name",
        Rule::number => "a number",
        Rule::expr | Rule::primary => "an expression",
        Rule::unit => "a unit",
        Rule::interval => "an interval `[lo, hi]`",
        Rule::props => "`{`",
        Rule::prop => "a `key = value` entry",
        Rule::model => "`model`",
        Rule::problem => "`problem`",
        Rule::scenario => "`scenario`",
        Rule::const_decl => "`const`",
        Rule::EOI => "end of file",
        Rule::op_or | Rule::op_and => "an operator",
        Rule::op_eq | Rule::op_ne | Rule::op_le | Rule::op_ge | Rule::op_lt | Rule::op_gt => "an operator",
        Rule::op_add | Rule::op_sub | Rule::op_mul | Rule::op_div | Rule::op_pow => "an operator",
        Rule::index => "`[`",
        Rule::param_decl => "`param`",
        Rule::state_decl => "`state`",
        Rule::input_decl => "`input`",
        Rule::der_stmt => "`der`",
        Rule::let_stmt => "`let`",
        Rule::gravity_stmt => "`gravity`",
        Rule::chain_block => "`chain`",
        Rule::actuator_decl => "`actuator`",
        Rule::model_for | Rule::chain_for => "`for`",
        Rule::chain_elem => "a chain element (`revolute`, `prismatic`, `fixed`, `continuum`, `rigid`)",
        Rule::horizon_stmt => "`horizon`",
        Rule::step_stmt => "`step`",
        Rule::reference_decl => "`reference`",
        Rule::minimize_stmt => "`minimize`",
        Rule::terminal_stmt => "`terminal`",
        Rule::subject_stmt => "`subject to`",
        Rule::inputs_stmt => "`inputs`",
        Rule::solver_stmt => "`solver`",
        Rule::parameterization => "`full`, `knots(p)` or `hold(p)`",
        Rule::interpolation => "`linear` or `cubic`",
        Rule::duration_stmt => "`duration`",
        Rule::initial_stmt => "`initial`",
        Rule::at_stmt => "`at`",
        Rule::mismatch_stmt => "`mismatch`",
        Rule::disturbance_stmt => "`disturbance`",
        Rule::noise_stmt => "`noise`",
        Rule::rate_stmt => "`control_rate` or `plant_rate`",
        Rule::seed_stmt => "`seed`",
        Rule::kw_adaptive => "`adaptive`",
        Rule::kw_model => "`model`",
        Rule::kw_problem => "`problem`",
        Rule::kw_scenario => "`scenario`",
        Rule::kw_const => "`const`",
        Rule::kw_let => "`let`",
        Rule::kw_param => "`param`",
        Rule::kw_state => "`state`",
        Rule::kw_input => "`input`",
        Rule::kw_der => "`der`",
        Rule::kw_gravity => "`gravity`",
        Rule::kw_chain => "`chain`",
        Rule::kw_actuator => "`actuator`",
        Rule::kw_for => "`for`",
        Rule::kw_in => "`in`",
        Rule::kw_then => "`then`",
        Rule::kw_else => "`else`",
        Rule::kw_knots => "`knots`",
        Rule::kw_hold => "`hold`",
        Rule::kw_horizon => "`horizon`",
        Rule::kw_step => "`step`",
        Rule::kw_reference => "`reference`",
        Rule::kw_minimize => "`minimize`",
        Rule::kw_terminal => "`terminal`",
        Rule::kw_subject => "`subject to`",
        Rule::kw_to => "`to`",
        Rule::kw_inputs => "`inputs`",
        Rule::kw_solver => "`solver`",
        Rule::kw_duration => "`duration`",
        Rule::kw_initial => "`initial`",
        Rule::kw_at => "`at`",
        Rule::kw_mismatch => "`mismatch`",
        Rule::kw_disturbance => "`disturbance`",
        Rule::kw_noise => "`noise`",
        Rule::kw_seed => "`seed`",
        Rule::range_op => "`..`",
        Rule::unit_atom | Rule::unit_name => "a unit",
        _ => return None,
    })
}

fn syntax_error(e: &pest::error::Error<Rule>, offset: usize, source: &str) -> (usize, Diagnostic) {
    use pest::error::{ErrorVariant, InputLocation};
    let pos = match e.location {
        InputLocation::Pos(p) => p + offset,
        InputLocation::Span((a, _)) => a + offset,
    };
    let found = source[pos..].chars().next();
    let word_len: usize =
        source[pos..].chars().take_while(|c| c.is_alphanumeric() || *c == '_').map(char::len_utf8).sum();
    let end = pos + if word_len > 0 { word_len } else { found.map_or(0, |c| c.len_utf8()) };
    let found_text = match found {
        None => "end of file".to_string(),
        Some(c) if c.is_alphanumeric() || c == '_' => {
            let w: String = source[pos..].chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
            format!("`{w}`")
        }
        Some(c) => format!("`{c}`"),
    };
    let mut expected: Vec<&str> = match &e.variant {
        ErrorVariant::ParsingError { positives, .. } => positives.iter().filter_map(rule_name).collect(),
        ErrorVariant::CustomError { .. } => Vec::new(),
    };
    expected.sort_unstable();
    expected.dedup();
    if let Some((at, header)) = missing_item_brace(source, pos) {
        let w: String = source[at..].chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
        let what = match source[at..].chars().next() {
            None => "end of file".to_string(),
            Some(_) if !w.is_empty() => format!("`{w}`"),
            Some(c) => format!("`{c}`"),
        };
        let d = Diagnostic::error(
            format!("expected `{{` after `{header}`, found {what}"),
            Span::new(at, at),
            "expected `{`",
        )
        .with_help(format!("an item's body is written in braces: `{header} {{ … }}`"));
        return (at, d);
    }
    let msg = format!("unexpected {found_text}");
    let label =
        if expected.is_empty() { "not expected here".to_string() } else { format!("expected {}", join_or(&expected)) };
    let mut d = Diagnostic::error(msg, Span::new(pos, end.max(pos)), label);
    let unclosed = unclosed_bracket(source, pos);
    if let Some(h) = syntax_help(source, pos, &expected) {
        d = d.with_help(h);
    } else if let Some((_, c)) = unclosed {
        let close = match c {
            '(' => ')',
            '[' => ']',
            _ => '}',
        };
        d = d.with_help(format!("is a `{close}` missing?"));
    }
    if let Some((at, c)) = unclosed {
        d = d.with_note(Span::new(at, at + 1), format!("this `{c}` is not closed"));
    }
    (pos, d)
}

/// Where an item's header at `pos` (`model NAME`, `problem NAME for MODEL`, `scenario NAME for
/// PROBLEM`), complete in itself, is not followed by `{`: the position after it and the header.
/// (The grammar then fails the whole item, and pest reports its first word.)
fn missing_item_brace(source: &str, pos: usize) -> Option<(usize, String)> {
    let rest = &source[pos..];
    let word =
        |s: &str| -> usize { s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').map(char::len_utf8).sum() };
    let skip_ws = |s: &str| -> usize { s.chars().take_while(|c| c.is_whitespace()).map(char::len_utf8).sum() };
    let kw_len = word(rest);
    let kw = &rest[..kw_len];
    let parts = match kw {
        "model" => 1,
        "problem" | "scenario" => 3,
        _ => return None,
    };
    let mut at = kw_len;
    for i in 0..parts {
        let ws = skip_ws(&rest[at..]);
        if ws == 0 {
            return None;
        }
        at += ws;
        let n = word(&rest[at..]);
        if n == 0 || (i == 1 && &rest[at..at + n] != "for") {
            return None;
        }
        at += n;
    }
    let header = rest[..at].split_whitespace().collect::<Vec<_>>().join(" ");
    at += skip_ws(&rest[at..]);
    (!rest[at..].starts_with('{')).then(|| (pos + at, header))
}

/// The innermost bracket still open at `pos` (skipping comments), with its position.
fn unclosed_bracket(source: &str, pos: usize) -> Option<(usize, char)> {
    let b = source.as_bytes();
    let mut stack: Vec<(usize, char)> = Vec::new();
    let mut i = 0;
    while i < pos.min(b.len()) {
        match b[i] {
            b'/' if b.get(i + 1) == Some(&b'/') => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
                continue;
            }
            b'/' if b.get(i + 1) == Some(&b'*') => {
                i += 2;
                while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                    i += 1;
                }
                i += 2;
                continue;
            }
            c @ (b'(' | b'[' | b'{') => stack.push((i, c as char)),
            b')' | b']' | b'}' => {
                stack.pop();
            }
            _ => {}
        }
        i += 1;
    }
    let (at, c) = stack.last().copied()?;
    let close = match c {
        '(' => ')',
        '[' => ']',
        _ => '}',
    };
    // Only worth a note where the bracket really cannot be closed any more: at the end of the
    // file, at a closing bracket of another kind, or at the next top-level item.
    let next = source[pos..].trim_start().chars().next();
    let missing = match next {
        None => true,
        Some(n @ (')' | ']' | '}')) => n != close,
        _ => is_item_start(source, pos),
    };
    missing.then_some((at, c))
}

fn syntax_help(source: &str, pos: usize, expected: &[&str]) -> Option<String> {
    let rest = &source[pos..];
    let word: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
    let reserved = [
        "model", "problem", "scenario", "param", "state", "input", "der", "let", "const", "for", "in", "if", "then",
        "else", "and", "or", "not", "chain", "actuator", "gravity", "true", "false",
    ];
    if reserved.contains(&word.as_str()) && expected.contains(&"a name") {
        return Some(format!("`{word}` is a reserved word and cannot be used as a name"));
    }
    if rest.starts_with("**") || (rest.starts_with('*') && source[..pos].ends_with('*')) {
        return Some("powers are written `a^b`".into());
    }
    if rest.starts_with('=') && !rest.starts_with("==") {
        return Some("comparisons use `==`; bindings are `name = value` after `let`, `param` or `const`".into());
    }
    if rest.starts_with('}') {
        return Some("a block may be missing a statement or have an unfinished one just before this".into());
    }
    None
}

fn join_or(xs: &[&str]) -> String {
    match xs.len() {
        0 => String::new(),
        1 => xs[0].to_string(),
        _ => format!("{} or {}", xs[..xs.len() - 1].join(", "), xs[xs.len() - 1]),
    }
}

fn pratt() -> &'static PrattParser<Rule> {
    static P: OnceLock<PrattParser<Rule>> = OnceLock::new();
    P.get_or_init(|| {
        PrattParser::new()
            .op(Op::infix(Rule::op_or, Assoc::Left))
            .op(Op::infix(Rule::op_and, Assoc::Left))
            .op(Op::infix(Rule::op_eq, Assoc::Left)
                | Op::infix(Rule::op_ne, Assoc::Left)
                | Op::infix(Rule::op_lt, Assoc::Left)
                | Op::infix(Rule::op_le, Assoc::Left)
                | Op::infix(Rule::op_gt, Assoc::Left)
                | Op::infix(Rule::op_ge, Assoc::Left))
            .op(Op::infix(Rule::op_add, Assoc::Left) | Op::infix(Rule::op_sub, Assoc::Left))
            .op(Op::infix(Rule::op_mul, Assoc::Left) | Op::infix(Rule::op_div, Assoc::Left))
            .op(Op::prefix(Rule::op_neg) | Op::prefix(Rule::op_not))
            .op(Op::infix(Rule::op_pow, Assoc::Right))
            .op(Op::postfix(Rule::index))
    })
}

/// Keyword tokens carry no information once parsed; the builder skips them.
fn is_keyword(r: Rule) -> bool {
    matches!(
        r,
        Rule::kw_model
            | Rule::kw_problem
            | Rule::kw_scenario
            | Rule::kw_const
            | Rule::kw_let
            | Rule::kw_param
            | Rule::kw_state
            | Rule::kw_input
            | Rule::kw_der
            | Rule::kw_gravity
            | Rule::kw_chain
            | Rule::kw_actuator
            | Rule::kw_for
            | Rule::kw_in
            | Rule::kw_if
            | Rule::kw_then
            | Rule::kw_else
            | Rule::kw_knots
            | Rule::kw_hold
            | Rule::kw_horizon
            | Rule::kw_step
            | Rule::kw_reference
            | Rule::kw_minimize
            | Rule::kw_terminal
            | Rule::kw_subject
            | Rule::kw_to
            | Rule::kw_inputs
            | Rule::kw_solver
            | Rule::kw_duration
            | Rule::kw_initial
            | Rule::kw_at
            | Rule::kw_mismatch
            | Rule::kw_disturbance
            | Rule::kw_noise
            | Rule::kw_seed
    )
}

/// Children of a pair without keyword tokens.
type KidPairs<'i> = std::iter::Filter<Pairs<'i, Rule>, fn(&Pair<'i, Rule>) -> bool>;

/// The children of a pair, keywords left out.
trait Kids<'i> {
    fn kids(self) -> KidPairs<'i>;
}

impl<'i> Kids<'i> for Pair<'i, Rule> {
    fn kids(self) -> KidPairs<'i> {
        self.into_inner().filter(|p| !is_keyword(p.as_rule()))
    }
}

struct B<'s> {
    offset: usize,
    /// The whole source, to trim trailing whitespace and comments from spans.
    source: &'s str,
}

impl B<'_> {
    /// The pair's span without the whitespace and comments pest may include at its end.
    fn span(&self, p: &Pair<Rule>) -> Span {
        let s = p.as_span();
        let (start, mut end) = (s.start() + self.offset, s.end() + self.offset);
        loop {
            let text = &self.source[start..end];
            let trimmed = text.trim_end();
            let line_start = trimmed.rfind('\n').map_or(0, |i| i + 1);
            let cut = match trimmed[line_start..].find("//") {
                Some(c) => line_start + c,
                None => trimmed.len(),
            };
            let new_end = start + cut;
            if new_end == end || new_end <= start {
                break;
            }
            end = new_end;
        }
        Span::new(start, end)
    }

    fn ident(&self, p: Pair<Rule>) -> Ident {
        Ident { name: p.as_str().to_string(), span: self.span(&p) }
    }

    fn expr(&self, p: Pair<Rule>) -> Expr {
        debug_assert_eq!(p.as_rule(), Rule::expr);
        self.expr_pairs(p.into_inner())
    }

    fn expr_pairs(&self, pairs: Pairs<Rule>) -> Expr {
        pratt()
            .map_primary(|p| self.primary(p))
            .map_prefix(|op, rhs| {
                let span = self.span(&op).to(rhs.span);
                let u = if op.as_rule() == Rule::op_neg { UnOp::Neg } else { UnOp::Not };
                Expr { kind: ExprKind::Unary(u, Box::new(rhs)), span }
            })
            .map_postfix(|lhs, op| {
                let span = lhs.span.to(self.span(&op));
                let idx: Vec<Expr> = op.kids().map(|e| self.expr(e)).collect();
                Expr { kind: ExprKind::Index(Box::new(lhs), idx), span }
            })
            .map_infix(|lhs, op, rhs| {
                let b = match op.as_rule() {
                    Rule::op_or => BinOp::Or,
                    Rule::op_and => BinOp::And,
                    Rule::op_eq => BinOp::Eq,
                    Rule::op_ne => BinOp::Ne,
                    Rule::op_lt => BinOp::Lt,
                    Rule::op_le => BinOp::Le,
                    Rule::op_gt => BinOp::Gt,
                    Rule::op_ge => BinOp::Ge,
                    Rule::op_add => BinOp::Add,
                    Rule::op_sub => BinOp::Sub,
                    Rule::op_mul => BinOp::Mul,
                    Rule::op_div => BinOp::Div,
                    _ => BinOp::Pow,
                };
                let span = lhs.span.to(rhs.span);
                Expr { kind: ExprKind::Binary(b, Box::new(lhs), Box::new(rhs)), span }
            })
            .parse(pairs)
    }

    fn primary(&self, p: Pair<Rule>) -> Expr {
        let span = self.span(&p);
        let kind = match p.as_rule() {
            Rule::number => ExprKind::Num(p.as_str().parse().unwrap_or(f64::NAN)),
            Rule::boolean => ExprKind::Bool(p.as_str() == "true"),
            Rule::ident => ExprKind::Var(self.ident(p)),
            Rule::expr => return self.expr(p),
            Rule::call => {
                let mut it = p.kids();
                let name = self.ident(it.next().expect("call name"));
                ExprKind::Call(name, it.map(|e| self.expr(e)).collect())
            }
            Rule::matrix => ExprKind::Matrix(p.kids().map(|row| row.kids().map(|e| self.expr(e)).collect()).collect()),
            Rule::norm => ExprKind::Norm(Box::new(self.expr(p.kids().next().expect("norm body")))),
            Rule::if_expr => {
                let mut it = p.kids().map(|e| self.expr(e));
                let (c, a, b) = (it.next(), it.next(), it.next());
                match (c, a, b) {
                    (Some(c), Some(a), Some(b)) => ExprKind::If(Box::new(c), Box::new(a), Box::new(b)),
                    _ => ExprKind::Num(f64::NAN),
                }
            }
            _ => ExprKind::Num(f64::NAN),
        };
        Expr { kind, span }
    }

    fn binding(&self, p: Pair<Rule>) -> Binding {
        let span = self.span(&p);
        let mut it = p.kids();
        let name = self.ident(it.next().expect("binding name"));
        let value = self.expr(it.next().expect("binding value"));
        Binding { name, value, span }
    }

    fn bindings(&self, p: Pair<Rule>) -> Vec<Binding> {
        p.kids().filter(|q| q.as_rule() == Rule::binding).map(|q| self.binding(q)).collect()
    }

    fn unit(&self, p: Pair<Rule>) -> Unit {
        let span = self.span(&p);
        let mut atoms = Vec::new();
        let mut divide = false;
        for q in p.kids() {
            match q.as_rule() {
                Rule::unit_op => divide = q.as_str() == "/",
                Rule::unit_atom => {
                    let mut it = q.kids();
                    let name = it.next().map(|n| n.as_str().to_string()).unwrap_or_default();
                    let exp = it.next().and_then(|e| e.as_str().parse().ok()).unwrap_or(1);
                    atoms.push(UnitAtom { divide, name, exp });
                }
                _ => {}
            }
        }
        Unit { atoms, span }
    }

    fn param_item(&self, p: Pair<Rule>) -> ParamItem {
        let span = self.span(&p);
        let mut it = p.kids();
        let name = self.ident(it.next().expect("param name"));
        let value = self.expr(it.next().expect("param value"));
        let mut unit = None;
        let mut adaptive = None;
        for q in it {
            match q.as_rule() {
                Rule::unit => unit = Some(self.unit(q)),
                Rule::kw_adaptive => adaptive = Some(self.span(&q)),
                _ => {}
            }
        }
        ParamItem { name, value, unit, adaptive, span }
    }

    fn shape(&self, p: Pair<Rule>) -> Expr {
        self.expr(p.kids().next().expect("shape expr"))
    }

    fn interval(&self, p: Pair<Rule>) -> (Expr, Expr) {
        let mut it = p.kids().map(|e| self.expr(e));
        let lo = it.next().expect("interval lo");
        let hi = it.next().expect("interval hi");
        (lo, hi)
    }

    fn range(&self, p: Pair<Rule>) -> (Expr, Expr, bool) {
        let mut it = p.kids();
        let lo = self.expr(it.next().expect("range lo"));
        let inclusive = it.next().is_some_and(|o| o.as_str() == "..=");
        let hi = self.expr(it.next().expect("range hi"));
        (lo, hi, inclusive)
    }

    fn props(&self, p: Pair<Rule>) -> Props {
        let span = self.span(&p);
        let items = p
            .kids()
            .map(|q| {
                let span = self.span(&q);
                let mut it = q.kids();
                let key = self.ident(it.next().expect("prop key"));
                let v = it.next().expect("prop value");
                let value = if v.as_rule() == Rule::word_value {
                    PropValue::Word(v.as_str().to_string(), self.span(&v))
                } else {
                    PropValue::Expr(self.expr(v))
                };
                Prop { key, value, span }
            })
            .collect();
        Props { items, span }
    }

    fn model_stmt(&self, p: Pair<Rule>) -> ModelStmt {
        let span = self.span(&p);
        match p.as_rule() {
            Rule::param_decl => ModelStmt::Param(p.kids().map(|q| self.param_item(q)).collect()),
            Rule::state_decl => ModelStmt::State(
                p.kids()
                    .map(|q| {
                        let span = self.span(&q);
                        let mut it = q.kids();
                        let name = self.ident(it.next().expect("state name"));
                        let shape = it.next().map(|s| self.shape(s));
                        StateItem { name, shape, span }
                    })
                    .collect(),
            ),
            Rule::input_decl => ModelStmt::Input(
                p.kids()
                    .map(|q| {
                        let span = self.span(&q);
                        let mut it = q.kids();
                        let name = self.ident(it.next().expect("input name"));
                        let mut shape = None;
                        let mut bounds = None;
                        for r in it {
                            match r.as_rule() {
                                Rule::shape => shape = Some(self.shape(r)),
                                Rule::interval => bounds = Some(self.interval(r)),
                                _ => {}
                            }
                        }
                        InputItem { name, shape, bounds, span }
                    })
                    .collect(),
            ),
            Rule::der_stmt => ModelStmt::Der(self.der(p)),
            Rule::let_stmt => ModelStmt::Let(self.bindings(p)),
            Rule::const_decl => ModelStmt::Const(self.bindings(p)),
            Rule::gravity_stmt => ModelStmt::Gravity(self.expr(p.kids().next().expect("gravity")), span),
            Rule::chain_block => {
                let mut convention = None;
                let mut items = Vec::new();
                for q in p.kids() {
                    match q.as_rule() {
                        Rule::convention => convention = Some((q.as_str().to_string(), self.span(&q))),
                        _ => items.push(self.chain_item(q)),
                    }
                }
                ModelStmt::Chain(Chain { convention, items, span })
            }
            Rule::actuator_decl => {
                let mut it = p.kids();
                let kind = match it.next().map(|k| k.as_str().to_string()).as_deref() {
                    Some("impedance") => ActuatorKind::Impedance,
                    Some("pressure") => ActuatorKind::Pressure,
                    _ => ActuatorKind::Torque,
                };
                let input = self.ident(it.next().expect("actuator input"));
                let props = it.next().map(|q| self.props(q));
                ModelStmt::Actuator(Actuator { kind, input, props, span })
            }
            Rule::model_for => {
                let mut it = p.kids();
                let var = self.ident(it.next().expect("for var"));
                let (lo, hi, inclusive) = self.range(it.next().expect("for range"));
                let body = it.map(|q| self.model_stmt(q)).collect();
                ModelStmt::For(ForBlock { var, lo, hi, inclusive, body, span })
            }
            _ => ModelStmt::Let(Vec::new()),
        }
    }

    fn der(&self, p: Pair<Rule>) -> Der {
        let span = self.span(&p);
        let mut it = p.kids();
        let mut t = it.next().expect("der target").kids();
        let target = self.ident(t.next().expect("der name"));
        let index = t.next().and_then(|i| i.kids().next()).map(|e| self.expr(e));
        let value = self.expr(it.next().expect("der value"));
        Der { target, index, value, span }
    }

    fn chain_item(&self, p: Pair<Rule>) -> ChainItem {
        let span = self.span(&p);
        match p.as_rule() {
            Rule::chain_for => {
                let mut it = p.kids();
                let var = self.ident(it.next().expect("for var"));
                let (lo, hi, inclusive) = self.range(it.next().expect("for range"));
                let body = it.map(|q| self.chain_item(q)).collect();
                ChainItem::For(ForBlock { var, lo, hi, inclusive, body, span })
            }
            _ => {
                let mut it = p.kids();
                let kind = match it.next().map(|k| k.as_str().to_string()).as_deref() {
                    Some("prismatic") => ElemKind::Prismatic,
                    Some("fixed") => ElemKind::Fixed,
                    Some("continuum") => ElemKind::Continuum,
                    Some("rigid") => ElemKind::Rigid,
                    _ => ElemKind::Revolute,
                };
                let mut name = None;
                let mut props = Props { items: Vec::new(), span };
                for q in it {
                    match q.as_rule() {
                        Rule::ident => name = Some(self.ident(q)),
                        Rule::props => props = self.props(q),
                        _ => {}
                    }
                }
                ChainItem::Elem(ChainElem { kind, name, props, span })
            }
        }
    }

    fn problem_stmt(&self, p: Pair<Rule>) -> ProblemStmt {
        let span = self.span(&p);
        let rule = p.as_rule();
        let mut it = p.kids();
        match rule {
            Rule::horizon_stmt => ProblemStmt::Horizon(self.expr(it.next().expect("horizon")), span),
            Rule::step_stmt => ProblemStmt::Step(self.expr(it.next().expect("step")), span),
            Rule::reference_decl => ProblemStmt::Reference(it.map(|q| self.param_item(q)).collect()),
            Rule::minimize_stmt => ProblemStmt::Minimize(self.expr(it.next().expect("minimize")), span),
            Rule::terminal_stmt => ProblemStmt::Terminal(self.expr(it.next().expect("terminal")), span),
            Rule::subject_stmt => ProblemStmt::Subject(
                it.map(|c| {
                    let span = self.span(&c);
                    let mut ci = c.kids();
                    let expr = self.expr(ci.next().expect("constraint"));
                    let bounds = ci.next().map(|i| self.interval(i));
                    Constraint { expr, bounds, span }
                })
                .collect(),
            ),
            Rule::inputs_stmt => {
                let pz = it.next().expect("parameterization").kids().next().expect("kind");
                let par = match pz.as_rule() {
                    Rule::param_knots => {
                        let mut k = pz.kids();
                        let count = self.expr(k.next().expect("knot count"));
                        let interp = k.next().map(|i| {
                            let s = self.span(&i);
                            (if i.as_str() == "cubic" { Interp::Cubic } else { Interp::Linear }, s)
                        });
                        Parameterization::Knots { count, interp }
                    }
                    Rule::param_hold => Parameterization::Hold(self.expr(pz.kids().next().expect("hold"))),
                    _ => Parameterization::Full,
                };
                ProblemStmt::Inputs(par, span)
            }
            Rule::solver_stmt => {
                let kind = self.ident(it.next().expect("solver kind"));
                let mut args = Vec::new();
                let mut props = None;
                for q in it {
                    match q.as_rule() {
                        Rule::ident => args.push(self.ident(q)),
                        Rule::props => props = Some(self.props(q)),
                        _ => {}
                    }
                }
                ProblemStmt::Solver(SolverSpec { kind, args, props, span })
            }
            Rule::let_stmt => ProblemStmt::Let(it.map(|q| self.binding(q)).collect()),
            Rule::const_decl => ProblemStmt::Const(it.map(|q| self.binding(q)).collect()),
            _ => ProblemStmt::Let(Vec::new()),
        }
    }

    fn scenario_stmt(&self, p: Pair<Rule>) -> ScenarioStmt {
        let span = self.span(&p);
        let rule = p.as_rule();
        let mut it = p.kids();
        match rule {
            Rule::duration_stmt => ScenarioStmt::Duration(self.expr(it.next().expect("duration")), span),
            Rule::initial_stmt => ScenarioStmt::Initial(it.map(|q| self.binding(q)).collect()),
            Rule::at_stmt => {
                let t = self.expr(it.next().expect("time"));
                ScenarioStmt::At(t, it.map(|q| self.binding(q)).collect(), span)
            }
            Rule::mismatch_stmt => ScenarioStmt::Mismatch(
                it.map(|q| {
                    let span = self.span(&q);
                    let mut s = q.kids();
                    let name = self.ident(s.next().expect("scale name"));
                    let factor = self.expr(s.next().expect("scale factor"));
                    Scale { name, factor, span }
                })
                .collect(),
            ),
            Rule::disturbance_stmt => ScenarioStmt::Disturbance(it.map(|q| self.binding(q)).collect()),
            Rule::noise_stmt => ScenarioStmt::Noise(it.map(|q| self.binding(q)).collect()),
            Rule::rate_stmt => {
                let k = it.next().map(|k| k.as_str().to_string()).unwrap_or_default();
                let kind = if k == "plant_rate" { RateKind::Plant } else { RateKind::Control };
                ScenarioStmt::Rate(kind, self.expr(it.next().expect("rate")), span)
            }
            _ => ScenarioStmt::Seed(self.expr(it.next().expect("seed")), span),
        }
    }
}

fn build_item(p: Pair<Rule>, offset: usize, source: &str) -> Item {
    let b = B { offset, source };
    let span = b.span(&p);
    match p.as_rule() {
        Rule::const_decl => Item::Const(b.bindings(p)),
        Rule::model => {
            let mut it = p.kids();
            let name = b.ident(it.next().expect("model name"));
            Item::Model(Model { name, stmts: it.map(|q| b.model_stmt(q)).collect(), span })
        }
        Rule::problem => {
            let mut it = p.kids();
            let name = b.ident(it.next().expect("problem name"));
            let model = b.ident(it.next().expect("problem model"));
            Item::Problem(Problem { name, model, stmts: it.map(|q| b.problem_stmt(q)).collect(), span })
        }
        _ => {
            let mut it = p.kids();
            let name = b.ident(it.next().expect("scenario name"));
            let problem = b.ident(it.next().expect("scenario problem"));
            Item::Scenario(Scenario { name, problem, stmts: it.map(|q| b.scenario_stmt(q)).collect(), span })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn precedence() {
        let (f, d) = parse_file("const a = -x^2 + 3*y[1] / 2 < 4 and not b or c");
        assert!(d.is_empty(), "{d:?}");
        let Item::Const(bs) = &f.items[0] else { panic!() };
        // ((( -(x^2) + ((3*y[1])/2) ) < 4) and (not b)) or c
        let ExprKind::Binary(BinOp::Or, l, _) = &bs[0].value.kind else { panic!("{:?}", bs[0].value) };
        let ExprKind::Binary(BinOp::And, l, r) = &l.kind else { panic!() };
        assert!(matches!(r.kind, ExprKind::Unary(UnOp::Not, _)));
        let ExprKind::Binary(BinOp::Lt, l, _) = &l.kind else { panic!() };
        let ExprKind::Binary(BinOp::Add, l, _) = &l.kind else { panic!() };
        let ExprKind::Unary(UnOp::Neg, l) = &l.kind else { panic!() };
        assert!(matches!(l.kind, ExprKind::Binary(BinOp::Pow, _, _)));
    }

    #[test]
    fn pendulum_parses() {
        let src = "model pendulum {\n  param m = 1.0 kg, l = 1.0 m, b = 0.1, g = 9.81 m/s^2\n  state q, qd\n  input tau in [-1, 1]\n  der q = qd\n  der qd = (tau - b*qd - m*g*l*sin(q)) / (m*l^2)\n}\n";
        let (f, d) = parse_file(src);
        assert!(d.is_empty(), "{d:?}");
        let Item::Model(m) = &f.items[0] else { panic!() };
        assert_eq!(m.stmts.len(), 5);
        let ModelStmt::Param(ps) = &m.stmts[0] else { panic!() };
        assert_eq!(ps.len(), 4);
        assert_eq!(ps[3].unit.as_ref().unwrap().atoms.len(), 2);
    }

    #[test]
    fn errors_resume_at_next_item() {
        let src = "model a {\n  state x\n  der x = * 2\n}\nmodel b {\n  state y\n  der y = 1 +\n}\nmodel c { state z der z = 0 }\n";
        let (f, d) = parse_file(src);
        assert_eq!(d.len(), 2, "{d:?}");
        assert_eq!(f.items.len(), 1);
        assert_eq!(crate::diag::line_column(src, d[0].span.start), (3, 11));
        assert_eq!(crate::diag::line_column(src, d[1].span.start), (8, 1));
    }
}
