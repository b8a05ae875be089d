//! Exact-derivative regression tests: every generated function of every
//! generated model — models/*.yaml and tests/models/*.yaml, found through
//! the generated name lists, so a new file is covered with no edit — is
//! checked by the library's `spintol::verify::check` (Richardson
//! differences of the lower-order function, KKT and F_zz symmetry, the
//! combined functions, the magnitude bound). A deliberately wrong
//! derivative must fail, named.

use spintol::models::governor::{self, Governor};
use spintol::verify::{check, check_with_kinetic, VerifyReport, VerifySettings};
use spintol::Model;

fn all_models(settings: &VerifySettings) -> Vec<VerifyReport> {
    let mut out = Vec::new();
    for name in spintol::models::NAMES {
        out.push(
            spintol::with_model!(*name, m => check_with_kinetic(&m, settings).expect("valid settings"))
                .expect("a listed model"),
        );
    }
    for name in spintol::test_models::NAMES {
        out.push(
            spintol::with_test_model!(*name, m => check_with_kinetic(&m, settings).expect("valid settings"))
                .expect("a listed test model"),
        );
    }
    out
}

#[test]
fn every_generated_function_of_every_model_matches_its_reference() {
    let reports = all_models(&VerifySettings::default());
    assert_eq!(reports.len(), spintol::models::NAMES.len() + spintol::test_models::NAMES.len());
    for r in &reports {
        assert!(r.passed(), "{r}");
        assert!(r.points >= 5, "{r}");
        // Every function was compared somewhere.
        for f in &r.functions {
            assert!(f.comparisons > 0, "{}: {} compared nothing", r.model, f.function);
        }
    }
}

#[test]
fn other_seeds_pass_too() {
    for seed in [1, 2] {
        let s = VerifySettings::default().with_seed(seed).with_equilibrium_speeds(Vec::new()).unwrap();
        for r in all_models(&s) {
            assert!(r.passed(), "seed {seed}: {r}");
        }
    }
}

/// `impl Model` for a wrapper that delegates every function to the model
/// its `inner()` returns, except that `d2_zp`, `d2_pp` and `d2_pw` call the
/// wrapper's `wrong_zp`, `wrong_pp` and `wrong_pw` hooks after the true
/// values (so that each test perturbs one).
macro_rules! wrapper_model {
    ($ty:ty, $model:ty, $z:expr, $p:expr, $name:expr) => {
        impl Model<{ $z }, { $p }> for $ty {
            const NAME: &'static str = $name;
            const FILE: &'static str = <$model>::FILE;
            const DESCRIPTION: &'static str = "a generated model with one derivative made wrong";
            const NQ: usize = <$model>::NQ;
            const COORDINATES: &'static [spintol::Coordinate] = <$model>::COORDINATES;
            const MULTIPLIERS: &'static [&'static str] = <$model>::MULTIPLIERS;
            const PARAMETERS: &'static [spintol::Parameter] = <$model>::PARAMETERS;
            const NOMINAL: [f64; $p] = <$model>::NOMINAL;
            const INITIAL_GUESS: [f64; $z] = <$model>::INITIAL_GUESS;
            const OPS: &'static [(&'static str, spintol::OpCount)] = <$model>::OPS;
            fn parameter_domain(&self, b: &[f64; $p]) -> Option<spintol::model::DomainViolation> {
                self.inner().parameter_domain(b)
            }
            fn v_eff(&self, z: &[f64; $z], b: &[f64; $p], w: f64) -> f64 {
                self.inner().v_eff(z, b, w)
            }
            fn residual(&self, z: &[f64; $z], b: &[f64; $p], w: f64, out: &mut [f64; $z]) {
                self.inner().residual(z, b, w, out)
            }
            fn jacobian(&self, z: &[f64; $z], b: &[f64; $p], w: f64, out: &mut [[f64; $z]; $z]) {
                self.inner().jacobian(z, b, w, out)
            }
            fn residual_jacobian(
                &self,
                z: &[f64; $z],
                b: &[f64; $p],
                w: f64,
                f: &mut [f64; $z],
                j: &mut [[f64; $z]; $z],
            ) {
                self.inner().residual_jacobian(z, b, w, f, j)
            }
            fn jacobian_magnitude(&self, z: &[f64; $z], b: &[f64; $p], w: f64, out: &mut [[f64; $z]; $z]) {
                self.inner().jacobian_magnitude(z, b, w, out)
            }
            fn d_params(&self, z: &[f64; $z], b: &[f64; $p], w: f64, out: &mut [[f64; $p]; $z]) {
                self.inner().d_params(z, b, w, out)
            }
            fn d_omega(&self, z: &[f64; $z], b: &[f64; $p], w: f64, out: &mut [f64; $z]) {
                self.inner().d_omega(z, b, w, out)
            }
            fn d2_zz(&self, z: &[f64; $z], b: &[f64; $p], w: f64, u: &[f64; $z], v: &[f64; $z], out: &mut [f64; $z]) {
                self.inner().d2_zz(z, b, w, u, v, out)
            }
            fn d2_zp(&self, z: &[f64; $z], b: &[f64; $p], w: f64, v: &[f64; $z], out: &mut [[f64; $p]; $z]) {
                self.inner().d2_zp(z, b, w, v, out);
                self.wrong_zp(b, out);
            }
            fn d2_pp(&self, z: &[f64; $z], b: &[f64; $p], w: f64, out: &mut [[[f64; $p]; $p]; $z]) {
                self.inner().d2_pp(z, b, w, out);
                self.wrong_pp(b, out);
            }
            fn d2_zw(&self, z: &[f64; $z], b: &[f64; $p], w: f64, v: &[f64; $z], out: &mut [f64; $z]) {
                self.inner().d2_zw(z, b, w, v, out)
            }
            fn d2_pw(&self, z: &[f64; $z], b: &[f64; $p], w: f64, out: &mut [[f64; $p]; $z]) {
                self.inner().d2_pw(z, b, w, out);
                self.wrong_pw(out);
            }
            fn d2_ww(&self, z: &[f64; $z], b: &[f64; $p], w: f64, out: &mut [f64; $z]) {
                self.inner().d2_ww(z, b, w, out)
            }
            const OUTPUTS: &'static [spintol::Output] = <$model>::OUTPUTS;
            fn outputs(&self, z: &[f64; $z], b: &[f64; $p], w: f64, out: &mut [f64]) {
                self.inner().outputs(z, b, w, out)
            }
            fn output_magnitudes(&self, z: &[f64; $z], b: &[f64; $p], w: f64, out: &mut [f64]) {
                self.inner().output_magnitudes(z, b, w, out)
            }
            fn outputs_z(&self, z: &[f64; $z], b: &[f64; $p], w: f64, out: &mut [[f64; $z]]) {
                self.inner().outputs_z(z, b, w, out)
            }
            fn outputs_b(&self, z: &[f64; $z], b: &[f64; $p], w: f64, out: &mut [[f64; $p]]) {
                self.inner().outputs_b(z, b, w, out);
                self.wrong_yb(out);
            }
            fn outputs_w(&self, z: &[f64; $z], b: &[f64; $p], w: f64, out: &mut [f64]) {
                self.inner().outputs_w(z, b, w, out)
            }
            fn outputs_zz(&self, z: &[f64; $z], b: &[f64; $p], w: f64, u: &[f64; $z], v: &[f64; $z], out: &mut [f64]) {
                self.inner().outputs_zz(z, b, w, u, v, out)
            }
            fn outputs_zb(&self, z: &[f64; $z], b: &[f64; $p], w: f64, v: &[f64; $z], out: &mut [[f64; $p]]) {
                self.inner().outputs_zb(z, b, w, v, out)
            }
            fn outputs_bb(&self, z: &[f64; $z], b: &[f64; $p], w: f64, out: &mut [[[f64; $p]; $p]]) {
                self.inner().outputs_bb(z, b, w, out)
            }
            fn outputs_zw(&self, z: &[f64; $z], b: &[f64; $p], w: f64, v: &[f64; $z], out: &mut [f64]) {
                self.inner().outputs_zw(z, b, w, v, out)
            }
            fn outputs_bw(&self, z: &[f64; $z], b: &[f64; $p], w: f64, out: &mut [[f64; $p]]) {
                self.inner().outputs_bw(z, b, w, out)
            }
            fn outputs_ww(&self, z: &[f64; $z], b: &[f64; $p], w: f64, out: &mut [f64]) {
                self.inner().outputs_ww(z, b, w, out)
            }
        }
    };
}

/// The hook of [`wrapper_model!`] for the outputs: `outputs_b` calls
/// `wrong_yb` after the true values (unchanged by default).
trait OutputHook<const P: usize> {
    fn wrong_yb(&self, _out: &mut [[f64; P]]) {}
}

/// The governor with one generated output perturbed (by 1e-3 down to 1e-6
/// relative): the check must fail and name that function, and only it.
#[derive(Clone, Copy)]
struct WrongZp(Governor, f64);

const NZ: usize = governor::NZ;
const NP: usize = governor::NP;

impl WrongZp {
    fn inner(&self) -> Governor {
        self.0
    }
    /// The entry of row 0 (the collar's equation) in the column of the
    /// spring stiffness k, off by `self.1` relative.
    fn wrong_zp(&self, _: &[f64; NP], out: &mut [[f64; NP]; NZ]) {
        out[0][3] *= 1.0 + self.1;
    }
    fn wrong_pp(&self, _: &[f64; NP], _: &mut [[[f64; NP]; NP]; NZ]) {}
    fn wrong_pw(&self, _: &mut [[f64; NP]; NZ]) {}
}

wrapper_model!(WrongZp, Governor, NZ, NP, "wrong_zp");
impl OutputHook<NP> for WrongZp {}

#[test]
fn a_wrong_derivative_is_caught_with_its_name() {
    for off in [1e-3, 1e-5, 1e-6] {
        let r = check(&WrongZp(Governor, off), &VerifySettings::default()).unwrap();
        let failed: Vec<&str> = r.failures().iter().map(|f| f.function).collect();
        assert_eq!(failed, ["d2_zp"], "{r}");
        let f = r.failures()[0];
        assert!(f.worst_error > 0.5 * off, "{r}");
        let at = f.at.as_ref().expect("a location");
        assert!(at.entry.starts_with("column 3 [0]"), "{}", at.entry);
        assert!(r.to_string().contains("d2_zp") && r.to_string().contains("FAILED"), "{r}");
    }
    // Unperturbed, the same wrapper passes.
    assert!(check(&WrongZp(Governor, 0.0), &VerifySettings::default()).unwrap().passed());
}

/// A derivative wrong only where a parameter with nominal 0 is not 0 (an
/// error proportional to the offset e): the check moves such parameters by
/// their own scale and must see it.
#[test]
fn a_wrong_derivative_in_a_zero_nominal_parameter_is_caught() {
    use spintol::test_models::centred_hoop::{self as ch, CentredHoop};
    #[derive(Clone, Copy)]
    struct WrongE;
    const Z: usize = ch::NZ;
    const P: usize = ch::NP;
    impl WrongE {
        fn inner(&self) -> CentredHoop {
            CentredHoop
        }
        fn wrong_zp(&self, _: &[f64; P], _: &mut [[f64; P]; Z]) {}
        fn wrong_pw(&self, _: &mut [[f64; P]; Z]) {}
        /// Off by 1e-3 times the offset e: right at the nominal e = 0.
        fn wrong_pp(&self, b: &[f64; P], out: &mut [[[f64; P]; P]; Z]) {
            out[0][1][1] += 1e-3 * b[1];
        }
    }
    wrapper_model!(WrongE, CentredHoop, Z, P, "wrong_e");
    impl OutputHook<P> for WrongE {}
    assert_eq!(CentredHoop::NOMINAL[1], 0.0, "e is the zero-nominal parameter");
    let r = check(&WrongE, &VerifySettings::default()).unwrap();
    let failed: Vec<&str> = r.failures().iter().map(|f| f.function).collect();
    assert_eq!(failed, ["d2_pp"], "{r}");
    // Golden values move e too: the wrong model's differ from the right one's.
    let c = spintol::verify::compare_golden(
        &spintol::verify::golden_values(&CentredHoop),
        &spintol::verify::golden_values(&WrongE).replace("wrong_e", "centred_hoop"),
        1e-13,
    );
    assert!(!c.passed());
}

/// A badly scaled model (masses 10⁻⁴ to 10³ kg): an error of 1 % in a
/// small entry of ∂²F/∂b∂Ω (the light bar's mass column) is caught, judged
/// against its own row and column, not against the array's largest entry
/// in other units.
#[test]
fn a_wrong_small_entry_of_a_badly_scaled_model_is_caught() {
    use spintol::test_models::scaled_pendulum::{self as sp, ScaledPendulum};
    #[derive(Clone, Copy)]
    struct WrongPw;
    const Z: usize = sp::NZ;
    const P: usize = sp::NP;
    impl WrongPw {
        fn inner(&self) -> ScaledPendulum {
            ScaledPendulum
        }
        fn wrong_zp(&self, _: &[f64; P], _: &mut [[f64; P]; Z]) {}
        fn wrong_pp(&self, _: &[f64; P], _: &mut [[[f64; P]; P]; Z]) {}
        fn wrong_pw(&self, out: &mut [[f64; P]; Z]) {
            out[0][2] *= 1.01;
        }
    }
    wrapper_model!(WrongPw, ScaledPendulum, Z, P, "wrong_pw");
    impl OutputHook<P> for WrongPw {}
    assert_eq!(ScaledPendulum::PARAMETERS[2].name, "m1");
    let r = check(&WrongPw, &VerifySettings::default()).unwrap();
    let failed: Vec<&str> = r.failures().iter().map(|f| f.function).collect();
    assert_eq!(failed, ["d2_pw"], "{r}");
}

/// Issue 19, item 7: a correct model passes `verify` with the default
/// settings at any speed, also where its equilibria are states at rest (the
/// one-arm Porter governor below its critical speed 6.7268 rad/s, where the
/// arm's row of ∂²F/∂b² is 0 exactly and the generated value is round-off,
/// 10⁻³⁷): every entry is judged against its array's size in its own units.
/// A wrong entry in that row is still caught.
#[test]
fn verify_passes_a_correct_model_at_its_rest_states() {
    use spintol::test_models::porter::{self as po, Porter};
    let r = check(&Porter, &VerifySettings::default()).unwrap();
    assert!(r.passed(), "{r}");
    let s =
        VerifySettings::default().with_equilibrium_speeds(vec![0.0, 1.0, 2.0, 4.0, 6.0, 6.7, 8.0, 15.0, 30.0]).unwrap();
    let r = check(&Porter, &s).unwrap();
    assert!(r.passed(), "{r}");
    assert!(r.notes.is_empty(), "every equilibrium solved: {r}");

    // ∂²Π_θ/∂L² off by 1e-9 of the array's natural size at every point:
    // zero at the rest states, caught at the others.
    #[derive(Clone, Copy)]
    struct WrongTheta;
    const Z: usize = po::NZ;
    const P: usize = po::NP;
    impl WrongTheta {
        fn inner(&self) -> Porter {
            Porter
        }
        fn wrong_zp(&self, _: &[f64; P], _: &mut [[f64; P]; Z]) {}
        fn wrong_pw(&self, _: &mut [[f64; P]; Z]) {}
        fn wrong_pp(&self, _: &[f64; P], out: &mut [[[f64; P]; P]; Z]) {
            let big = out.iter().flatten().flatten().fold(0.0_f64, |m, x| m.max(x.abs()));
            out[0][0][0] += 1e-6 * big;
        }
    }
    wrapper_model!(WrongTheta, Porter, Z, P, "wrong_theta");
    impl OutputHook<P> for WrongTheta {}
    assert_eq!((Porter::COORDINATES[0].name, Porter::PARAMETERS[0].name), ("theta", "L"));
    let r = check(&WrongTheta, &s).unwrap();
    let failed: Vec<&str> = r.failures().iter().map(|f| f.function).collect();
    assert_eq!(failed, ["d2_pp"], "{r}");
}

/// The governor with one entry of `outputs_b` (the spring force's derivative
/// by the spring stiffness k) off by 1e-3 down to 1e-6 relative: the check
/// must fail and name `outputs_b` (and `outputs_bb`, whose reference it is).
#[derive(Clone, Copy)]
struct WrongYb(Governor, f64);

impl WrongYb {
    fn inner(&self) -> Governor {
        self.0
    }
    fn wrong_zp(&self, _: &[f64; NP], _: &mut [[f64; NP]; NZ]) {}
    fn wrong_pp(&self, _: &[f64; NP], _: &mut [[[f64; NP]; NP]; NZ]) {}
    fn wrong_pw(&self, _: &mut [[f64; NP]; NZ]) {}
}

impl OutputHook<NP> for WrongYb {
    fn wrong_yb(&self, out: &mut [[f64; NP]]) {
        let y = Governor::OUTPUTS.iter().position(|o| o.name == "f_spring").expect("the governor's spring force");
        let k = Governor::PARAMETERS.iter().position(|p| p.name == "k").expect("the spring stiffness");
        out[y][k] *= 1.0 + self.1;
    }
}

wrapper_model!(WrongYb, Governor, NZ, NP, "wrong_yb");

#[test]
fn a_wrong_output_derivative_is_caught_with_its_name() {
    for off in [1e-3, 1e-5, 1e-6] {
        let r = check(&WrongYb(Governor, off), &VerifySettings::default()).unwrap();
        let failed: Vec<&str> = r.failures().iter().map(|f| f.function).collect();
        // outputs_bb is checked against differences of outputs_b, so the
        // wrong entry fails it too; nothing else uses outputs_b.
        assert_eq!(failed, ["outputs_b", "outputs_bb"], "{r}");
        assert!(r.failures()[0].worst_error > 0.5 * off, "{r}");
    }
    assert!(check(&WrongYb(Governor, 0.0), &VerifySettings::default()).unwrap().passed());
}
