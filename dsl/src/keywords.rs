//! The words of the language, declared once on the Rust side: its keywords and the kinds of
//! chain element. The grammar (`ocp.pest`) necessarily spells them too; the test at the end of
//! this file reads the grammar and fails when the two disagree.
//!
//! Everything else derives from these tables: which words are reserved, which begin a top-level
//! item (where the parser resumes after an error), which tokens the AST builder skips, how
//! "expected …" messages name a keyword or the statement it begins, and the lists of element
//! kinds in messages.

use crate::ast::ElemKind;
use crate::grammar::Rule;

/// One keyword: a word the grammar matches as a whole word.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Keyword {
    /// The word as written.
    pub(crate) word: &'static str,
    /// Its own grammar rule (`kw_…`); `None` for the reserved words other rules spell (`and`
    /// and `or` are operators, `not` a prefix, `true` and `false` booleans).
    pub(crate) rule: Option<Rule>,
    /// Never a name (the grammar's `reserved` rule).
    pub(crate) reserved: bool,
    /// Begins a top-level item (the grammar's `item` rule).
    pub(crate) item: bool,
    /// Read by the AST builder (`adaptive` marks a parameter) rather than skipped.
    pub(crate) marker: bool,
    /// The statements it begins, named after it in "expected …" messages.
    pub(crate) begins: &'static [Rule],
    /// How "expected …" messages name it and its statements; `None`: not named (`if`, where
    /// "an expression" is expected and says so).
    pub(crate) shown: Option<&'static str>,
}

impl Keyword {
    /// A keyword with its own rule, named by its word, neither reserved nor an item start.
    const fn new(word: &'static str, rule: Rule) -> Keyword {
        Keyword { word, rule: Some(rule), reserved: false, item: false, marker: false, begins: &[], shown: Some(word) }
    }

    /// A reserved word that other rules spell.
    const fn spelled_elsewhere(word: &'static str) -> Keyword {
        Keyword { word, rule: None, reserved: true, item: false, marker: false, begins: &[], shown: None }
    }

    const fn reserved(self) -> Keyword {
        Keyword { reserved: true, ..self }
    }

    const fn item(self) -> Keyword {
        Keyword { item: true, ..self }
    }

    const fn marker(self) -> Keyword {
        Keyword { marker: true, ..self }
    }

    const fn begins(self, begins: &'static [Rule]) -> Keyword {
        Keyword { begins, ..self }
    }

    const fn shown(self, shown: Option<&'static str>) -> Keyword {
        Keyword { shown, ..self }
    }
}

/// Every keyword of the language.
pub(crate) const KEYWORDS: &[Keyword] = &[
    // Top-level items.
    Keyword::new("model", Rule::kw_model).reserved().item().begins(&[Rule::model]),
    Keyword::new("problem", Rule::kw_problem).reserved().item().begins(&[Rule::problem]),
    Keyword::new("scenario", Rule::kw_scenario).reserved().item().begins(&[Rule::scenario]),
    Keyword::new("const", Rule::kw_const).reserved().item().begins(&[Rule::const_decl]),
    // Model statements.
    Keyword::new("param", Rule::kw_param).reserved().begins(&[Rule::param_decl]),
    Keyword::new("state", Rule::kw_state).reserved().begins(&[Rule::state_decl]),
    Keyword::new("input", Rule::kw_input).reserved().begins(&[Rule::input_decl]),
    Keyword::new("der", Rule::kw_der).reserved().begins(&[Rule::der_stmt]),
    Keyword::new("let", Rule::kw_let).reserved().begins(&[Rule::let_stmt]),
    Keyword::new("gravity", Rule::kw_gravity).reserved().begins(&[Rule::gravity_stmt]),
    Keyword::new("chain", Rule::kw_chain).reserved().begins(&[Rule::chain_block]),
    Keyword::new("actuator", Rule::kw_actuator).reserved().begins(&[Rule::actuator_decl]),
    Keyword::new("for", Rule::kw_for).reserved().begins(&[Rule::model_for, Rule::chain_for]),
    Keyword::new("in", Rule::kw_in).reserved(),
    Keyword::new("adaptive", Rule::kw_adaptive).marker(),
    // Expressions.
    Keyword::new("if", Rule::kw_if).reserved().shown(None),
    Keyword::new("then", Rule::kw_then).reserved(),
    Keyword::new("else", Rule::kw_else).reserved(),
    Keyword::spelled_elsewhere("and"),
    Keyword::spelled_elsewhere("or"),
    Keyword::spelled_elsewhere("not"),
    Keyword::spelled_elsewhere("true"),
    Keyword::spelled_elsewhere("false"),
    // Problem statements.
    Keyword::new("horizon", Rule::kw_horizon).begins(&[Rule::horizon_stmt]),
    Keyword::new("step", Rule::kw_step).begins(&[Rule::step_stmt]),
    Keyword::new("reference", Rule::kw_reference).begins(&[Rule::reference_decl]),
    Keyword::new("minimize", Rule::kw_minimize).begins(&[Rule::minimize_stmt]),
    Keyword::new("terminal", Rule::kw_terminal).begins(&[Rule::terminal_stmt]),
    Keyword::new("subject", Rule::kw_subject).begins(&[Rule::subject_stmt]).shown(Some("subject to")),
    Keyword::new("to", Rule::kw_to),
    Keyword::new("inputs", Rule::kw_inputs).begins(&[Rule::inputs_stmt]),
    Keyword::new("knots", Rule::kw_knots),
    Keyword::new("hold", Rule::kw_hold),
    Keyword::new("solver", Rule::kw_solver).begins(&[Rule::solver_stmt]),
    // Scenario statements.
    Keyword::new("duration", Rule::kw_duration).begins(&[Rule::duration_stmt]),
    Keyword::new("initial", Rule::kw_initial).begins(&[Rule::initial_stmt]),
    Keyword::new("at", Rule::kw_at).begins(&[Rule::at_stmt]),
    Keyword::new("mismatch", Rule::kw_mismatch).begins(&[Rule::mismatch_stmt]),
    Keyword::new("disturbance", Rule::kw_disturbance).begins(&[Rule::disturbance_stmt]),
    Keyword::new("noise", Rule::kw_noise).begins(&[Rule::noise_stmt]),
    Keyword::new("seed", Rule::kw_seed).begins(&[Rule::seed_stmt]),
];

/// Whether `word` is reserved (cannot be a name).
pub(crate) fn is_reserved(word: &str) -> bool {
    KEYWORDS.iter().any(|k| k.reserved && k.word == word)
}

/// The keywords that begin a top-level item.
pub(crate) fn item_keywords() -> impl Iterator<Item = &'static str> {
    KEYWORDS.iter().filter(|k| k.item).map(|k| k.word)
}

/// Whether `rule` is a keyword token that carries nothing once parsed (every `kw_…` rule but
/// the markers).
pub(crate) fn is_skipped_token(rule: Rule) -> bool {
    KEYWORDS.iter().any(|k| k.rule == Some(rule) && !k.marker)
}

/// How "expected …" messages name `rule` when it is a keyword or a statement a keyword begins
/// (`` `subject to` ``); `None` for other rules and for keywords that are not named.
pub(crate) fn expected_name(rule: Rule) -> Option<String> {
    let k = KEYWORDS.iter().find(|k| k.rule == Some(rule) || k.begins.contains(&rule))?;
    k.shown.map(|s| format!("`{s}`"))
}

/// One kind of chain element.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ElemKindWord {
    /// The word that begins the element.
    pub(crate) word: &'static str,
    /// The kind in the AST.
    pub(crate) kind: ElemKind,
    /// Adds coordinates to the chain (a chain needs at least one such element).
    pub(crate) joint: bool,
}

/// Every kind of chain element, in the order messages list them.
pub(crate) const ELEM_KINDS: [ElemKindWord; 5] = [
    ElemKindWord { word: "revolute", kind: ElemKind::Revolute, joint: true },
    ElemKindWord { word: "prismatic", kind: ElemKind::Prismatic, joint: true },
    ElemKindWord { word: "fixed", kind: ElemKind::Fixed, joint: false },
    ElemKindWord { word: "continuum", kind: ElemKind::Continuum, joint: true },
    ElemKindWord { word: "rigid", kind: ElemKind::Rigid, joint: false },
];

/// The element kind written `word`.
pub(crate) fn elem_kind(word: &str) -> Option<ElemKind> {
    ELEM_KINDS.iter().find(|e| e.word == word).map(|e| e.kind)
}

/// The words of the element kinds, in backticks (`` `revolute` ``), the joints only or all.
pub(crate) fn elem_kind_words(joints_only: bool) -> Vec<String> {
    ELEM_KINDS.iter().filter(|e| e.joint || !joints_only).map(|e| format!("`{}`", e.word)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const GRAMMAR: &str = include_str!("ocp.pest");

    /// The grammar without its `//` comments (a `//` in a string literal is kept).
    fn grammar() -> String {
        let mut out = String::new();
        for line in GRAMMAR.lines() {
            let mut in_string = false;
            let mut prev = ' ';
            for (i, c) in line.char_indices() {
                if c == '"' && prev != '\\' {
                    in_string = !in_string;
                }
                if !in_string && line[i..].starts_with("//") {
                    break;
                }
                out.push(c);
                prev = c;
            }
            out.push('\n');
        }
        out
    }

    /// Every rule of the grammar: name and body (the text between its outer braces).
    fn rules() -> Vec<(String, String)> {
        let g = grammar();
        let mut out = Vec::new();
        let mut rest = g.as_str();
        while let Some(eq) = rest.find('=') {
            let name = rest[..eq].split_whitespace().last().unwrap_or("").to_string();
            let after = &rest[eq + 1..];
            let Some(open) = after.find('{') else { break };
            let mut depth = 0;
            let mut end = open;
            let mut in_string = false;
            for (i, c) in after.char_indices().skip(open) {
                match c {
                    '"' => in_string = !in_string,
                    '{' if !in_string => depth += 1,
                    '}' if !in_string => {
                        depth -= 1;
                        if depth == 0 {
                            end = i;
                            break;
                        }
                    }
                    _ => {}
                }
            }
            out.push((name, after[open + 1..end].trim().to_string()));
            rest = &after[end + 1..];
        }
        out
    }

    fn body(rules: &[(String, String)], name: &str) -> String {
        rules.iter().find(|(n, _)| n == name).unwrap_or_else(|| panic!("no rule `{name}` in ocp.pest")).1.clone()
    }

    /// The string literals of a rule body, in order.
    fn literals(body: &str) -> Vec<String> {
        body.split('"').skip(1).step_by(2).map(str::to_string).collect()
    }

    fn sorted(mut v: Vec<String>) -> Vec<String> {
        v.sort();
        v
    }

    #[test]
    fn grammar_and_tables_agree() {
        let rules = rules();
        // Every `kw_…` rule matches its table entry's word as a whole word, and every table
        // entry with a rule names a `kw_…` rule of the grammar.
        let grammar_kw: Vec<String> =
            rules.iter().filter(|(n, _)| n.starts_with("kw_")).map(|(n, _)| n.clone()).collect();
        let table_kw: Vec<String> = KEYWORDS.iter().filter_map(|k| k.rule).map(|r| format!("{r:?}")).collect();
        assert_eq!(sorted(grammar_kw), sorted(table_kw.clone()), "the `kw_` rules of ocp.pest and KEYWORDS");
        for k in KEYWORDS {
            let Some(rule) = k.rule else { continue };
            let name = format!("{rule:?}");
            assert_eq!(name, format!("kw_{}", k.word), "rule of `{}`", k.word);
            let b = body(&rules, &name);
            assert_eq!(literals(&b), [k.word], "{name} = {b}");
            assert!(b.ends_with("!ident_char"), "{name} matches whole words only: {b}");
        }
        // The reserved words.
        let reserved = literals(&body(&rules, "reserved"));
        let table_reserved: Vec<String> = KEYWORDS.iter().filter(|k| k.reserved).map(|k| k.word.to_string()).collect();
        assert_eq!(sorted(reserved), sorted(table_reserved), "the `reserved` rule of ocp.pest and KEYWORDS");
        // The words other rules spell.
        for k in KEYWORDS.iter().filter(|k| k.rule.is_none()) {
            let spelled = ["op_and", "op_or", "op_not", "boolean"]
                .iter()
                .any(|r| literals(&body(&rules, r)).contains(&k.word.to_string()));
            assert!(spelled, "`{}` is spelled by an operator or boolean rule", k.word);
        }
        // The items begin with the item keywords.
        let items: Vec<String> = body(&rules, "item").split('|').map(|s| s.trim().to_string()).collect();
        let mut item_words = Vec::new();
        for it in &items {
            let b = body(&rules, it);
            let first = b.split_whitespace().next().unwrap_or("");
            item_words.push(first.strip_prefix("kw_").unwrap_or(first).to_string());
        }
        assert_eq!(sorted(item_words), sorted(item_keywords().map(str::to_string).collect()), "items: {items:?}");
        // Each statement begins with its keyword.
        for k in KEYWORDS {
            for r in k.begins {
                let name = format!("{r:?}");
                let b = body(&rules, &name);
                assert!(b.starts_with(&format!("kw_{} ", k.word)), "{name} begins with `{}`: {b}", k.word);
            }
        }
        // The chain element kinds.
        let kinds = literals(&body(&rules, "elem_kind"));
        let table: Vec<String> = ELEM_KINDS.iter().map(|e| e.word.to_string()).collect();
        assert_eq!(kinds, table, "the `elem_kind` rule of ocp.pest and ELEM_KINDS");
    }
}
