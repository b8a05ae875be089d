//! Rare defect rates of the mechanisms (issue 24): FORM, SORM and
//! importance sampling on the governor against plain Monte Carlo where it
//! resolves the rate, against each other at 10⁻⁶ and 10⁻⁹, and the design
//! point against an independent re-solve. The estimators' closed-form
//! checks (half-spaces, paraboloids) are in src/stats/reliability.rs.

use spintol::models::governor::{self, Governor};
use spintol::{Limit, McSettings, Model, Sampler, SpecLimit, Study};

fn governor() -> governor::Study {
    Study::new(Governor, 10.0).model_tolerances()
}

fn output_index(name: &str) -> usize {
    governor::NZ + Governor::INFO.outputs.iter().position(|o| o.name == name).unwrap()
}

/// Importance sampling and plain Monte Carlo agree on a rate of a few
/// percent (where Monte Carlo resolves it), and SORM is within a few
/// percent of both while the first-order normal estimate is not.
#[test]
fn importance_sampling_agrees_with_plain_monte_carlo() {
    let st = governor();
    let eq = st.equilibrium().unwrap();
    let y0 = eq.value("r_ball").unwrap();
    let hi = y0 + 0.0004;
    let rate = st.defect_rate("r_ball", Limit::Above(hi), 4000, 3).unwrap();
    let is = rate.importance.clone().unwrap();
    let index = output_index("r_ball");
    let n = 40_000;
    let mc = st
        .monte_carlo(&McSettings::new(n, 5, Sampler::Plain).with_spec_limits(vec![SpecLimit {
            index,
            lower: None,
            upper: Some(hi),
        }]))
        .unwrap();
    let out = mc.output("r_ball").unwrap();
    let p_mc = out.outside_fraction.unwrap();
    let se_mc = (p_mc * (1.0 - p_mc) / mc.valid as f64).sqrt();
    assert!(p_mc > 1e-3, "the check needs a rate Monte Carlo resolves: {p_mc:e}");
    let se = (se_mc.powi(2) + is.standard_error.powi(2)).sqrt();
    assert!((is.probability - p_mc).abs() < 4.0 * se, "IS {is:?} vs MC {p_mc:e} ± {se_mc:e}");
    let hr = rate.sorm.hohenbichler.unwrap();
    assert!((hr - p_mc).abs() < 4.0 * se + 0.05 * p_mc, "SORM {hr:e} vs MC {p_mc:e}");
}

/// At 10⁻⁶ and 10⁻⁹ (beyond any plain Monte Carlo) importance sampling
/// and SORM agree within the sampling error and SORM's few percent; the
/// design point lies on the limit (an independent re-solve at its
/// parameters gives Y = limit) and its β matches Φ(−β) = FORM.
#[test]
fn rare_rates_agree_between_sorm_and_importance_sampling() {
    let st = governor();
    let y0 = st.equilibrium().unwrap().value("r_ball").unwrap();
    for target in [1e-6, 1e-9] {
        // The limit whose first-order estimate is the target.
        let p = st.propagate().unwrap();
        let sigma = p.response("r_ball").unwrap().sigma_first_order;
        let hi = y0 + sigma * (-spintol::stats::probit(target));
        let rate = st.defect_rate("r_ball", Limit::Above(hi), 4000, 9).unwrap();
        let is = rate.importance.clone().unwrap();
        let hr = rate.sorm.hohenbichler.unwrap();
        assert!(is.failed == 0 && is.defects > 1000, "{is:?}");
        assert!(is.standard_error < 0.1 * is.probability, "{is:?}");
        assert!(
            (is.probability - hr).abs() < 4.0 * is.standard_error + 0.05 * hr,
            "target {target:e}: IS {:e} ± {:e}, SORM {hr:e}, FORM {:e}",
            is.probability,
            is.standard_error,
            rate.form
        );
        // The design point: Y(b*) = limit by an independent solve.
        let mut b = *st.params();
        for d in &rate.parameters {
            b[d.index] = d.value;
        }
        let at = st.clone().with_params(b).unwrap().equilibrium().unwrap().value("r_ball").unwrap();
        assert!((at - hi).abs() < 1e-9 * sigma, "Y(b*) = {at} vs limit {hi}");
        assert!((rate.form - spintol::stats::reliability::normal_upper(rate.design.beta)).abs() <= 1e-15 * rate.form);
        assert!(rate.design.beta > 4.0);
    }
}

/// A limit the nominal design already passes has a negative β and a rate
/// above ½; one both sides of a spec sum.
#[test]
fn both_sides_of_a_spec_and_a_failing_nominal() {
    let st = governor();
    let y0 = st.equilibrium().unwrap().value("r_ball").unwrap();
    let below = st.defect_rate("r_ball", Limit::Below(y0 + 1e-5), 0, 1).unwrap();
    assert!(below.design.beta < 0.0 && below.form > 0.5, "{:?}", below.design);
    let spec = st.spec_defects("r_ball", Some(y0 - 0.0005), Some(y0 + 0.0005), 2000, 1).unwrap();
    let (lo, hi) = (spec.lower.as_ref().unwrap(), spec.upper.as_ref().unwrap());
    assert!((spec.form() - (lo.form + hi.form)).abs() <= 1e-15 * spec.form());
    let (p, se) = spec.importance().unwrap();
    assert!(
        (p - spec.sorm().unwrap()).abs() < 4.0 * se + 0.05 * p,
        "IS {p:e} ± {se:e}, SORM {:e}",
        spec.sorm().unwrap()
    );
    assert!(st.spec_defects("r_ball", Some(1.0), Some(0.5), 0, 1).is_err());
    assert!(st.spec_defects("r_ball", None, None, 0, 1).is_err());
    assert!(st.defect_rate("r_ball", Limit::Above(f64::NAN), 0, 1).is_err());
    assert!(st.defect_rate("nope", Limit::Above(1.0), 0, 1).is_err());
    // A limit beyond any rate a double holds is listed, not an error.
    let far = st.spec_defects("r_ball", Some(y0 - 0.0005), Some(0.5), 0, 1).unwrap();
    assert!(far.upper.is_none() && far.beyond_reach == vec![(Limit::Above(0.5), 0.0)]);
    assert!(far.form() == far.lower.as_ref().unwrap().form);
    assert!(matches!(
        st.defect_rate("r_ball", Limit::Above(0.5), 0, 1),
        Err(spintol::Error::NoDesignPoint { reason: spintol::DesignPointFailure::BeyondReach { .. }, .. })
    ));
    assert!(st.clone().without_tolerances().defect_rate("r_ball", Limit::Above(y0 + 1e-3), 0, 1).is_err());
}

/// `spintol defects --json` prints the library's numbers; bad specs are
/// one-line usage errors.
#[test]
fn the_command_prints_the_library_numbers() {
    use crate::cli_support::{json, spintol};
    let v = json(&["defects", "governor", "--omega", "10", "--spec", "r_ball=:0.1082", "--is", "500", "--json"]);
    let lib = governor().spec_defects("r_ball", None, Some(0.1082), 500, 1).unwrap();
    let side = &v["specs"][0]["sides"][0];
    let upper = lib.upper.as_ref().unwrap();
    // The same computation in another binary: equal to rounding.
    let close = |a: &serde_json::Value, b: f64| (a.as_f64().unwrap() - b).abs() <= 1e-12 * b.abs();
    assert!(close(&side["beta"], upper.design.beta));
    assert!(close(&side["form"], upper.form));
    assert!(close(&side["importance_sampling"], upper.importance.as_ref().unwrap().probability));
    assert_eq!(side["side"], "above");
    // The model file's spec by default: both sides of r_ball ± 0.5 mm.
    let v = json(&["defects", "governor", "--omega", "10", "--is", "0", "--json"]);
    assert_eq!(v["specs"][0]["sides"].as_array().unwrap().len(), 2);
    for bad in ["r_ball", "r_ball=1:0.5", "r_ball=:", "r_ball=±-1", "r_ball=±nan", "=1:2", "r_ball=a:b"] {
        let out = spintol(&["defects", "governor", "--omega", "10", "--spec", bad]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{bad}: {err}");
        assert!(err.contains("expected NAME=LO:HI"), "{bad}: {err}");
    }
    let out = spintol(&["defects", "double_pendulum", "--omega", "3"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no output spec"));
}

/// `spintol tolerance --spec`: yield, ppm and Cpk are the library's
/// capability of the response, the sampled fraction has its Wilson
/// interval, and a rate below 10/N brings FORM/SORM and importance
/// sampling (the library's spec_defects).
#[test]
fn tolerance_specs_report_capability_and_rare_rates() {
    use crate::cli_support::json;
    let v = json(&[
        "tolerance",
        "governor",
        "--omega",
        "10",
        "--mc",
        "2000",
        "--spec",
        "d=:0.1552",
        "--spec",
        "r_ball=±0.0005",
        "--json",
    ]);
    let st = governor();
    let p = st.propagate().unwrap();
    let specs = v["specs"].as_array().unwrap();
    assert_eq!(specs.len(), 2, "{specs:?}");
    let d = &specs[0];
    assert_eq!(d["output"], "d");
    let c = p.response("d").unwrap().capability(None, Some(0.1552)).unwrap();
    let close = |a: &serde_json::Value, b: f64| (a.as_f64().unwrap() - b).abs() <= 1e-12 * b.abs();
    assert!(close(&d["cpk_first_order"], c.first_order.cpk));
    assert!(close(&d["cpk_second_order"], c.second_order.unwrap().cpk));
    assert!(close(&d["ppm_first_order"], c.first_order.ppm));
    assert!(d["cp_first_order"].is_null() && d["met"].is_null());
    // 3.5e-5 is below 10/2000: the rare-defect estimates are there.
    let rare = st.spec_defects("d", None, Some(0.1552), 2000, 1).unwrap();
    assert!(close(&d["rare_form"], rare.form()));
    assert!(close(&d["rare_importance_sampling"], rare.importance().unwrap().0));
    // The sampled fraction of r_ball ±0.5 mm (3.4 %) and its interval.
    let r = &specs[1];
    let f = r["outside_monte_carlo"].as_f64().unwrap();
    let ci = r["outside_monte_carlo_interval_95"].as_array().unwrap();
    let (lo, hi) = (ci[0].as_f64().unwrap(), ci[1].as_f64().unwrap());
    assert!(lo < f && f < hi && lo > 0.02 && hi < 0.05, "{f} [{lo}, {hi}]");
    assert!(r["rare_form"].is_null(), "3.4 % is resolved by 2000 samples");
    assert!(r["cp_first_order"].as_f64().unwrap() > 0.0);
}

/// Two specs on one response are a usage error (the Monte Carlo counts
/// one spec per response); a multiplier's two names are one response.
#[test]
fn tolerance_specs_hostile() {
    use crate::cli_support::{json, spintol};
    let out = spintol(&["tolerance", "governor", "--omega", "10", "--spec", "d=0:1", "--spec", "d=±0.2"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("two --spec"));
    let out = spintol(&["tolerance", "governor", "--omega", "10", "--spec", "lambda_link2=:9", "--spec", "link2=:8"]);
    assert_eq!(out.status.code(), Some(2));
    let v = json(&["tolerance", "governor", "--omega", "10", "--tol", "k=3", "--spec", "d=:0.2", "--json"]);
    assert!(v["specs"].as_array().unwrap().iter().any(|s| s["output"] == "d"));
}

/// Sobol indices of the governor's collar position: at 10 rad/s the
/// response is nearly linear and the first-order shares, the quadratic
/// model's indices and the sampled ones agree; at the speed where ∂d/∂m_ball
/// vanishes (8.8504 rad/s, m_ball ± 30 %), m_ball's share and first-order index are 0
/// while its total index is not (its interaction with `a`), and the sampled
/// total index matches the quadratic model's.
#[test]
fn sobol_indices_of_the_governor() {
    let g = governor().sobol_indices("d", 2048, 1).unwrap();
    assert_eq!(g.parameters, vec!["a", "k", "m_ball"]);
    for i in 0..3 {
        let (q, s) = (g.quadratic.indices[i], g.sampled.indices[i]);
        assert!((g.shares[i] - q.first).abs() < 1e-3, "{i}: share {} vs {}", g.shares[i], q.first);
        let (lo, hi) = s.total_interval.unwrap();
        assert!(lo - 2e-3 <= q.total && q.total <= hi + 2e-3, "{i}: ST {} [{lo}, {hi}] vs {}", s.total, q.total);
        assert!((s.first - q.first).abs() < 0.05, "{i}: S {} vs {}", s.first, q.first);
    }
    assert!(g.disagreements().is_empty() && g.sampled.failed == 0);
    let at_zero = Study::new(Governor, 8.850403360)
        .model_tolerances()
        .tolerance("m_ball", spintol::Tolerance::normal(0.3))
        .unwrap()
        .sobol_indices("d", 2048, 1)
        .unwrap();
    let m = 2;
    assert!(at_zero.shares[m].abs() < 1e-6 && at_zero.quadratic.indices[m].first < 1e-6);
    let (q, s) = (at_zero.quadratic.indices[m], at_zero.sampled.indices[m]);
    assert!(q.total > 1e-3, "{q:?}");
    assert!((s.total / q.total - 1.0).abs() < 0.15, "ST sampled {} vs quadratic {}", s.total, q.total);
    let correlated = governor().correlate("a", "k", 0.5).unwrap();
    assert!(correlated.sobol_indices("d", 2048, 1).is_err());
    assert!(governor().sobol_indices("d", 8, 1).is_err());
}

/// `spintol sobol --json` prints the library's indices; an unknown output
/// is a usage error.
#[test]
fn the_sobol_command_prints_the_library_numbers() {
    use crate::cli_support::{json, spintol};
    let v = json(&["sobol", "governor", "--omega", "10", "--output", "d", "--samples", "512", "--json"]);
    let g = governor().sobol_indices("d", 512, 1).unwrap();
    let r = &v["responses"][0];
    assert_eq!(r["response"], "d");
    for (i, x) in r["indices"].as_array().unwrap().iter().enumerate() {
        assert_eq!(x["parameter"], g.parameters[i]);
        let close = |a: &serde_json::Value, b: f64| (a.as_f64().unwrap() - b).abs() <= 1e-12 * b.abs().max(1e-300);
        assert!(close(&x["total"], g.sampled.indices[i].total));
        assert!(close(&x["first_quadratic"], g.quadratic.indices[i].first));
    }
    let out = spintol(&["sobol", "governor", "--omega", "10", "--output", "nope"]);
    assert_eq!(out.status.code(), Some(2));
    // The library's bounds, as one-line usage errors.
    for (cmd, flag, bad) in
        [("sobol", "--samples", "2000000"), ("sobol", "--samples", "15"), ("defects", "--is", "2e7")]
    {
        let out = spintol(&[cmd, "governor", "--omega", "10", flag, bad]);
        assert_eq!(out.status.code(), Some(2), "{cmd} {flag} {bad}");
        assert_eq!(String::from_utf8_lossy(&out.stderr).lines().filter(|l| l.starts_with("error")).count(), 1);
    }
    assert!(spintol(&["sobol", "governor", "--omega", "10", "--output", "d", "--samples", "16"]).status.success());
    let dir = std::env::temp_dir().join(format!("spintol_sobol_{}", std::process::id()));
    let path = dir.join("sobol.svg");
    let out = spintol(&[
        "sobol",
        "governor",
        "--omega",
        "10",
        "--output",
        "d",
        "--samples",
        "64",
        "--plot",
        path.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let svg = std::fs::read_to_string(&path).unwrap();
    assert!(svg.starts_with("<svg") || svg.starts_with("<?xml"), "{}", &svg[..60.min(svg.len())]);
    assert!(svg.contains("m_ball") && svg.contains("Sobol S_T"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A response whose σ is round-off (the gyroscope's lateral bearing load,
/// zero by symmetry) has neither Sobol indices nor a defect rate.
#[test]
fn round_off_has_no_indices_and_no_defect_rate() {
    use spintol::models::gyroscope::Gyroscope;
    let st = Study::new(Gyroscope, 3.0).model_tolerances();
    let e = st.sobol_indices("bearing_z", 256, 1).unwrap_err().to_string();
    assert!(e.contains("round-off"), "{e}");
    let e = st.defect_rate("bearing_z", Limit::Above(1e-3), 0, 1).unwrap_err().to_string();
    assert!(e.contains("round-off"), "{e}");
    assert!(st.sobol_indices("theta", 256, 1).is_ok());
}
