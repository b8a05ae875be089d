//! End-to-end tests of the `spintol` command: every subcommand's JSON checked
//! against the library's own results, the error cases with their messages and
//! exit codes, and the default run's figures.
//!
//! The binary and this test are compiled separately, and LLVM may lower
//! `powi` differently in each, so numbers agree to a few ulps (1e-14
//! relative), not always bit for bit.

use serde_json::Value;
use spintol::models::{double_pendulum::DoublePendulum, governor::Governor};
use spintol::stats::monte_carlo::{McSettings, Sampler};
use spintol::stats::Tolerance;
use spintol::sweep::critical::critical_speeds;
use spintol::{Model, Study};

use crate::cli_support;
use cli_support::{json, spintol};

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()).max(1e-300)
}

#[test]
fn models_lists_the_compiled_in_models() {
    let v = json(&["models", "--json"]);
    let models = v["models"].as_array().unwrap();
    assert_eq!(models.len(), spintol::models::NAMES.len());
    let gov = models.iter().find(|m| m["name"] == "governor").unwrap();
    let params = gov["parameters"].as_array().unwrap();
    assert_eq!(params.len(), Governor::PARAMETERS.len());
    for (p, q) in params.iter().zip(Governor::PARAMETERS) {
        assert_eq!(p["name"], q.name);
        assert_eq!(p["nominal"].as_f64().unwrap(), q.nominal);
    }
    assert_eq!(gov["multipliers"].as_array().unwrap().len(), 2);
    assert!(gov["parameters"][3]["default_tolerance"]["sigma"].as_f64().unwrap() > 0.0);
}

#[test]
fn solve_matches_the_library() {
    let v = json(&["solve", "governor", "--omega", "4", "--set", "k=950", "--json"]);
    let eq = Study::new(Governor, 4.0).set("k", 950.0).unwrap().equilibrium().unwrap();
    let coords = v["coordinates"].as_array().unwrap();
    for (i, c) in coords.iter().enumerate() {
        assert!(close(c["value"].as_f64().unwrap(), eq.z[i], 1e-14), "{}", c["name"]);
    }
    assert!(close(v["multipliers"][0]["value"].as_f64().unwrap(), eq.z[3], 1e-14));
    assert_eq!(v["stability"]["verdict"], "stable");
    assert_eq!(v["iterations"].as_u64().unwrap() as usize, eq.iterations);
    assert_eq!(v["parameters"]["k"].as_f64().unwrap(), 950.0);
}

#[test]
fn tolerance_matches_the_library() {
    let v =
        json(&["tolerance", "governor", "--omega", "4", "--tol", "k=0.3%", "--mc", "2000", "--seed", "9", "--json"]);
    let st = Study::new(Governor, 4.0).tolerance("k", Tolerance::normal(3.0)).unwrap();
    let p = st.propagate().unwrap();
    let mc = st.monte_carlo(&McSettings::new(2000, 9, Sampler::Plain)).unwrap();
    let rows = v["responses"].as_array().unwrap();
    // z first, then the model's outputs (issue 22), in the library's order.
    assert_eq!(rows.len(), p.responses.len() + p.outputs.len());
    for (r, resp) in rows.iter().enumerate() {
        let lib = match p.responses.get(r) {
            Some(s) => s.clone(),
            None => p.outputs[r - p.responses.len()].clone().unwrap(),
        };
        assert!(close(resp["sigma_first_order"].as_f64().unwrap(), lib.sigma_first_order, 1e-12));
        assert!(close(resp["mean_second_order"].as_f64().unwrap(), lib.mean_second_order.unwrap(), 1e-12));
        assert!(close(resp["monte_carlo"]["sigma"].as_f64().unwrap(), mc.outputs[r].sigma, 1e-12));
    }
    assert_eq!(rows.last().unwrap()["name"], *Governor::OUTPUTS.last().unwrap().name);
    assert_eq!(v["monte_carlo"]["valid"].as_u64().unwrap(), 2000);
    assert_eq!(v["responses"][0]["contributions"][0]["term"], "k");
}

#[test]
fn sweep_matches_the_library_and_marks_bifurcations() {
    let v = json(&["sweep", "double_pendulum", "--omega", "1:8:1", "--switch", "--json"]);
    let points = v["points"].as_array().unwrap();
    assert_eq!(points.len(), 8);
    let bifs = v["bifurcations"].as_array().unwrap();
    assert_eq!(bifs[0]["kind"], "pitchfork");
    let crit = critical_speeds(&DoublePendulum, &[0.0, 0.0], &DoublePendulum::NOMINAL).unwrap();
    assert!(close(bifs[0]["omega_rad_s"].as_f64().unwrap(), crit[0], 1e-9));
    let at4 = points.iter().find(|p| p["omega_rad_s"] == 4.0).unwrap();
    let eq = Study::new(DoublePendulum, 4.0).equilibrium().unwrap();
    assert!((at4["values"]["theta1"].as_f64().unwrap() - eq.z[0]).abs() < 1e-10);
    assert_eq!(points[0]["values"]["theta1"].as_f64().unwrap(), 0.0, "below Ω_c the pendulum hangs");
}

#[test]
fn sweep_writes_csv_and_plot() {
    let dir = tempdir("sweep");
    let (csv, svg) = (dir.join("s.csv"), dir.join("s.svg"));
    let out = spintol(&[
        "sweep",
        "governor",
        "--omega",
        "1:5:1",
        "--tol",
        "k=1%",
        "--csv",
        csv.to_str().unwrap(),
        "--plot",
        svg.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(csv).unwrap();
    assert_eq!(csv.lines().count(), 6);
    // z, then the outputs (issue 22), then their σ in the same order.
    assert!(csv.starts_with(
        "omega_rad_s,d,theta2,theta3,lambda_link2,lambda_link3,r_ball,f_spring,f_link,pivot_along,pivot_across,stability,sigma_d"
    ));
    assert!(csv.lines().next().unwrap().ends_with("sigma_pivot_across"));
    let cells = |l: &str| l.split(',').count();
    assert!(csv.lines().all(|l| cells(l) == cells(csv.lines().next().unwrap())), "{csv}");
    check_svg(&std::fs::read_to_string(svg).unwrap(), 3);
}

#[test]
fn zero_and_critical_match_the_library() {
    let v = json(&["zero", "governor", "--output", "d", "--param", "m_ball", "--omega", "0.5:30", "--json"]);
    let zs = spintol::sweep::zero::zero_sensitivity_speeds(
        &Governor,
        &Governor::INITIAL_GUESS,
        &Governor::NOMINAL,
        (0.5, 30.0),
        spintol::Response::Z(0),
        5,
        200,
        &Default::default(),
    )
    .unwrap();
    let speeds = v["speeds"].as_array().unwrap();
    let zs = zs.speeds;
    assert_eq!(speeds.len(), zs.len());
    assert!(close(speeds[0]["omega_rad_s"].as_f64().unwrap(), zs[0].omega, 1e-12));
    let v = json(&["critical", "double_pendulum", "--omega", "0.5:9", "--json"]);
    let crit = critical_speeds(&DoublePendulum, &[0.0, 0.0], &DoublePendulum::NOMINAL).unwrap();
    let lin: Vec<f64> = v["from_linearized_problem"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert!(lin.iter().zip(&crit).all(|(a, b)| close(*a, *b, 1e-13)) && lin.len() == crit.len());
    assert_eq!(v["on_traced_branch"].as_array().unwrap().len(), 2);
}

/// Each error case: a one-line message that says what is accepted, and a
/// non-zero exit code (2 for usage, 1 for a failed computation), no panic.
#[test]
fn errors_are_one_line_messages_with_exit_codes() {
    let cases: &[(&[&str], i32, &str)] = &[
        (
            &["solve", "nope", "--omega", "1"],
            2,
            "unknown model `nope`; the compiled-in models are: absorber, bead_on_hoop, double_pendulum, governor, gyroscope",
        ),
        (
            &["zero", "governor", "--output", "x", "--param", "k", "--omega", "1:2"],
            2,
            "has no coordinate, multiplier or output `x`; expected one of d, theta2, theta3, lambda_link2, lambda_link3, r_ball, f_spring, f_link, pivot_along, pivot_across",
        ),
        (
            &["tolerance", "governor", "--omega", "4", "--tol", "kk=1%"],
            2,
            "has no parameter `kk`; expected one of L, a, ell, k, l0, m_ball, m_collar, g",
        ),
        (&["sweep", "governor", "--omega", "4-8"], 2, "malformed Ω range `4-8`, expected A:B:STEP"),
        (
            &["tolerance", "governor", "--omega", "4", "--tol", "k=3:beta"],
            2,
            "malformed tolerance `k=3:beta`, expected NAME=T[%][:normal[@R]|:uniform]",
        ),
        (
            &["solve", "governor", "--omega", "4", "--guess", "d=5"],
            1,
            "no equilibrium near the initial guess of `governor` at Ω = 4 rad/s",
        ),
        (&["solve", "governor", "--omega", "4", "--set", "k"], 2, "malformed assignment `k`, expected NAME=VALUE"),
    ];
    for (args, code, message) in cases {
        let out = spintol(args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(*code), "spintol {args:?}: {stderr}");
        assert!(stderr.contains(message), "spintol {args:?}: expected `{message}` in\n{stderr}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "one line: {stderr}");
        assert!(!stderr.contains("panicked"));
    }
}

fn tempdir(name: &str) -> std::path::PathBuf {
    let d = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("cli-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A well-formed SVG with at least `curves` series of data in its metadata
/// and drawn as lines or markers.
fn check_svg(svg: &str, curves: usize) {
    assert!(svg.starts_with("<svg xmlns=\"http://www.w3.org/2000/svg\"") && svg.trim_end().ends_with("</svg>"));
    let meta =
        svg.split("<metadata id=\"data\">").nth(1).and_then(|r| r.split("</metadata>").next()).expect("metadata");
    let data: Value = serde_json::from_str(
        &meta.replace("&quot;", "\"").replace("&lt;", "<").replace("&gt;", ">").replace("&amp;", "&"),
    )
    .expect("metadata is JSON");
    let series = data["series"].as_array().unwrap();
    assert!(series.len() >= curves, "{} series", series.len());
    for s in series {
        assert!(s["points"].as_array().unwrap().len() >= 2, "series {} has no data", s["label"]);
    }
    assert!(svg.contains("<polyline") || svg.contains("<circle"));
    assert!(svg.contains("[rad/s]"), "the x axis is labelled with its unit");
}

#[test]
fn default_run_writes_every_figure() {
    let dir = tempdir("default");
    let out = spintol(&["--out", dir.to_str().unwrap(), "--samples", "5000"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for section in [
        "A. Spatially rotating double pendulum",
        "B1. spring stiffness k",
        "B2. 3 % tolerances",
        "B3. ball-mass tolerance",
        "critical speeds of the hanging equilibrium",
    ] {
        assert!(stdout.contains(section), "missing section `{section}`");
    }
    let figures = [
        ("double_pendulum_equilibrium.svg", 3),
        ("double_pendulum_sigma.svg", 4),
        ("double_pendulum_mc_convergence.svg", 4),
        ("governor_equilibrium.svg", 1),
        ("governor_pendulum_angle.svg", 1),
        ("governor_sigma_b1.svg", 4),
        ("governor_mc_convergence.svg", 4),
        ("governor_sigma_b2.svg", 3),
    ];
    for (name, curves) in figures {
        let svg = std::fs::read_to_string(dir.join(name)).unwrap_or_else(|_| panic!("{name} missing"));
        check_svg(&svg, curves);
    }
}

#[test]
fn least_sigma_matches_the_library() {
    let v = json(&["least-sigma", "governor", "--output", "d", "--omega", "0.5:30", "--json"]);
    let st = Study::new(Governor, 0.5).model_tolerances();
    let lib = st.min_sigma_speed("d", 0.5..=30.0, 200).unwrap();
    assert!(close(v["omega_rad_s"].as_f64().unwrap(), lib.omega, 1e-12), "{v}");
    assert!(close(v["sigma_first_order"].as_f64().unwrap(), lib.sigma, 1e-10), "{v}");
    assert_eq!(v["tolerances"].as_array().unwrap().len(), 3);
    assert!(v["whole_range_searched"].as_bool().unwrap());
}

#[test]
fn verify_passes_every_model_and_round_trips_golden_values() {
    let v = json(&["verify", "--json"]);
    let reports = v.as_array().unwrap();
    assert_eq!(reports.len(), spintol::models::NAMES.len());
    for r in reports {
        assert_eq!(r["passed"], true, "{r}");
        // 16 functions of z, b and Ω; ten more for the outputs (issue 22),
        // which every built-in model declares; the mass and gyroscopic
        // matrices (issue 23).
        assert_eq!(r["functions"].as_array().unwrap().len(), 28, "{r}");
    }
    let dir = tempdir("verify_golden");
    let file = dir.join("governor.golden");
    let f = file.to_str().unwrap();
    let out = spintol(&["verify", "governor", "--golden", f]);
    assert_eq!(out.status.code(), Some(2), "a missing golden file is a usage error");
    assert!(spintol(&["verify", "governor", "--golden", f, "--bless"]).status.success());
    let out = spintol(&["verify", "governor", "--golden", f]);
    assert!(out.status.success());
    // As many values as the library's golden file of the governor holds.
    let lib = std::fs::read_to_string(format!("{}/tests/golden/governor.txt", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let n = lib.lines().filter(|l| !l.trim().is_empty() && !l.starts_with('#')).count();
    assert!(String::from_utf8_lossy(&out.stdout).contains(&format!("{n} values match")), "{n} values expected");
    // A changed value is caught, named, with exit code 1.
    let text = std::fs::read_to_string(&file).unwrap();
    let line = text.lines().find(|l| l.starts_with("governor d2_zp 3 ")).unwrap().to_string();
    let (key, val) = line.rsplit_once(' ').unwrap();
    let bad = format!("{key} {:.17e}", val.parse::<f64>().unwrap() * (1.0 + 1e-9));
    std::fs::write(&file, text.replace(&line, &bad)).unwrap();
    let out = spintol(&["verify", "governor", "--golden", f]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("governor d2_zp 3") && err.lines().count() == 1, "{err}");
    let out = spintol(&["verify", "nope"]);
    assert_eq!(out.status.code(), Some(2));
}

/// The command is a client of the library's front door: every `spintol::`
/// path in src/cli and src/main.rs names an item re-exported at the crate
/// root, or the documented `models`, `verify`, `bench` and `scalar`
/// modules, never a layer below (design, solve, sensitivity, stats, sweep,
/// model, linalg).
#[test]
fn the_command_uses_only_the_front_door() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = vec![root.join("src/main.rs")];
    let mut dirs = vec![root.join("src/cli")];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                files.push(p);
            }
        }
    }
    let below = ["design", "solve", "sensitivity", "stats", "sweep", "model", "linalg", "error", "study"];
    let mut found = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        for (i, line) in text.lines().enumerate() {
            let mut rest = line;
            while let Some(at) = rest.find("spintol::") {
                rest = &rest[at + "spintol::".len()..];
                let segment: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
                if below.contains(&segment.as_str()) {
                    found.push(format!("{}:{}: spintol::{segment}", f.display(), i + 1));
                }
            }
        }
    }
    assert!(files.len() > 10, "{files:?}");
    assert!(found.is_empty(), "the command reaches below the front door:\n{}", found.join("\n"));
}
