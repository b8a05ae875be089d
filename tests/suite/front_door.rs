//! Issue 20, the front door: results and options by name, one range
//! convention, the state at rest with its multipliers, typed reasons in
//! errors, and checks made at the call that used to fail later.

use spintol::models::double_pendulum::DoublePendulum;
use spintol::models::governor::Governor;
use spintol::test_models::porter::Porter;
use spintol::{AllocateOptions, Error, Model, SweepOptions, Tolerance};

/// The rest state of a loaded linkage: q = 0 with the multiplier that
/// carries the sleeve. z = 0 (λ = 0, what `from_rest` used to start from) is
/// no equilibrium of it; the rest guess is one, at every speed, and its
/// linearized critical speed is the closed form
/// Ω_c² = ((m + 2M) g − 2k (2L − l0))/(m L) of tests/models/porter.yaml.
#[test]
fn the_rest_state_of_a_loaded_linkage_has_its_multipliers() {
    let [l, m, big_m, k, l0, g] = Porter::NOMINAL;
    let st = Porter::study(1.0).with_rest_guess().expect("q = 0 is a rest state");
    let z = *st.guess_values();
    assert_eq!(&z[..Porter::NQ], &[0.0; 2][..]);
    // The link (a distance constraint, whose multiplier is its force)
    // carries the spring's pull k (2L − l0) less the sleeve's weight M g.
    let carried = k * (2.0 * l - l0) - big_m * g;
    assert!((z[Porter::NQ].abs() - carried.abs()).abs() < 1e-9, "λ = {} vs {carried}", z[Porter::NQ]);
    let mut f = [0.0; 3];
    Porter.residual(&[0.0; 3], &Porter::NOMINAL, 1.0, &mut f);
    assert!((f[1].abs() - carried.abs()).abs() < 1e-9, "z = 0 is no equilibrium: {f:?}");
    for w in [0.0, 1.0, 5.0] {
        Porter.residual(&z, &Porter::NOMINAL, w, &mut f);
        assert!(f.iter().all(|x| x.abs() < 1e-12), "Ω = {w}: {f:?}");
    }
    let wc = (((m + 2.0 * big_m) * g - 2.0 * k * (2.0 * l - l0)) / (m * l)).sqrt();
    let lin = st.linearized_critical_speeds().unwrap();
    assert_eq!(lin.len(), 1);
    assert!((lin[0] - wc).abs() < 1e-9 * wc, "{} vs {wc}", lin[0]);
    let found = st.critical_speeds(1.0..=10.0).unwrap();
    assert!(found.from_rest_state && found.disagreements.is_empty(), "{found:?}");
    assert_eq!(found.range, (1.0, 10.0));
    assert_eq!(found.start, z);
    assert!((found.linearized.as_ref().unwrap()[0] - wc).abs() < 1e-9 * wc);
}

/// Where q = 0 does not close the constraints, the rest guess says so
/// instead of tracing from somewhere else.
#[test]
fn a_rest_guess_that_is_no_rest_state_is_an_error() {
    match Governor::study(1.0).with_rest_guess() {
        Err(Error::NotARestState { reason: spintol::NotRestReason::NotAnEquilibrium { equation, .. } }) => {
            assert!(equation < 5)
        }
        other => panic!("expected no rest state, got {other:?}"),
    }
}

/// Allocation options by name, results by name; a name that is not a
/// parameter, not allocated or given twice is refused at the call.
#[test]
fn allocation_options_and_results_are_by_name() {
    let st = Governor::study(4.0);
    let opts = AllocateOptions::new().cost("k", 0.0, 2.0, 1.0).max("a", 8e-4);
    let al = st.allocate("d", 1e-3, 0.9973, &["a", "k"], &opts).unwrap();
    let names: Vec<&str> = al.allocated.iter().map(|a| a.name()).collect();
    assert_eq!(names, ["a", "k"]);
    assert!(al.allocated[0].half_width <= 8e-4 * (1.0 + 1e-12), "{:?}", al.allocated[0]);
    // Without bounds the cost acts: for costs B_i/T_i (k_i = 1) the Lagrange
    // conditions give one multiplier μ = B_i c_i² / (2 g_i² T_i³) for all i
    // (c_i = 3 for both normal tolerances), so B = 2 on k shows in its T.
    let al = st.allocate("d", 1e-3, 0.9973, &["a", "k"], &AllocateOptions::new().cost("k", 0.0, 2.0, 1.0)).unwrap();
    let mu = |x: &spintol::Allocated, b: f64| b / (x.gradient * x.gradient * x.half_width.powi(3));
    let (a, kk) = (&al.allocated[0], &al.allocated[1]);
    assert!(a.at_bound.is_none() && kk.at_bound.is_none(), "{al:?}");
    assert!((mu(a, 1.0) / mu(kk, 2.0) - 1.0).abs() < 1e-6, "{} vs {}", mu(a, 1.0), mu(kk, 2.0));
    let bad = |o: AllocateOptions| st.allocate("d", 1e-3, 0.9973, &["a", "k"], &o).unwrap_err();
    assert!(matches!(bad(AllocateOptions::new().cost("nope", 0.0, 1.0, 1.0)), Error::UnknownName { .. }));
    let e = bad(AllocateOptions::new().max("m_ball", 1e-3)).to_string();
    assert!(e.contains("`m_ball`: it is not allocated"), "{e}");
    let e = bad(AllocateOptions::new().min("a", 1e-5).min("a", 2e-5)).to_string();
    assert!(e.contains("twice"), "{e}");
}

/// A placement's adjusted parameters and a sweep's points read by name.
#[test]
fn placements_and_branch_points_read_by_name() {
    let p = Governor::study(10.0).place("d", "m_ball", &["L"], None).unwrap();
    assert_eq!(p.adjusted[0].name(), "L");
    let st = DoublePendulum::study(3.0).tolerance_percent("L1", 0.3).unwrap();
    let sw = st.sweep(5.0, &SweepOptions::grid(0.5).with_sigma()).unwrap();
    let pt = &sw.points[1];
    assert_eq!(pt.value("theta2").unwrap(), pt.z[1]);
    assert_eq!(pt.sigma_of("theta1").unwrap(), Some(pt.sigma.unwrap()[0]));
    assert!(matches!(pt.value("theta3"), Err(Error::UnknownName { .. })));
}

/// A correlation is checked where it is set: with a uniform tolerance, or
/// one that makes the correlations no correlation matrix.
#[test]
fn correlations_are_checked_at_the_call() {
    let st = Governor::study(4.0).tolerance("a", Tolerance::uniform(1e-3)).unwrap();
    let st = st.tolerance_percent("k", 1.0).unwrap().tolerance_percent("L", 1.0).unwrap();
    let e = st.clone().correlate("a", "k", 0.5).unwrap_err().to_string();
    assert!(e.contains("uniform"), "{e}");
    let st = st.tolerance_percent("a", 1.0).unwrap();
    let st = st.correlate("a", "k", 0.5).unwrap().correlate("k", "L", 0.5).unwrap();
    // det [[1, .5, −.9], [.5, 1, .5], [−.9, .5, 1]] = −0.76.
    let e = st.clone().correlate("a", "L", -0.9).unwrap_err().to_string();
    assert!(e.contains("positive definite"), "{e}");
    // And a uniform tolerance on a correlated parameter.
    let e = st.tolerance("k", Tolerance::uniform(1.0)).unwrap_err().to_string();
    assert!(e.contains("correlated with"), "{e}");
}

/// A spec far beyond the output's scale overflows: a numeric failure with
/// its own variant, not a bad argument, and no flag name in the message.
#[test]
fn an_overflow_is_its_own_error() {
    let e = Governor::study(4.0).allocate("d", 1e300, 0.9973, &["a", "k", "m_ball"], &AllocateOptions::new());
    match e {
        Err(Error::Overflow { parameter: Some(p), .. }) => assert!(["a", "k", "m_ball"].contains(&p)),
        other => panic!("expected an overflow, got {other:?}"),
    }
}

/// The modules of a crate's source tree (`sweep/continuation`, `stats`,
/// ``  for lib.rs) with their code: comments and test modules removed.
fn modules(root: &std::path::Path, skip: &[&str]) -> Vec<(String, String)> {
    fn walk(dir: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    let mut files = Vec::new();
    walk(root, &mut files);
    let mut mods = Vec::new();
    for f in files {
        let rel = f.strip_prefix(root).unwrap().with_extension("");
        let mut name = rel.to_string_lossy().replace('\\', "/");
        for tail in ["/mod", "lib", "main"] {
            if name == tail || name.ends_with(tail) && tail == "/mod" {
                name.truncate(name.len() - tail.len());
            }
        }
        if skip.iter().any(|s| name == *s || name.starts_with(&format!("{s}/"))) {
            continue;
        }
        let text = std::fs::read_to_string(&f).unwrap();
        let text = text.split("#[cfg(test)]").next().unwrap();
        let code: String = text.lines().map(|l| l.split("//").next().unwrap()).collect::<Vec<_>>().join("\n");
        mods.push((name, code));
    }
    mods
}

/// The paths a module's code names from the crate root (`crate::a::b`,
/// `crate::{a, b::c}`, `super::x` resolved against the module).
fn crate_paths(module: &str, code: &str) -> Vec<Vec<String>> {
    fn ident_path(s: &str) -> Vec<String> {
        let mut out = Vec::new();
        for seg in s.split("::") {
            let id: String = seg.trim().chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
            if id.is_empty() {
                break;
            }
            out.push(id);
            if !seg.trim().chars().all(|c| c.is_alphanumeric() || c == '_') {
                break;
            }
        }
        out
    }
    fn group(s: &str) -> Vec<String> {
        // The items of `{a, b::{c, d}}` at depth one, each a path text.
        let (mut depth, mut cur, mut items) = (0, String::new(), Vec::new());
        for ch in s.chars() {
            match ch {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        items.push(std::mem::take(&mut cur));
                        break;
                    }
                }
                ',' if depth == 1 => items.push(std::mem::take(&mut cur)),
                _ => {}
            }
            if depth >= 1 && !(ch == '{' && depth == 1) && !(ch == ',' && depth == 1) {
                cur.push(ch);
            }
        }
        items
    }
    let parent: Vec<String> = module.split('/').filter(|s| !s.is_empty()).map(String::from).collect();
    let mut paths = Vec::new();
    for (prefix, base) in [("crate::", Vec::new()), ("super::", parent[..parent.len().saturating_sub(1)].to_vec())] {
        let mut rest = code;
        while let Some(i) = rest.find(prefix) {
            let before = rest[..i].chars().last();
            let after = &rest[i + prefix.len()..];
            rest = after;
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == '$') {
                continue;
            }
            let items = if after.starts_with('{') { group(after) } else { vec![after.to_string()] };
            for item in items {
                let mut p = base.clone();
                p.extend(ident_path(&item));
                if p.len() > base.len() {
                    paths.push(p);
                }
            }
        }
    }
    paths
}

/// Module edges of a crate (module → modules whose items it names), with
/// every reference to a root re-export (`crate::Study`) reported: inside a
/// crate, code names the module that defines an item.
fn module_graph(root: &str, skip: &[&str]) -> (Vec<String>, Vec<(usize, usize)>, Vec<String>) {
    let mods = modules(std::path::Path::new(root), skip);
    let names: Vec<String> = mods.iter().map(|m| m.0.clone()).collect();
    let (mut edges, mut root_refs) = (Vec::new(), Vec::new());
    for (i, (name, code)) in mods.iter().enumerate() {
        for p in crate_paths(name, code) {
            // The longest prefix of the path that is a module.
            let target = (1..=p.len()).rev().map(|n| p[..n].join("/")).find(|m| names.contains(m));
            match target {
                Some(t) => {
                    let j = names.iter().position(|n| *n == t).unwrap();
                    if j != i && !edges.contains(&(i, j)) {
                        edges.push((i, j));
                    }
                }
                None if skip.contains(&p[0].as_str()) => {}
                None if p[0].chars().next().is_some_and(char::is_uppercase) || names.contains(&String::new()) => {
                    root_refs.push(format!("{root}/{name}: crate::{}", p.join("::")))
                }
                None => {}
            }
        }
    }
    (names, edges, root_refs)
}

/// Issue 20: no circle among the modules of either crate, no module naming
/// an item of one of its ancestors (a back-arrow: `emit/mod.rs` calling
/// into codegen's lib.rs, `sweep/zero.rs` into `sweep/mod.rs`), and no
/// module naming the crate root's re-exports instead of the module that
/// defines the item.
#[test]
fn the_module_graph_has_no_circle_and_no_back_arrow() {
    let root = env!("CARGO_MANIFEST_DIR");
    for (dir, skip) in
        [(format!("{root}/src"), vec!["cli", "models", "test_models"]), (format!("{root}/codegen/src"), vec![])]
    {
        let (names, edges, root_refs) = module_graph(&dir, &skip);
        assert!(root_refs.is_empty(), "root re-exports named inside the crate: {root_refs:#?}");
        let label = |i: usize| if names[i].is_empty() { "<root>".to_string() } else { names[i].clone() };
        let back: Vec<String> = edges
            .iter()
            .filter(|&&(i, j)| names[j].is_empty() || names[i].starts_with(&format!("{}/", names[j])))
            .map(|&(i, j)| format!("{} -> {}", label(i), label(j)))
            .collect();
        assert!(back.is_empty(), "{dir}: back-arrows {back:#?}");
        // Depth-first search for a cycle.
        let n = names.len();
        let mut state = vec![0u8; n];
        fn visit(v: usize, edges: &[(usize, usize)], state: &mut [u8], path: &mut Vec<usize>) -> Option<Vec<usize>> {
            state[v] = 1;
            path.push(v);
            for &(_, w) in edges.iter().filter(|e| e.0 == v) {
                if state[w] == 1 {
                    let k = path.iter().position(|&x| x == w).unwrap();
                    return Some(path[k..].to_vec());
                }
                if state[w] == 0 {
                    if let Some(c) = visit(w, edges, state, path) {
                        return Some(c);
                    }
                }
            }
            state[v] = 2;
            path.pop();
            None
        }
        for v in 0..n {
            if state[v] == 0 {
                if let Some(c) = visit(v, &edges, &mut state, &mut Vec::new()) {
                    let c: Vec<String> = c.into_iter().map(label).collect();
                    panic!("{dir}: a circle of modules: {}", c.join(" -> "));
                }
            }
        }
        assert!(edges.len() > 20, "{dir}: the graph was read ({} edges)", edges.len());
    }
}
