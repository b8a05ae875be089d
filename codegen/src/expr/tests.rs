//! Data-driven tests of the simplifier and the differentiator, written in the
//! prefix notation of [`ExprPool::display`].

use super::*;
use crate::schema::formula;

/// Parses `src` with symbols x, y, z known and returns (pool, id).
fn parse(src: &str) -> (ExprPool, ExprId, Vec<SymId>) {
    let mut pool = ExprPool::new();
    let syms: Vec<(SymId, ExprId)> = ["x", "y", "z"].iter().map(|n| pool.symbol(n)).collect();
    let lookup = |name: &str| ["x", "y", "z"].iter().position(|n| *n == name).map(|i| syms[i].1);
    let id = formula::parse(src, &mut pool, &lookup).unwrap_or_else(|e| panic!("{src}: {}", e.message));
    (pool, id, syms.iter().map(|s| s.0).collect())
}

/// Simplification: `src` builds to the same node as `expected`.
fn check(src: &str, expected: &str) {
    let (mut pool, id, _) = parse(src);
    let syms: Vec<ExprId> = (0..3).map(|i| pool.symbol_expr(SymId(i))).collect();
    let lookup = |name: &str| ["x", "y", "z"].iter().position(|n| *n == name).map(|i| syms[i]);
    let want = formula::parse(expected, &mut pool, &lookup).unwrap();
    assert_eq!(pool.display(id), pool.display(want), "{src} should simplify to {expected}");
    assert_eq!(id, want, "{src}: equal display but different nodes");
}

/// Differentiation with respect to x gives a node equal to `expected`, and
/// both agree numerically with a central difference at a few points.
fn check_diff(src: &str, expected: &str) {
    let (mut pool, id, syms) = parse(src);
    let d = pool.diff(id, syms[0]);
    let sym_nodes: Vec<ExprId> = syms.iter().map(|&s| pool.symbol_expr(s)).collect();
    let lookup = |name: &str| ["x", "y", "z"].iter().position(|n| *n == name).map(|i| sym_nodes[i]);
    let want = formula::parse(expected, &mut pool, &lookup).unwrap();
    for point in [[0.3, 0.7, -1.1], [1.9, -0.4, 0.25], [0.8, 2.0, 3.0]] {
        let got = pool.eval(d, &point);
        let exp = pool.eval(want, &point);
        assert!(
            (got - exp).abs() <= 1e-12 * (1.0 + exp.abs()),
            "{src}: d/dx = {} but expected {expected}",
            pool.display(d)
        );
        let h = 1e-5;
        let mut p1 = point;
        let mut p0 = point;
        p1[0] += h;
        p0[0] -= h;
        let fd = (pool.eval(id, &p1) - pool.eval(id, &p0)) / (2.0 * h);
        assert!((got - fd).abs() <= 1e-6 * (1.0 + fd.abs()), "{src}: derivative {got} vs finite difference {fd}");
    }
}

#[test]
fn constants_fold() {
    check("2*3+1", "7");
    check("2^10", "1024");
    check("sqrt(16)", "4");
    check("cos(0)", "1");
    check("sin(0)", "0");
    check("-(-x)", "x");
}

#[test]
fn additive_identities() {
    check("x + 0", "x");
    check("x - x", "0");
    check("x + x", "2*x");
    check("3*x - 2*x", "x");
    check("(x + y) - (y + x)", "0");
    check("x + (y + z)", "(x + y) + z");
    check("y + x", "x + y");
}

#[test]
fn multiplicative_identities() {
    check("x * 0", "0");
    check("x * 1", "x");
    check("x / x", "1");
    check("x * x", "x^2");
    check("x^2 / x", "x");
    check("(2*x) * (3*y)", "6*(x*y)");
    check("x * (y * z)", "(x * y) * z");
    check("y * x", "x * y");
    check("x^3 * x^-3", "1");
    check("(x*y)^2", "x^2 * y^2");
    check("1 / (2*x)", "0.5 / x");
}

#[test]
fn odd_and_even_functions() {
    check("sin(-x)", "-sin(x)");
    check("cos(-x)", "cos(x)");
    check("sin(-x) + sin(x)", "0");
}

#[test]
fn sharing_by_construction() {
    let mut pool = ExprPool::new();
    let (_, x) = pool.symbol("x");
    let (_, y) = pool.symbol("y");
    let a = pool.mul(x, y);
    let b = pool.mul(y, x);
    assert_eq!(a, b);
    let s1 = pool.sin(a);
    let s2 = pool.sin(b);
    assert_eq!(s1, s2);
    // Children always have smaller ids than their parents.
    for i in 0..pool.len() {
        let id = ExprId(i as u32);
        pool.for_each_child(id, |c| assert!(c < id));
    }
}

#[test]
fn derivative_rules() {
    check_diff("x", "1");
    check_diff("y", "0");
    check_diff("3*x + y", "3");
    check_diff("x*y", "y");
    check_diff("x^3", "3*x^2");
    check_diff("1/x", "-1/x^2");
    check_diff("x/y", "1/y");
    check_diff("y/x", "-y/x^2");
    check_diff("sin(x)", "cos(x)");
    check_diff("cos(x)", "-sin(x)");
    check_diff("sin(2*x)", "2*cos(2*x)");
    check_diff("sqrt(x)", "0.5/sqrt(x)");
    check_diff("sqrt(x^2 + y^2)", "x/sqrt(x^2+y^2)");
    check_diff("sin(x)*cos(x)", "cos(x)^2 - sin(x)^2");
    check_diff("(x + y)^2", "2*(x+y)");
    check_diff("x*sin(x*y)", "sin(x*y) + x*y*cos(x*y)");
}

#[test]
fn second_and_third_derivatives() {
    let (mut pool, id, s) = parse("x^4*sin(y)");
    let d1 = pool.diff(id, s[0]);
    let d2 = pool.diff(d1, s[0]);
    let d3 = pool.diff(d2, s[1]);
    let p = [0.7, 0.3, 0.0];
    let want = 12.0 * 0.7_f64.powi(2) * 0.3_f64.cos();
    assert!((pool.eval(d3, &p) - want).abs() < 1e-13);
    // Memoized: asking again gives the same node without growing the pool.
    let n = pool.len();
    assert_eq!(pool.diff(d1, s[0]), d2);
    assert_eq!(pool.len(), n);
}

#[test]
fn substitution_folds() {
    let (mut pool, id, s) = parse("x*cos(y) + sin(y)");
    let zero = pool.zero();
    let r = pool.substitute(id, &[(s[1], zero)]);
    assert_eq!(r, pool.symbol_expr(s[0]));
}

#[test]
fn depends_on_is_structural() {
    let (pool, id, s) = parse("x*cos(y)");
    assert!(pool.depends_on(id, s[0]));
    assert!(pool.depends_on(id, s[1]));
    assert!(!pool.depends_on(id, s[2]));
}

#[test]
fn trigonometric_and_root_identities() {
    check("sin(x)^2 + cos(x)^2", "1");
    check("3*sin(x)^2 + 3*cos(x)^2 + y", "y + 3");
    check("2*sin(x)^2 + 5*cos(x)^2", "5 - 3*sin(x)^2");
    check("sqrt(x)^2", "x");
    check("sqrt(x)^3", "x*sqrt(x)");
    check("sqrt(x)^-2", "1/x");
    check("x^2/sqrt(x^2)^2", "1");
}

#[test]
fn sums_inside_products_are_monic() {
    check("(2*x - 2*y)*z", "2*((x - y)*z)");
    check("(2*x - 2*y)/(x - y)", "2");
    check("(-x + y)^2", "(x - y)^2");
}
