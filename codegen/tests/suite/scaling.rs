//! Generator scaling: the rotating cantilever of examples/chain.rs at n = 12
//! and n = 24 segments, generated in-process. The residual must stay within
//! 40 n operations and residual + Jacobian (the combined function) within
//! 15 n² (the targets of docs/benchmarks.md, CasADi's SX graph reaching
//! 39 n and 14 n² on the same chain); doubling n may at most double (×1.25)
//! the linear functions and quadruple (×1.25) the quadratic ones, so that a
//! regression to expansion (n³ or worse) fails here, not in a benchmark.

use crate::chain;

use spintol_codegen::{EmitOptions, GeneratedModule};

fn generate(n: usize) -> GeneratedModule {
    spintol_codegen::generate_model("chain.yaml", &chain::chain(n), &EmitOptions::default())
        .unwrap_or_else(|d| panic!("the {n}-segment chain is rejected: {}", d[0]))
}

fn ops(m: &GeneratedModule, name: &str) -> f64 {
    m.ops.iter().find(|(f, _)| f == name).unwrap_or_else(|| panic!("no function {name}")).1.total() as f64
}

/// Functions whose size is linear in the chain's length (vectors: one
/// sweep each) and quadratic (matrices over z × z).
const LINEAR: &[&str] =
    &["v_eff", "residual", "d_params", "d_omega", "d2_zz", "d2_zp", "d2_pp", "d2_zw", "d2_pw", "d2_ww"];
const QUADRATIC: &[&str] = &["jacobian", "residual_jacobian", "jacobian_magnitude"];
/// The mass matrix as written, M_ij = Σ_b m_b J_bi·J_bj over the bodies
/// beyond both coordinates, is cubic in a chain (2 772 operations at
/// n = 12, 17 916 at n = 24: ×6.5); a composite-body recursion would make
/// it quadratic. It is generated for at most 40 free coordinates and only
/// below the model's `tape_above`.
const CUBIC: &[&str] = &["kinetic"];
/// The kinetic energy T(q, q̇) (what verify checks M and G against): each
/// body's velocity sums the rates of the joints below it.
const QUADRATIC_ENERGY: &[&str] = &["kinetic_energy"];

#[test]
fn chain_op_counts_grow_linearly_and_quadratically() {
    let (small, large) = (generate(12), generate(24));
    let n = 24.0;
    assert!(ops(&large, "residual") <= 40.0 * n, "residual: {} ops > 40 n", ops(&large, "residual"));
    assert!(
        ops(&large, "residual_jacobian") <= 15.0 * n * n,
        "residual + Jacobian: {} ops > 15 n²",
        ops(&large, "residual_jacobian")
    );
    let mut covered: Vec<&str> = Vec::new();
    for (names, factor) in [(LINEAR, 2.0), (QUADRATIC, 4.0), (QUADRATIC_ENERGY, 4.0), (CUBIC, 8.0)] {
        for &f in names {
            let (a, b) = (ops(&small, f), ops(&large, f));
            assert!(b <= 1.25 * factor * a, "{f}: {a} ops at n = 12, {b} at n = 24 (more than ×{factor} × 1.25)");
            covered.push(f);
        }
    }
    // Every generated function is in one of the lists.
    for (f, _) in &large.ops {
        assert!(covered.contains(&f.as_str()), "{f} has no growth bound here");
    }
    // The generator's own size grows no faster than its output.
    assert!(
        (large.nodes as f64) <= 5.0 * small.nodes as f64,
        "expression nodes: {} at n = 12, {} at n = 24",
        small.nodes,
        large.nodes
    );
}

/// Issue 19, item 12: a model whose generated code would not fit in memory
/// in reasonable time (the 260-segment chain took 68 s and 2.4 GB, then
/// wrote 38 MB) is refused from its size estimate before any code is
/// emitted, with the estimate and the limit.
#[test]
fn a_model_too_large_to_generate_is_refused_from_its_estimate() {
    let d = spintol_codegen::generate_model("chain.yaml", &chain::chain(260), &EmitOptions::default())
        .err()
        .expect("the 260-segment chain is refused");
    let m = &d[0].message;
    assert!(m.contains("operations in all") && m.contains("expected at most 1000000"), "{m}");
    let total: usize = m.split("about ").nth(1).and_then(|t| t.split(' ').next()).and_then(|t| t.parse().ok()).unwrap();
    assert!(total > spintol_codegen::emit::MAX_TOTAL_SIZE, "{m}");
}
