//! Data-driven tests of the simplifier and the differentiator, written in the
//! prefix notation of [`ExprPool::display`].

use super::*;
use crate::schema::formula;

/// Parses `src` with symbols x, y, z known and returns (pool, id).
fn parse(src: &str) -> (ExprPool, ExprId, Vec<SymId>) {
    parse_in(ExprPool::new(), src)
}

fn parse_in(mut pool: ExprPool, src: &str) -> (ExprPool, ExprId, Vec<SymId>) {
    let syms: Vec<(SymId, ExprId)> = ["x", "y", "z"].iter().map(|n| pool.symbol(n)).collect();
    let lookup = |name: &str| ["x", "y", "z"].iter().position(|n| *n == name).map(|i| syms[i].1);
    let id = formula::parse(src, &mut pool, &lookup).unwrap_or_else(|e| panic!("{src}: {}", e.message));
    (pool, id, syms.iter().map(|s| s.0).collect())
}

/// Simplification: `src` builds to the same node as `expected`.
fn check(src: &str, expected: &str) {
    check_in(ExprPool::new(), src, expected)
}

/// [`check`] in a pool that flattens every sum and product.
fn check_flat(src: &str, expected: &str) {
    let mut pool = ExprPool::new();
    pool.set_flattening(usize::MAX, usize::MAX);
    check_in(pool, src, expected)
}

fn check_in(pool: ExprPool, src: &str, expected: &str) {
    let (mut pool, id, _) = parse_in(pool, src);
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
    check("y + x", "x + y");
    check("x + (2 + y)", "x + y + 2");
    check("x + y - x", "y");
    check_flat("x + (y + z)", "(x + y) + z");
    check_flat("(x + y + z) - (x + y)", "z");
}

#[test]
fn large_inner_sums_stay_shared() {
    // By default a sum of more than FLATTEN_MAX terms stays one term of an
    // enclosing sum: s + w is two terms, not four, and shares s.
    let (mut pool, s, syms) = parse("x + y + z");
    let (_, w) = pool.symbol("w");
    let t = pool.add(s, w);
    match pool.node(t) {
        Node::Add(_, terms) => {
            assert_eq!(terms.len(), 2);
            assert!(terms.iter().any(|&(e, _)| e == s));
        }
        other => panic!("expected a sum, got {other:?}"),
    }
    // Still exact: the derivative and the value are those of x + y + z + w.
    assert_eq!(pool.diff(t, syms[0]), pool.one());
    let vals = [1.0, 2.0, 3.0, 4.0];
    assert_eq!(pool.eval(t, &vals), 10.0);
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
    check_flat("x * (y * z)", "(x * y) * z");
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

/// Reverse mode (one sweep) and forward mode along a direction agree with
/// per-symbol derivatives, on expressions with shared subexpressions.
#[test]
fn gradient_and_tangent_match_per_symbol_derivatives() {
    for src in [
        "x*sin(x*y) + cos(y*z)^2 / (1 + x^2)",
        "sqrt(x^2 + y^2 + z^2) * (x - y)^3",
        "(x + y + z)^2 * sin(x + y + z) - x*y*z",
        "3",
        "y*z",
    ] {
        let (mut pool, id, s) = parse(src);
        let grad = pool.gradient(id, &s);
        let per: Vec<ExprId> = s.iter().map(|&x| pool.diff(id, x)).collect();
        let dir: Vec<ExprId> = [0.3, -1.2, 0.7].iter().map(|&c| pool.num(c)).collect();
        let seeds: Vec<(SymId, ExprId)> = s.iter().copied().zip(dir.iter().copied()).collect();
        let tan = pool.tangent(&[id], &seeds)[0];
        for point in [[0.3, 0.7, -1.1], [1.9, -0.4, 0.25]] {
            let mut directional = 0.0;
            for k in 0..3 {
                let (g, p) = (pool.eval(grad[k], &point), pool.eval(per[k], &point));
                assert!((g - p).abs() <= 1e-13 * (1.0 + p.abs()), "{src}: gradient {k} {g} vs {p}");
                directional += p * [0.3, -1.2, 0.7][k];
            }
            let t = pool.eval(tan, &point);
            assert!(
                (t - directional).abs() <= 1e-13 * (1.0 + directional.abs()),
                "{src}: tangent {t} vs {directional}"
            );
        }
    }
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
    check("sqrt(x^2)^2", "x^2");
    check("sqrt(x^4*y^2)^2", "x^4*y^2");
    check("sqrt(x)^3", "x*sqrt(x)");
    check("sqrt(x)^-2", "1/x");
    check("x^2/sqrt(x^2)^2", "1");
}

#[test]
fn roots_of_squares_are_absolute_values() {
    let (mut pool, id, s) = parse("sqrt(x^2 * y^4)");
    let (x, y) = (pool.symbol_expr(s[0]), pool.symbol_expr(s[1]));
    let (ax, ay) = (pool.abs(x), pool.abs(y));
    let want = pool.product(&[(ax, 1), (ay, 2)]);
    assert_eq!(pool.display(id), pool.display(want));
    for p in [[-0.7, 1.3, 0.0], [0.2, -2.0, 0.0]] {
        assert_eq!(pool.eval(id, &p), (p[0] * p[0] * p[1].powi(4)).sqrt());
    }
    // d|x|/dx = x/|x| away from 0.
    let d = pool.diff(id, s[0]);
    assert!((pool.eval(d, &[-0.5, 2.0, 0.0]) + 4.0).abs() < 1e-15);
}

#[test]
fn sums_inside_products_are_monic() {
    check("(2*x - 2*y)*z", "2*((x - y)*z)");
    check("(2*x - 2*y)/(x - y)", "2");
    check("(-x + y)^2", "(x - y)^2");
}

/// A random expression, built both through the simplifying constructors and
/// as a plain closure tree, for property tests: simplification must not
/// change values, and derivatives must match finite differences.
enum Tree {
    X,
    Y,
    C(f64),
    Add(Box<Tree>, Box<Tree>),
    Sub(Box<Tree>, Box<Tree>),
    Mul(Box<Tree>, Box<Tree>),
    /// a / (b² + 1): never divides by zero.
    Div(Box<Tree>, Box<Tree>),
    Sin(Box<Tree>),
    Cos(Box<Tree>),
    /// √(a² + 1)
    Sqrt(Box<Tree>),
    Pow(Box<Tree>, i32),
}

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

fn random_tree(rng: &mut Rng, depth: u32) -> Tree {
    let leaf = depth == 0 || rng.below(4) == 0;
    if leaf {
        return match rng.below(3) {
            0 => Tree::X,
            1 => Tree::Y,
            _ => Tree::C([-2.0, -1.0, 0.0, 0.5, 1.0, 2.0, 3.0][rng.below(7) as usize]),
        };
    }
    let op = rng.below(9);
    let mut sub = || Box::new(random_tree(rng, depth - 1));
    match op {
        0 => Tree::Add(sub(), sub()),
        1 => Tree::Sub(sub(), sub()),
        2 => Tree::Mul(sub(), sub()),
        3 => Tree::Div(sub(), sub()),
        4 => Tree::Sin(sub()),
        5 => Tree::Cos(sub()),
        6 => Tree::Sqrt(sub()),
        7 => Tree::Pow(sub(), 2),
        _ => Tree::Pow(sub(), 3),
    }
}

fn value(t: &Tree, x: f64, y: f64) -> f64 {
    match t {
        Tree::X => x,
        Tree::Y => y,
        Tree::C(c) => *c,
        Tree::Add(a, b) => value(a, x, y) + value(b, x, y),
        Tree::Sub(a, b) => value(a, x, y) - value(b, x, y),
        Tree::Mul(a, b) => value(a, x, y) * value(b, x, y),
        Tree::Div(a, b) => value(a, x, y) / (value(b, x, y).powi(2) + 1.0),
        Tree::Sin(a) => value(a, x, y).sin(),
        Tree::Cos(a) => value(a, x, y).cos(),
        Tree::Sqrt(a) => (value(a, x, y).powi(2) + 1.0).sqrt(),
        Tree::Pow(a, n) => value(a, x, y).powi(*n),
    }
}

/// Magnitude of the terms met while evaluating (for a cancellation-aware tolerance).
fn magnitude(t: &Tree, x: f64, y: f64) -> f64 {
    match t {
        Tree::X => x.abs(),
        Tree::Y => y.abs(),
        Tree::C(c) => c.abs(),
        Tree::Add(a, b) | Tree::Sub(a, b) => magnitude(a, x, y) + magnitude(b, x, y),
        Tree::Mul(a, b) => magnitude(a, x, y) * magnitude(b, x, y),
        Tree::Div(a, b) => magnitude(a, x, y) / (value(b, x, y).powi(2) + 1.0),
        Tree::Sin(_) | Tree::Cos(_) => 1.0,
        Tree::Sqrt(a) => (magnitude(a, x, y).powi(2) + 1.0).sqrt(),
        Tree::Pow(a, n) => magnitude(a, x, y).powi(*n),
    }
}

fn build(t: &Tree, pool: &mut ExprPool, x: ExprId, y: ExprId) -> ExprId {
    match t {
        Tree::X => x,
        Tree::Y => y,
        Tree::C(c) => pool.num(*c),
        Tree::Add(a, b) => {
            let (a, b) = (build(a, pool, x, y), build(b, pool, x, y));
            pool.add(a, b)
        }
        Tree::Sub(a, b) => {
            let (a, b) = (build(a, pool, x, y), build(b, pool, x, y));
            pool.sub(a, b)
        }
        Tree::Mul(a, b) => {
            let (a, b) = (build(a, pool, x, y), build(b, pool, x, y));
            pool.mul(a, b)
        }
        Tree::Div(a, b) => {
            let (a, b) = (build(a, pool, x, y), build(b, pool, x, y));
            let b2 = pool.powi(b, 2);
            let one = pool.one();
            let den = pool.add(b2, one);
            pool.div(a, den)
        }
        Tree::Sin(a) => {
            let a = build(a, pool, x, y);
            pool.sin(a)
        }
        Tree::Cos(a) => {
            let a = build(a, pool, x, y);
            pool.cos(a)
        }
        Tree::Sqrt(a) => {
            let a = build(a, pool, x, y);
            let a2 = pool.powi(a, 2);
            let one = pool.one();
            let s = pool.add(a2, one);
            pool.sqrt(s)
        }
        Tree::Pow(a, n) => {
            let a = build(a, pool, x, y);
            pool.powi(a, *n)
        }
    }
}

#[test]
fn simplification_preserves_values_and_derivatives_match_differences() {
    let mut rng = Rng(0x2545_F491_4F6C_DD1D);
    let mut checked = 0;
    for _ in 0..400 {
        let tree = random_tree(&mut rng, 4);
        let mut pool = ExprPool::new();
        let (sx, x) = pool.symbol("x");
        let (_, y) = pool.symbol("y");
        let id = build(&tree, &mut pool, x, y);
        let dx = pool.diff(id, sx);
        let dxx = pool.diff(dx, sx);
        for (px, py) in [(0.37, -0.81), (1.3, 0.4), (-0.6, 1.7)] {
            let want = value(&tree, px, py);
            let scale = magnitude(&tree, px, py).max(1e-300);
            if !want.is_finite() || scale > 1e12 {
                continue;
            }
            let got = pool.eval(id, &[px, py]);
            assert!((got - want).abs() <= 1e-12 * scale, "value of {}: {got} vs {want}", pool.display(id));
            // Richardson-extrapolated central difference of the tree itself.
            let h = 1e-3;
            let d = |h: f64| (value(&tree, px + h, py) - value(&tree, px - h, py)) / (2.0 * h);
            let fd = (4.0 * d(h / 2.0) - d(h)) / 3.0;
            let exact = pool.eval(dx, &[px, py]);
            assert!(
                (exact - fd).abs() <= 1e-6 * (1.0 + fd.abs()) * scale.max(1.0),
                "d/dx of {}: {exact} vs {fd}",
                pool.display(id)
            );
            let d1 = |h: f64| (pool.eval(dx, &[px + h, py]) - pool.eval(dx, &[px - h, py])) / (2.0 * h);
            let fd2 = (4.0 * d1(h / 2.0) - d1(h)) / 3.0;
            let exact2 = pool.eval(dxx, &[px, py]);
            assert!(
                (exact2 - fd2).abs() <= 1e-6 * (1.0 + fd2.abs()) * scale.max(1.0),
                "d²/dx² of {}: {exact2} vs {fd2}",
                pool.display(id)
            );
            checked += 1;
        }
        // Children precede parents in every pool.
        for i in 0..pool.len() {
            let node = ExprId(i as u32);
            pool.for_each_child(node, |c| assert!(c < node));
        }
    }
    assert!(checked > 600, "only {checked} points checked");
}
