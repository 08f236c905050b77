//! The scalar runtime: `f64` views, lanes value by value, the CAS's semantics, angle wrapping.

use ocp_runtime::real::*;

/// `IS_F64` and the `f64` views agree: `Some` (the same array) for `f64` only.
fn views_agree<R: Real>(x: &mut [R; 3]) -> bool {
    let shared = R::as_f64s(x).map(|v| v.as_ptr() as usize);
    let mutable = R::as_f64s_mut(x).map(|v| v.as_ptr() as usize);
    R::IS_F64 == shared.is_some() && shared == mutable && shared.is_none_or(|p| p == x.as_ptr() as usize)
}

#[test]
fn only_f64_has_f64_views() {
    const { assert!(f64::IS_F64 && !f32::IS_F64 && !ocp_runtime::lanes::Lanes::IS_F64) };
    assert!(views_agree(&mut [1.0f64, 2.0, 3.0]));
    assert!(views_agree(&mut [1.0f32, 2.0, 3.0]));
    assert!(views_agree(&mut [ocp_runtime::lanes::Lanes::splat(1.0); 3]));
    assert_eq!(f64::as_f64s(&[1.0, 2.0]), Some(&[1.0, 2.0]));
}

#[test]
fn lanes_round_trip_value_by_value() {
    use ocp_runtime::lanes::Lanes;
    let x = [Lanes([1.0, 2.0, 3.0, 4.0]), Lanes([-1.0, -2.0, -3.0, -4.0])];
    assert_eq!(lane(&x, 2), [3.0, -3.0]);
    assert!(lane(&x, 4).iter().all(|v| v.is_nan()));
    let mut y = [Lanes::ZERO; 2];
    for l in 0..Lanes::WIDTH {
        set_lane(&mut y, l, &lane(&x, l));
    }
    assert_eq!(y.map(|v| v.0), x.map(|v| v.0));
    assert_eq!(lane(&[1.5f32, 2.0], 0), [1.5, 2.0]);
    assert!(lane(&[1.5f32], 1)[0].is_nan());
    let mut z = [0.0f32; 2];
    set_lane(&mut z, 0, &[0.1, 3.0]);
    set_lane(&mut z, 1, &[9.0, 9.0]);
    assert_eq!(z, [0.1f32, 3.0]);
}

/// The semantics the CAS fixes, spelled out (the CAS's constant folding and Tape interpreter
/// call these same functions, so this is where they are pinned down).
#[test]
fn scalar_semantics_are_the_documented_ones() {
    let bits = |x: f64| x.to_bits();
    let nan = f64::NAN;
    assert_eq!([sign(-2.5), sign(0.0), sign(-0.0), sign(7.25)], [-1.0, 0.0, 0.0, 1.0]);
    assert_eq!(bits(sign(-0.0)), bits(0.0));
    assert!(sign(nan).is_nan());
    assert!(min(nan, 1.0).is_nan() && min(1.0, nan).is_nan() && max(nan, 1.0).is_nan());
    assert_eq!((min(-0.5, 2.0), max(-0.5, 2.0)), (-0.5, 2.0));
    for a in [-2.5f64, -1.0, 0.3, 1.0, 7.25, 1e10] {
        assert_eq!(bits(powi(a, 0)), bits(1.0));
        assert_eq!(bits(powi(a, 2)), bits(a * a));
        assert_eq!(bits(powi(a, -1)), bits(1.0 / a));
        assert_eq!(bits(powi(a, -2)), bits(1.0 / (a * a)));
        assert_eq!(bits(powi(a, 5)), bits(a.powi(5)));
        // integer exponents up to 64 are powers, ±1/2 square roots, others powf
        assert_eq!(bits(pow(a, 3.0)), bits(a.powi(3)));
        assert_eq!(bits(pow(a, -64.0)), bits(a.powi(-64)));
        assert_eq!(bits(pow(a.abs(), 0.5)), bits(a.abs().sqrt()));
        assert_eq!(bits(pow(a.abs(), -0.5)), bits(1.0 / a.abs().sqrt()));
        assert_eq!(bits(pow(a.abs(), 1.7)), bits(a.abs().powf(1.7)));
        assert_eq!(bits(pow(a.abs(), 65.0)), bits(a.abs().powf(65.0)));
    }
    assert!(pow(-8.0, 1.0 / 3.0).is_nan());
    assert_eq!(
        [lt(1.0, 2.0), le(2.0, 2.0), gt(1.0, 2.0), ge(1.0, 2.0), eq(2.0, 2.0), ne(2.0, 2.0)],
        [1.0, 1.0, 0.0, 0.0, 1.0, 0.0]
    );
    assert_eq!([lt(nan, 1.0), gt(nan, 1.0), eq(nan, nan), ne(nan, nan)], [0.0, 0.0, 0.0, 1.0]);
    assert_eq!(
        [select(1.0, 2.0, 3.0), select(0.0, 2.0, 3.0), select(-0.0, 2.0, 3.0), select(nan, 2.0, 3.0)],
        [2.0, 3.0, 3.0, 2.0]
    );
}

#[test]
fn wrap_angle_is_atan2_of_sin_and_cos_within_an_ulp_of_pi() {
    use core::f64::consts::{PI, TAU};
    let mut s = 0x2545_F491_4F6C_DD1Du64;
    let mut points = vec![0.0, -0.0, PI, -PI, 3.0 * PI, -3.0 * PI, TAU, 1e-300, 7.0, -1e5, 1e6, -1_048_576.0];
    for i in 0..50_000 {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        let u = (s >> 11) as f64 / (1u64 << 53) as f64;
        points.push((2.0 * u - 1.0) * [4.0, 40.0, 1e3, 1e6][i % 4]);
    }
    for a in points {
        let (got, want) = (wrap_angle_f64(a), a.sin().atan2(a.cos()));
        // (−π, π] exactly: the f64 nearest π lies below π, so ±PI are both inside
        assert!((-PI..=PI).contains(&got), "wrap({a}) = {got} outside (−π, π]");
        // a difference of 2π is a tie at ±π read on the other side
        let e = (got - want).abs();
        let d = e.min((e - TAU).abs());
        assert!(d <= 2.0 * f64::EPSILON * PI.max(a.abs() * 1e-6), "wrap({a}) = {got}, atan2 form {want}");
        let lanes = ocp_runtime::lanes::Lanes::splat(a).wrap_angle();
        assert_eq!(lanes.0[0].to_bits(), got.to_bits());
    }
    assert_eq!(wrap_angle_f64(PI), PI);
    assert_eq!(wrap_angle_f64(-PI), -PI);
    assert_eq!(wrap_angle_f64(3.0 * PI), (3.0 * PI).sin().atan2((3.0 * PI).cos()));
    assert!(wrap_angle_f64(f64::NAN).is_nan() && wrap_angle_f64(f64::INFINITY).is_nan());
    assert_eq!(wrap_angle_f64(1e300), 1e300f64.sin().atan2(1e300f64.cos()));
}
