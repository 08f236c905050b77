//! Snapshot tests of the diagnostics `ocp check` prints for malformed files.
//!
//! Each test checks one malformed input: the rendered diagnostics are compared with a snapshot
//! under `tests/snapshots/` (review changes with `INSTA_UPDATE=always cargo test -p ocp-dsl
//! --test diagnostics` and `git diff`), and the (line, column) of the first diagnostic is asserted
//! separately, so the location is checked independently of the snapshot text.

use ocp_dsl::{check_source, diag::render};

/// Checks `source`, asserts that it has an error whose first diagnostic is at `first` (1-based
/// line and column), and snapshots the rendered diagnostics as `name`. Returns the number of
/// errors.
#[track_caller]
fn check(name: &str, source: &str, first: (usize, usize)) -> usize {
    let checked = check_source(source);
    let rendered = render(&format!("{name}.ocp"), source, &checked.diagnostics);
    let errors = checked.diagnostics.iter().filter(|d| d.is_error()).count();
    assert!(errors > 0, "expected an error for `{name}`, got none:\n{source}\n{rendered}");
    assert!(checked.program.is_none(), "a file with errors must not produce a program");
    assert_eq!(checked.diagnostics[0].line_column(source), first, "first diagnostic of `{name}`:\n{rendered}");
    insta::with_settings!({ description => source, omit_expression => true }, {
        insta::assert_snapshot!(name, rendered);
    });
    errors
}

// ---------------------------------------------------------------------------------------------
// Syntax
// ---------------------------------------------------------------------------------------------

#[test]
fn syntax_missing_closing_brace_before_next_item() {
    let src = "model m {\n  state x\n  der x = -x\n\nproblem p for m {\n  horizon 10\n  step 0.1\n}\n";
    check("syntax_missing_closing_brace_before_next_item", src, (5, 1));
}

#[test]
fn syntax_missing_closing_brace_at_end_of_file() {
    let src = "model m {\n  state x\n  der x = -x\n";
    check("syntax_missing_closing_brace_at_end_of_file", src, (4, 1));
}

#[test]
fn syntax_double_star_power() {
    let src = "model m {\n  state x\n  der x = 2 ** x\n}\n";
    check("syntax_double_star_power", src, (3, 14));
}

#[test]
fn syntax_reserved_word_as_name() {
    let src = "model m {\n  param if = 1\n  state x\n  der x = -x\n}\n";
    check("syntax_reserved_word_as_name", src, (2, 9));
}

#[test]
fn syntax_unfinished_expression() {
    let src = "model m {\n  state x\n  der x = 1 +\n}\n";
    check("syntax_unfinished_expression", src, (4, 1));
}

#[test]
fn syntax_unknown_unit() {
    let src = "model m {\n  param l = 3 furlong\n  state x\n  der x = -l*x\n}\n";
    check("syntax_unknown_unit", src, (2, 15));
}

#[test]
fn syntax_units_without_operator() {
    let src = "model m {\n  param I = 0.1 kg m^2\n  state x\n  der x = -I*x\n}\n";
    check("syntax_units_without_operator", src, (2, 20));
}

#[test]
fn syntax_problem_without_for_model() {
    let src = "model m {\n  state x\n  der x = -x\n}\nproblem p {\n  horizon 10\n  step 0.1\n}\n";
    check("syntax_problem_without_for_model", src, (5, 11));
}

#[test]
fn syntax_equals_in_constraint() {
    let src = "model m {\n  state x\n  input u\n  der x = u\n}\nproblem p for m {\n  horizon 10\n  step 0.1\n  subject to x = 1\n}\n";
    check("syntax_equals_in_constraint", src, (9, 16));
}

#[test]
fn syntax_number_with_trailing_dot() {
    let src = "const a = 1.\n";
    check("syntax_number_with_trailing_dot", src, (1, 12));
}

#[test]
fn syntax_misspelled_statement_keyword() {
    let src = "model m {\n  states x\n  der x = -x\n}\n";
    check("syntax_misspelled_statement_keyword", src, (2, 3));
}

#[test]
fn syntax_interval_with_one_bound() {
    let src = "model m {\n  state x\n  input u in [1]\n  der x = u\n}\n";
    check("syntax_interval_with_one_bound", src, (3, 16));
}

#[test]
fn syntax_non_ascii_name() {
    let src = "model m {\n  param μ = 0.3\n  state x\n  der x = -x\n}\n";
    check("syntax_non_ascii_name", src, (2, 9));
}

#[test]
fn syntax_unknown_interpolation() {
    let src = "model m {\n  state x\n  input u\n  der x = u\n}\nproblem p for m {\n  horizon 10\n  step 0.1\n  inputs knots(4, quadratic)\n}\n";
    check("syntax_unknown_interpolation", src, (9, 19));
}

#[test]
fn syntax_unclosed_block_comment() {
    let src = "model m {\n  state x /* the state\n  der x = -x\n}\n";
    check("syntax_unclosed_block_comment", src, (2, 11));
}

#[test]
fn syntax_errors_in_two_items_are_both_reported() {
    let src = "model a {\n  state x\n  der x = * 2\n}\nmodel b {\n  state y\n  der y = (y\n}\n";
    let errors = check("syntax_errors_in_two_items_are_both_reported", src, (3, 11));
    assert_eq!(errors, 2);
}

// ---------------------------------------------------------------------------------------------
// Names and definitions
// ---------------------------------------------------------------------------------------------

#[test]
fn unknown_name_with_suggestion() {
    let src = "model cart {\n  state pos, velocity\n  input f\n  der pos = veloctiy\n  der velocity = f\n}\n";
    check("unknown_name_with_suggestion", src, (4, 13));
}

#[test]
fn duplicate_param() {
    let src = "model m {\n  param k = 1, c = 2\n  param k = 3\n  state x\n  der x = -k*c*x\n}\n";
    check("duplicate_param", src, (3, 9));
}

#[test]
fn builtin_name_redefined() {
    let src = "model m {\n  param sin = 1\n  state x\n  der x = -x\n}\n";
    check("builtin_name_redefined", src, (2, 9));
}

#[test]
fn cycle_in_lets() {
    let src = "model m {\n  state x\n  let a = b + x, b = 2*c, c = a\n  der x = a\n}\n";
    check("cycle_in_lets", src, (3, 31));
}

#[test]
fn cycle_in_consts() {
    let src = "const a = b + 1\nconst b = 2 * a\nmodel m {\n  state x\n  der x = -a*x\n}\n";
    check("cycle_in_consts", src, (2, 15));
}

#[test]
fn cycle_in_param_defaults() {
    let src = "model m {\n  param p = 2*q, q = p + 1\n  state x\n  der x = -p*x\n}\n";
    check("cycle_in_param_defaults", src, (2, 22));
}

#[test]
fn const_refers_to_state() {
    let src = "model m {\n  state x\n  const k = 2*x\n  der x = -k\n}\n";
    check("const_refers_to_state", src, (3, 15));
}

// ---------------------------------------------------------------------------------------------
// Free-form models
// ---------------------------------------------------------------------------------------------

#[test]
fn duplicate_der() {
    let src = "model m {\n  state x, v\n  der x = v\n  der v = -x\n  der x = 2*v\n}\n";
    check("duplicate_der", src, (5, 3));
}

#[test]
fn missing_der() {
    let src = "model m {\n  state x, v\n  der x = v\n}\n";
    check("missing_der", src, (2, 12));
}

#[test]
fn missing_der_for_vector_element() {
    let src = "model m {\n  state x[3]\n  der x[0] = -x[0]\n  der x[2] = -x[2]\n}\n";
    check("missing_der_for_vector_element", src, (2, 9));
}

#[test]
fn der_of_input() {
    let src = "model m {\n  state x\n  input u\n  der x = u\n  der u = 0\n}\n";
    check("der_of_input", src, (5, 7));
}

#[test]
fn input_bounds_reversed() {
    let src = "model m {\n  state x\n  input u in [1, -1]\n  der x = u\n}\n";
    check("input_bounds_reversed", src, (3, 15));
}

// ---------------------------------------------------------------------------------------------
// Shapes and indices
// ---------------------------------------------------------------------------------------------

#[test]
fn shape_mismatch_in_add() {
    let src = "model m {\n  state x[2]\n  let e = x + [1, 2, 3]\n  der x = -x\n}\n";
    check("shape_mismatch_in_add", src, (3, 11));
}

#[test]
fn matrix_product_inner_size_mismatch() {
    let src = "model m {\n  state x[3]\n  let A = [1, 0; 0, 1]\n  der x = A * x\n}\n";
    check("matrix_product_inner_size_mismatch", src, (4, 11));
}

#[test]
fn der_shape_differs_from_state() {
    let src = "model m {\n  state x[2]\n  der x = [1, 2, 3]\n}\n";
    check("der_shape_differs_from_state", src, (3, 11));
}

#[test]
fn index_out_of_range() {
    let src = "model m {\n  state x[2]\n  der x[0] = x[1]\n  der x[1] = -x[2]\n}\n";
    check("index_out_of_range", src, (4, 17));
}

#[test]
fn non_constant_index() {
    let src = "model m {\n  state x[2], k\n  der x[0] = x[k]\n  der x[1] = 0\n  der k = 0\n}\n";
    check("non_constant_index", src, (3, 16));
}

#[test]
fn unknown_function() {
    let src = "model m {\n  state x\n  der x = -sinh(x)\n}\n";
    check("unknown_function", src, (3, 12));
}

// ---------------------------------------------------------------------------------------------
// Mechanical models
// ---------------------------------------------------------------------------------------------

#[test]
fn negative_mass() {
    let src =
        "model arm {\n  input tau\n  chain {\n    revolute { a = 0.3, mass = -1 }\n  }\n  actuator torque(tau)\n}\n";
    check("negative_mass", src, (4, 32));
}

#[test]
fn continuum_height_zero() {
    let src = "model soft {\n  input tau[2]\n  chain {\n    continuum { height = 0, radius = 0.1, mass = 1 }\n  }\n  actuator torque(tau)\n}\n";
    check("continuum_height_zero", src, (4, 26));
}

#[test]
fn unknown_chain_key() {
    let src = "model arm {\n  input tau\n  chain {\n    revolute { lenght = 0.3, mass = 1 }\n  }\n  actuator torque(tau)\n}\n";
    check("unknown_chain_key", src, (4, 16));
}

#[test]
fn state_declared_in_mechanical_model() {
    let src = "model arm {\n  state x\n  input tau\n  chain {\n    revolute { a = 0.3, mass = 1 }\n  }\n  actuator torque(tau)\n}\n";
    check("state_declared_in_mechanical_model", src, (2, 9));
}

#[test]
fn torque_input_of_wrong_length() {
    let src = "model arm {\n  input tau[3]\n  chain {\n    revolute { a = 0.3, mass = 1 }\n    revolute { a = 0.3, mass = 1 }\n  }\n  actuator torque(tau)\n}\n";
    check("torque_input_of_wrong_length", src, (7, 19));
}

// ---------------------------------------------------------------------------------------------
// Problems
// ---------------------------------------------------------------------------------------------

/// A small valid model for the problem tests.
const MODEL: &str = "model m {\n  param k = 1\n  state x\n  input u in [-1, 1]\n  der x = -k*x + u\n}\n";

fn with_model(problem: &str) -> String {
    format!("{MODEL}{problem}")
}

#[test]
fn horizon_zero() {
    let src = with_model("problem p for m {\n  horizon 0\n  step 0.1\n  minimize x^2\n}\n");
    check("horizon_zero", &src, (8, 11));
}

#[test]
fn knots_more_than_horizon() {
    let src = with_model("problem p for m {\n  horizon 5\n  step 0.1\n  minimize x^2\n  inputs knots(6)\n}\n");
    check("knots_more_than_horizon", &src, (11, 16));
}

#[test]
fn cubic_knots_with_one_knot() {
    let src = with_model("problem p for m {\n  horizon 5\n  step 0.1\n  minimize x^2\n  inputs knots(1, cubic)\n}\n");
    check("cubic_knots_with_one_knot", &src, (11, 16));
}

#[test]
fn unknown_model_in_problem() {
    let src = with_model("problem p for n {\n  horizon 5\n  step 0.1\n  minimize x^2\n}\n");
    check("unknown_model_in_problem", &src, (7, 15));
}

#[test]
fn terminal_cost_uses_input() {
    let src = with_model("problem p for m {\n  horizon 5\n  step 0.1\n  minimize x^2\n  terminal x^2 + u^2\n}\n");
    check("terminal_cost_uses_input", &src, (11, 18));
}

#[test]
fn prev_of_state() {
    let src = with_model("problem p for m {\n  horizon 5\n  step 0.1\n  minimize x^2 + (x - prev(x))^2\n}\n");
    check("prev_of_state", &src, (10, 28));
}

#[test]
fn unknown_solver() {
    let src = with_model("problem p for m {\n  horizon 5\n  step 0.1\n  minimize x^2\n  solver qpp\n}\n");
    check("unknown_solver", &src, (11, 10));
}

#[test]
fn parents_not_below_population() {
    let src = with_model(
        "problem p for m {\n  horizon 5\n  step 0.1\n  minimize x^2\n  solver empc { population = 8, parents = 8 }\n}\n",
    );
    check("parents_not_below_population", &src, (11, 43));
}

#[test]
fn constraint_bounds_reversed() {
    let src = with_model("problem p for m {\n  horizon 5\n  step 0.1\n  minimize x^2\n  subject to x in [2, 1]\n}\n");
    check("constraint_bounds_reversed", &src, (11, 20));
}

#[test]
fn constraint_bounds_not_constant() {
    let src = with_model("problem p for m {\n  horizon 5\n  step 0.1\n  minimize x^2\n  subject to u in [-x, 1]\n}\n");
    check("constraint_bounds_not_constant", &src, (11, 21));
}

#[test]
fn step_not_positive() {
    let src = with_model("problem p for m {\n  horizon 5\n  step -0.1\n  minimize x^2\n}\n");
    check("step_not_positive", &src, (9, 8));
}

// ---------------------------------------------------------------------------------------------
// Scenarios
// ---------------------------------------------------------------------------------------------

/// A valid model and problem for the scenario tests (lines 1–13).
fn with_problem(scenario: &str) -> String {
    with_model(&format!(
        "problem p for m {{\n  horizon 5\n  step 0.1\n  reference goal = 1\n  minimize (x - goal)^2\n  solver qp\n}}\n{scenario}"
    ))
}

#[test]
fn unknown_problem_in_scenario() {
    let src = with_problem("scenario s for q {\n  duration 1\n}\n");
    check("unknown_problem_in_scenario", &src, (14, 16));
}

#[test]
fn at_time_outside_duration() {
    let src = with_problem("scenario s for p {\n  duration 2\n  at 3 goal = 0\n}\n");
    check("at_time_outside_duration", &src, (16, 6));
}

#[test]
fn at_name_is_not_a_reference() {
    let src = with_problem("scenario s for p {\n  duration 2\n  at 1 x = 0\n}\n");
    check("at_name_is_not_a_reference", &src, (16, 8));
}

#[test]
fn mismatch_factor_not_positive() {
    let src = with_problem("scenario s for p {\n  duration 2\n  mismatch k *= 0\n}\n");
    check("mismatch_factor_not_positive", &src, (16, 17));
}

#[test]
fn initial_of_unknown_state() {
    let src = with_problem("scenario s for p {\n  duration 2\n  initial y = 1\n}\n");
    check("initial_of_unknown_state", &src, (16, 11));
}

#[test]
fn negative_noise() {
    let src = with_problem("scenario s for p {\n  duration 2\n  noise x = -0.1\n}\n");
    check("negative_noise", &src, (16, 13));
}

#[test]
fn fractional_seed() {
    let src = with_problem("scenario s for p {\n  duration 2\n  seed 1.5\n}\n");
    check("fractional_seed", &src, (16, 8));
}

// ---------------------------------------------------------------------------------------------
// Several errors at once
// ---------------------------------------------------------------------------------------------

#[test]
fn several_errors_in_one_file() {
    let src = "model m {\n  param k = 1, k = 2\n  state x\n  input u in [1, 0]\n  der x = -kk*x + u\n}\n\
               problem p for m {\n  horizon 0\n  step 0.1\n  minimize x^2\n  terminal u^2\n}\n";
    let errors = check("several_errors_in_one_file", src, (2, 16));
    assert!(errors >= 5, "expected at least five errors, got {errors}");
}

// ---------------------------------------------------------------------------------------------
// More structure and settings
// ---------------------------------------------------------------------------------------------

#[test]
fn nesting_too_deep() {
    let src = format!("const a = {}1{}\n", "(".repeat(300), ")".repeat(300));
    check("nesting_too_deep", &src, (1, 267));
}

#[test]
fn duplicate_model() {
    let src = "model m {\n  state x\n  der x = -x\n}\nmodel m {\n  state y\n  der y = -y\n}\n";
    check("duplicate_model", src, (5, 7));
}

#[test]
fn problem_without_horizon_step_and_cost() {
    let src = with_model("problem p for m {\n  inputs full\n}\n");
    let errors = check("problem_without_horizon_step_and_cost", &src, (7, 9));
    assert_eq!(errors, 3);
}

#[test]
fn horizon_given_twice() {
    let src = with_model("problem p for m {\n  horizon 5\n  step 0.1\n  horizon 6\n  minimize x^2\n}\n");
    check("horizon_given_twice", &src, (10, 3));
}

#[test]
fn unknown_solver_setting_with_suggestion() {
    let src =
        with_model("problem p for m {\n  horizon 5\n  step 0.1\n  minimize x^2\n  solver empc { populaton = 8 }\n}\n");
    check("unknown_solver_setting_with_suggestion", &src, (11, 17));
}

#[test]
fn conflicting_qp_options() {
    let src = with_model("problem p for m {\n  horizon 5\n  step 0.1\n  minimize x^2\n  solver qp(dense, sparse)\n}\n");
    check("conflicting_qp_options", &src, (11, 20));
}

#[test]
fn solver_word_setting_not_an_option() {
    let src = with_model(
        "problem p for m {\n  horizon 5\n  step 0.1\n  minimize x^2\n  solver nempc { integrator = rk45 }\n}\n",
    );
    check("solver_word_setting_not_an_option", &src, (11, 31));
}

#[test]
fn vector_cost() {
    let src = with_model("problem p for m {\n  horizon 5\n  step 0.1\n  minimize [x, u]\n}\n");
    check("vector_cost", &src, (10, 12));
}

#[test]
fn adaptive_reference() {
    let src =
        with_model("problem p for m {\n  horizon 5\n  step 0.1\n  reference r = 1 adaptive\n  minimize (x - r)^2\n}\n");
    check("adaptive_reference", &src, (10, 19));
}

#[test]
fn chain_without_actuator() {
    let src = "model arm {\n  input tau\n  chain {\n    revolute { a = 0.3, mass = 1 }\n  }\n}\n";
    check("chain_without_actuator", src, (3, 3));
}

#[test]
fn impedance_without_kd() {
    let src = "model arm {\n  input q_cmd\n  chain {\n    revolute { a = 0.3, mass = 1 }\n  }\n  actuator impedance(q_cmd) { kp = 10 }\n}\n";
    check("impedance_without_kd", src, (6, 3));
}

#[test]
fn pressure_torque_map_of_wrong_shape() {
    let src = "model soft {\n  input p_ref[3]\n  chain {\n    continuum { height = 0.2, radius = 0.05, mass = 0.5 }\n  }\n  actuator pressure(p_ref) { chambers = 3, fill_rate = 10, torque_map = [1, 0, -1] }\n}\n";
    check("pressure_torque_map_of_wrong_shape", src, (6, 73));
}

#[test]
fn schedule_times_decrease() {
    let src = with_problem("scenario s for p {\n  duration 2\n  at 1.5 goal = 0\n  at 0.5 goal = 1\n}\n");
    check("schedule_times_decrease", &src, (17, 6));
}

#[test]
fn disturbance_of_a_state() {
    let src = with_problem("scenario s for p {\n  duration 2\n  disturbance x = 0.1*sin(t)\n}\n");
    check("disturbance_of_a_state", &src, (16, 15));
}

/// Checks `source`, asserts that it has warnings but no error (so it still gives a program), and
/// snapshots the rendered diagnostics as `name`.
#[track_caller]
fn check_warning(name: &str, source: &str, first: (usize, usize)) {
    let checked = check_source(source);
    let rendered = render(&format!("{name}.ocp"), source, &checked.diagnostics);
    assert!(!checked.diagnostics.is_empty(), "expected a warning for `{name}`");
    assert!(checked.diagnostics.iter().all(|d| !d.is_error()), "expected only warnings:\n{rendered}");
    assert!(checked.program.is_some(), "warnings must not prevent a program");
    assert_eq!(checked.diagnostics[0].line_column(source), first, "first diagnostic of `{name}`:\n{rendered}");
    insta::with_settings!({ description => source, omit_expression => true }, {
        insta::assert_snapshot!(name, rendered);
    });
}

#[test]
fn warning_gravity_without_chain() {
    let src = "model m {\n  state x\n  gravity [0, 0, -9.81]\n  der x = -x\n}\n";
    check_warning("warning_gravity_without_chain", src, (3, 3));
}

#[test]
fn warning_negative_damping() {
    let src = "model arm {\n  input tau\n  chain {\n    revolute { a = 0.3, mass = 1, damping = -0.1 }\n  }\n  actuator torque(tau)\n}\n";
    check_warning("warning_negative_damping", src, (4, 45));
}

// ---------------------------------------------------------------------------------------------
// Known bugs (ignored until fixed; run with `cargo test -p ocp-dsl --test diagnostics -- --ignored`)
// ---------------------------------------------------------------------------------------------

/// Keywords written as plain string literals in the grammar (`"const"`, `"model"`, `"state"`,
/// `"der"`, `"let"`, `"for"`, …) match the start of a longer word, so misspellings and glued
/// words are silently read as a keyword and a name.
#[test]
fn keyword_glued_to_a_name_is_an_error() {
    for src in [
        "constant = 1\n",
        "modelfoo {\n  state x\n  der x = -x\n}\n",
        "model m {\n  statex\n  derx = -x\n}\n",
        "model m {\n  state x\n  der x = -x\n}\nproblem p form {\n  horizon 1\n  step 0.1\n}\n",
    ] {
        let checked = check_source(src);
        assert!(checked.diagnostics.iter().any(|d| d.is_error()), "accepted without an error:\n{src}");
    }
}

/// `ms` is listed after `m` in the ordered choice of `unit_name`, so `m` matches first, fails its
/// word-boundary check, and `ms` is never tried.
#[test]
fn millisecond_unit_is_accepted() {
    let src = "model m {\n  param tau = 20 ms\n  state x\n  der x = -x/tau\n}\n";
    let checked = check_source(src);
    assert!(checked.diagnostics.is_empty(), "{}", render("ms.ocp", src, &checked.diagnostics));
}

/// A `let` is evaluated once and its value reused wherever it is used, so the mode check (no
/// inputs in the terminal cost) is skipped when the let was first evaluated elsewhere: a model
/// `let` using an input, or a problem `let` first used by `minimize`, gets into `terminal`.
#[test]
fn terminal_cost_uses_input_through_a_let() {
    for src in [
        "model m {\n  state x\n  input u\n  let power = u*x\n  der x = u\n}\nproblem p for m {\n  horizon 3\n  step 0.1\n  minimize x^2\n  terminal power\n}\n",
        "model m {\n  state x\n  input u\n  der x = u\n}\nproblem p for m {\n  horizon 3\n  step 0.1\n  let du = 2*u\n  minimize x^2 + du^2\n  terminal du\n}\n",
    ] {
        let checked = check_source(src);
        assert!(checked.diagnostics.iter().any(|d| d.is_error()), "accepted an input in the terminal cost:\n{src}");
    }
}

/// An error inside a `for` body is reported once per iteration.
#[test]
fn error_in_loop_body_is_reported_once() {
    let src = "model m {\n  state x[3]\n  for i in 0..3 {\n    der x[i] = y\n  }\n}\n";
    let checked = check_source(src);
    assert_eq!(checked.diagnostics.len(), 1, "{}", render("loop.ocp", src, &checked.diagnostics));
}

/// Spans of statements and declarations include the whitespace and comments after them, so
/// labels stretch over the following lines (see the `duplicate_der` and
/// `state_declared_in_mechanical_model` snapshots).
#[test]
fn spans_end_at_the_last_token() {
    let src = "model m {\n  state x, v\n  der x = v\n  der v = -x\n  der x = 2*v   // again\n}\n";
    let checked = check_source(src);
    let d = &checked.diagnostics[0];
    assert_eq!(&src[d.span.start..d.span.end], "der x = 2*v");
    for (s, _) in &d.secondary {
        assert_eq!(&src[s.start..s.end], "der x = v");
    }
}

// ---------------------------------------------------------------------------------------------
// Values that are not numbers (issue #21: NaN never passes as a number)
// ---------------------------------------------------------------------------------------------

#[test]
fn nan_bound_by_zero_over_zero() {
    let src = "model m {\n  state x\n  input tau in [0/0, 2]\n  der x = -x + tau\n}\n";
    check("nan_bound_by_zero_over_zero", src, (3, 19));
}

#[test]
fn nan_param_default() {
    let src = "model m {\n  param mass = 0/0\n  state x\n  der x = -x / mass\n}\n";
    check("nan_param_default", src, (2, 18));
}

#[test]
fn infinite_const_by_division() {
    let src = "const k = 1/0\nmodel m {\n  state x\n  der x = -k * x\n}\n";
    check("infinite_const_by_division", src, (1, 13));
}

#[test]
fn zero_to_a_negative_power() {
    let src = "model m {\n  param k = 0^(-2)\n  state x\n  der x = -k * x\n}\n";
    check("zero_to_a_negative_power", src, (2, 13));
}

#[test]
fn overflowing_constant_bound() {
    let src = "model m {\n  state x\n  input tau in [-1, exp(1000)]\n  der x = -x + tau\n}\n";
    check("overflowing_constant_bound", src, (3, 21));
}

#[test]
fn scenario_duration_given_twice() {
    let src = with_problem("scenario s for p {\n  duration 5\n  duration 6\n}\n");
    check("scenario_duration_given_twice", &src, (16, 3));
}

/// `ocp plan` refused `knots(1, linear)` that `ocp check` passed (issue #21): the checker says it.
#[test]
fn one_linear_knot_over_several_steps() {
    let src = with_model("problem p for m {\n  horizon 10\n  step 0.1\n  minimize x^2\n  inputs knots(1, linear)\n}\n");
    check("one_linear_knot_over_several_steps", &src, (11, 16));
}

/// `model pendulum` then no `{` said "unexpected `model`, expected … `model` …" (issue #21).
#[test]
fn syntax_model_without_brace() {
    let src = "model pendulum\n  state x\n  der x = -x\n}\n";
    check("syntax_model_without_brace", src, (2, 3));
}
