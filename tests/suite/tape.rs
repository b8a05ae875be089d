//! Tapes against straight-line code: every hard-case model of tests/models
//! is generated twice by build.rs, once as code (`spintol::test_models`) and
//! once with every function that can be a tape written as one
//! (`spintol::taped_models`, `tape_above = 0`). A tape performs the same
//! floating-point operations in the same order, so both must give the
//! same bits for every function at every point; and the taped models pass
//! `verify` on their own (Richardson differences of the lower-order
//! function), so a tape is also checked against an independent computation.

use spintol::verify::{check, VerifySettings};
use spintol::Model;

/// Every function of `a` and `b` at one point, compared bit for bit.
fn same_bits<A: Model<NZ, NP>, B: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    a: &A,
    b: &B,
    z: &[f64; NZ],
    p: &[f64; NP],
    w: f64,
    u: &[f64; NZ],
    v: &[f64; NZ],
) -> Result<(), String> {
    fn eq<T: PartialEq + std::fmt::Debug>(what: &str, x: T, y: T) -> Result<(), String> {
        if x == y {
            Ok(())
        } else {
            Err(format!("{what}: code {x:?} against tape {y:?}"))
        }
    }
    let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    let (mut ma, mut mb) = ([[0.0; NZ]; NZ], [[0.0; NZ]; NZ]);
    a.jacobian(z, p, w, &mut ma);
    b.jacobian(z, p, w, &mut mb);
    eq("jacobian", bits(ma.as_flattened()), bits(mb.as_flattened()))?;
    a.jacobian_magnitude(z, p, w, &mut ma);
    b.jacobian_magnitude(z, p, w, &mut mb);
    eq("jacobian_magnitude", bits(ma.as_flattened()), bits(mb.as_flattened()))?;
    let (mut fa, mut fb) = ([0.0; NZ], [0.0; NZ]);
    a.residual_jacobian(z, p, w, &mut fa, &mut ma);
    b.residual_jacobian(z, p, w, &mut fb, &mut mb);
    eq("residual_jacobian (F)", bits(&fa), bits(&fb))?;
    eq("residual_jacobian (J)", bits(ma.as_flattened()), bits(mb.as_flattened()))?;
    let (mut pa, mut pb) = ([[0.0; NP]; NZ], [[0.0; NP]; NZ]);
    a.d_params(z, p, w, &mut pa);
    b.d_params(z, p, w, &mut pb);
    eq("d_params", bits(pa.as_flattened()), bits(pb.as_flattened()))?;
    a.d2_zp(z, p, w, v, &mut pa);
    b.d2_zp(z, p, w, v, &mut pb);
    eq("d2_zp", bits(pa.as_flattened()), bits(pb.as_flattened()))?;
    a.d2_pw(z, p, w, &mut pa);
    b.d2_pw(z, p, w, &mut pb);
    eq("d2_pw", bits(pa.as_flattened()), bits(pb.as_flattened()))?;
    type Fill<'a, const N: usize> = &'a dyn Fn(&mut [f64; N]);
    let vectors: [(&str, Fill<NZ>, Fill<NZ>); 4] = [
        ("d_omega", &|o| a.d_omega(z, p, w, o), &|o| b.d_omega(z, p, w, o)),
        ("d2_zz", &|o| a.d2_zz(z, p, w, u, v, o), &|o| b.d2_zz(z, p, w, u, v, o)),
        ("d2_zw", &|o| a.d2_zw(z, p, w, v, o), &|o| b.d2_zw(z, p, w, v, o)),
        ("d2_ww", &|o| a.d2_ww(z, p, w, o), &|o| b.d2_ww(z, p, w, o)),
    ];
    for (name, fa, fb) in vectors {
        let (mut x, mut y) = ([0.0; NZ], [0.0; NZ]);
        fa(&mut x);
        fb(&mut y);
        eq(name, bits(&x), bits(&y))?;
    }
    let mut ta = vec![[[0.0; NP]; NP]; NZ];
    let mut tb = ta.clone();
    a.d2_pp(z, p, w, (&mut ta[..]).try_into().expect("NZ rows"));
    b.d2_pp(z, p, w, (&mut tb[..]).try_into().expect("NZ rows"));
    eq("d2_pp", bits(ta.as_flattened().as_flattened()), bits(tb.as_flattened().as_flattened()))?;
    // The kinetic terms of small vibrations are straight-line code only
    // (generic, for dual numbers) and never taped: a model taped throughout
    // has them only where they take no operations (they are left out past
    // `tape_above`).
    let straight = |n: &str| n != "kinetic" && n != "kinetic_energy";
    let code_ops: Vec<_> = A::OPS.iter().filter(|(n, _)| straight(n)).collect();
    let tape_ops: Vec<_> = B::OPS.iter().filter(|(n, _)| straight(n)).collect();
    eq("OPS", code_ops, tape_ops)
}

/// `same_bits` at the model's initial guess and nominal parameters, and at
/// 40 points around them.
fn compare<A: Model<NZ, NP>, B: Model<NZ, NP>, const NZ: usize, const NP: usize>(a: &A, b: &B) -> Result<(), String> {
    let mut seed = 0x9E37_79B9_7F4A_7C15u64;
    let mut r = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for k in 0..41 {
        let s = if k == 0 { 0.0 } else { 1.0 };
        let z: [f64; NZ] = std::array::from_fn(|i| A::INITIAL_GUESS[i] + s * r());
        let p: [f64; NP] = std::array::from_fn(|i| A::NOMINAL[i] * (1.0 + 0.2 * s * r()));
        let u: [f64; NZ] = std::array::from_fn(|_| r());
        let v: [f64; NZ] = std::array::from_fn(|_| r());
        let w = 3.0 + 8.0 * r();
        same_bits(a, b, &z, &p, w, &u, &v).map_err(|e| format!("{} at point {k}: {e}", A::NAME))?;
    }
    Ok(())
}

/// Runs `$body` with the straight-line and the taped model of each name.
macro_rules! each_pair {
    ($a:ident, $b:ident => $body:expr; $($m:ident :: $t:ident),* $(,)?) => {{
        let mut names: Vec<&str> = Vec::new();
        let mut out: Vec<Result<(), String>> = Vec::new();
        $(
            names.push(stringify!($m));
            let $a = spintol::test_models::$m::$t;
            let $b = spintol::taped_models::$m::$t;
            out.push($body);
        )*
        (names, out)
    }};
}

fn pairs() -> (Vec<&'static str>, Vec<Result<(), String>>) {
    each_pair!(a, b => compare(&a, &b);
        centred_hoop::CentredHoop,
        conical_pendulum::ConicalPendulum,
        cylindrical_collar::CylindricalCollar,
        massless_flap::MasslessFlap,
        offset_hoop::OffsetHoop,
        porter::Porter,
        radial_slider::RadialSlider,
        scaled_pendulum::ScaledPendulum,
        unbalanced_rotor::UnbalancedRotor,
        universal_pendulum::UniversalPendulum,
        written_domain::WrittenDomain,
    )
}

#[test]
fn every_tape_gives_the_bits_of_the_straight_line_code() {
    let (names, results) = pairs();
    let mut listed: Vec<&str> = spintol::test_models::NAMES.to_vec();
    listed.sort_unstable();
    assert_eq!(names, listed, "every test model is compared (add a new one to the list above)");
    assert_eq!(spintol::taped_models::NAMES, spintol::test_models::NAMES);
    let failures: Vec<String> = results.into_iter().filter_map(Result::err).collect();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn every_taped_model_passes_verify() {
    for name in spintol::taped_models::NAMES {
        let r = spintol::with_taped_model!(*name, m => check(&m, &VerifySettings::default()).expect("valid settings"))
            .expect("a listed taped model");
        assert!(r.passed(), "{r}");
        assert!(r.functions.iter().all(|f| f.comparisons > 0), "{r}");
    }
}
