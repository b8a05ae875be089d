//! The generator-scaling benchmark: the rotating cantilever of
//! examples/chain.rs for several segment counts n, each generated, built as a
//! crate of its own and run, with the growth exponents fitted.
//!
//! ```text
//! cargo run --release --example scaling -- 4 8 16 32 50 100
//! ```
//!
//! For each n it measures, on this machine:
//! - generation in-process (release profile, a child process per n, so that
//!   its peak memory is its own);
//! - a scratch crate under `target/scaling/` whose build script generates
//!   the chain with the documented profile settings (the generator optimised
//!   inside the build script): the build script's time and peak memory, and
//!   the rest of `cargo build --release` (rustc on the generated code);
//! - the generated file's size and every function's operation count;
//! - residual, Jacobian and solve times of the compiled model (medians).
//!
//! It prints a Markdown table (docs/benchmarks.md holds one) and the
//! exponents of power laws fitted to the n ≥ 16 rows. `--no-build` skips the
//! crates (generation only); `--code` generates every function as
//! straight-line code (`EmitOptions::tape_above(None)`), for the comparison
//! with tapes.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

#[path = "chain.rs"]
#[allow(dead_code)]
mod chain;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let code = args.iter().any(|a| a == "--code");
    if let [flag, n, ..] = args.as_slice() {
        if flag == "--generate" {
            generate_one(n.parse().expect("n"), code);
            return;
        }
    }
    let build = !args.iter().any(|a| a == "--no-build");
    let ns: Vec<usize> = args.iter().filter_map(|a| a.parse().ok()).collect();
    let ns = if ns.is_empty() { vec![4, 8, 16, 32, 50, 100] } else { ns };
    let mut rows = Vec::new();
    for &n in &ns {
        eprintln!("n = {n}: generating");
        let g = run_generate(n, code);
        let b = if build {
            eprintln!("n = {n}: building");
            Some(build_and_run(n, code))
        } else {
            None
        };
        rows.push((n, g, b));
    }
    print_table(&rows);
}

/// What generation of one chain gave.
struct Generated {
    seconds: f64,
    peak_mb: f64,
    bytes: usize,
    lines: usize,
    ops: Vec<(String, u64)>,
}

impl Generated {
    fn op(&self, name: &str) -> u64 {
        self.ops.iter().find(|(n, _)| n == name).map_or(0, |o| o.1)
    }
}

/// What building and running one chain's crate gave.
struct Built {
    script_seconds: f64,
    script_peak_mb: f64,
    rustc_seconds: f64,
    residual_us: f64,
    jacobian_us: f64,
    solve_us: f64,
    iterations: usize,
}

/// Child process: generate the n-chain and print one line of measurements.
fn generate_one(n: usize, code: bool) {
    let yaml = chain::chain(n);
    let t = Instant::now();
    let opts = options(code);
    let m = spintol_codegen::generate_model("chain.yaml", &yaml, &opts)
        .unwrap_or_else(|d| panic!("chain {n} rejected: {}", d[0]));
    let seconds = t.elapsed().as_secs_f64();
    let ops: Vec<String> = m.ops.iter().map(|(f, c)| format!("{f}={}", c.total())).collect();
    println!("{seconds} {} {} {} {}", peak_kib() / 1024.0, m.source.len(), m.source.lines().count(), ops.join(","));
}

/// The generator's options: the defaults, or with no tapes.
fn options(code: bool) -> spintol_codegen::EmitOptions {
    let o = spintol_codegen::EmitOptions::default();
    if code {
        o.tape_above(None)
    } else {
        o
    }
}

fn run_generate(n: usize, code: bool) -> Generated {
    let exe = std::env::current_exe().expect("own path");
    let mut args = vec!["--generate".to_string(), n.to_string()];
    if code {
        args.push("--code".into());
    }
    let out = Command::new(exe).args(&args).output().expect("run the generator");
    assert!(out.status.success(), "generation failed: {}", String::from_utf8_lossy(&out.stderr));
    let line = String::from_utf8_lossy(&out.stdout).to_string();
    let f: Vec<&str> = line.split_whitespace().collect();
    let ops = f[4]
        .split(',')
        .map(|kv| {
            let (k, v) = kv.split_once('=').expect("name=ops");
            (k.to_string(), v.parse().expect("ops"))
        })
        .collect();
    Generated {
        seconds: f[0].parse().expect("seconds"),
        peak_mb: f[1].parse().expect("memory"),
        bytes: f[2].parse().expect("bytes"),
        lines: f[3].parse().expect("lines"),
        ops,
    }
}

/// Peak resident memory of this process (Linux), in KiB.
fn peak_kib() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find(|l| l.starts_with("VmHWM:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(f64::NAN)
}

const BUILD_RS: &str = r#"fn main() {
    let t = std::time::Instant::now();
    if let Err(d) = spintol_codegen::EmitOptions::new()OPTIONS.compile_models("models") {
        eprintln!("{d}");
        std::process::exit(1);
    }
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let kib = status.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| l.split_whitespace().nth(1)).unwrap_or("0");
    std::fs::write("generation.txt", format!("{} {}", t.elapsed().as_secs_f64(), kib)).unwrap();
}
"#;

const MAIN_RS: &str = r#"pub mod models {
    include!(concat!(env!("OUT_DIR"), "/models.rs"));
}
use models::chain::{Chain, NP, NZ};
use spintol::Model;
use std::hint::black_box;

/// Median seconds per call over 11 batches of at least 20 ms each.
fn time(mut f: impl FnMut()) -> f64 {
    let mut reps = 1u64;
    loop {
        let t = std::time::Instant::now();
        for _ in 0..reps { f(); }
        if t.elapsed().as_secs_f64() > 0.02 { break; }
        reps *= 2;
    }
    let mut samples: Vec<f64> = (0..11).map(|_| {
        let t = std::time::Instant::now();
        for _ in 0..reps { f(); }
        t.elapsed().as_secs_f64() / reps as f64
    }).collect();
    samples.sort_by(f64::total_cmp);
    samples[5]
}

fn main() {
    let m = Chain;
    let (z, b, w) = (Chain::INITIAL_GUESS, Chain::NOMINAL, 2.0);
    let mut f = [0.0; NZ];
    let mut j = Box::new([[0.0; NZ]; NZ]);
    let tr = time(|| m.residual(black_box(&z), black_box(&b), black_box(w), &mut f));
    let tj = time(|| m.jacobian(black_box(&z), black_box(&b), black_box(w), &mut j));
    let settings = spintol::solve::Settings::default();
    let eq = spintol::solve::solve(&m, &z, &b, w, &settings).expect("the chain solves at 2 rad/s");
    let ts = time(|| { black_box(spintol::solve::solve(&m, &z, &b, black_box(w), &settings).ok()); });
    let _: [f64; NP] = b;
    println!("{} {} {} {}", tr * 1e6, tj * 1e6, ts * 1e6, eq.iterations);
}
"#;

/// The profile settings docs/architecture.md gives for crates that generate
/// large models in their build scripts (every build dependency optimised).
const PROFILES: &str = "[profile.release.build-override]\nopt-level = 3\n";

fn scaling_dir() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("target"));
    target.join("scaling")
}

/// Writes the scratch crate of the n-chain and returns its directory.
fn scratch_crate(name: &str, n: usize, code: bool) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = scaling_dir().join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("models")).expect("scratch directory");
    std::fs::create_dir_all(dir.join("src")).expect("scratch directory");
    let toml = format!(
        "[package]\nname = \"{name}\"\nversion = \"0.0.0\"\nedition = \"2021\"\n\n[dependencies]\nspintol = {{ path = {:?}, default-features = false }}\n\n[build-dependencies]\nspintol-codegen = {{ path = {:?} }}\n\n{PROFILES}\n[workspace]\n",
        root.display().to_string(),
        root.join("codegen").display().to_string()
    );
    std::fs::write(dir.join("Cargo.toml"), toml).expect("write");
    std::fs::copy(root.join("Cargo.lock"), dir.join("Cargo.lock")).expect("copy Cargo.lock");
    let build_rs = BUILD_RS.replace("OPTIONS", if code { ".tape_above(None)" } else { "" });
    std::fs::write(dir.join("build.rs"), build_rs).expect("write");
    std::fs::write(dir.join("src/main.rs"), MAIN_RS).expect("write");
    std::fs::write(dir.join("models/chain.yaml"), chain::chain(n)).expect("write");
    dir
}

/// `cargo build --release` of a scratch crate; its wall time.
fn cargo_build(dir: &Path) -> f64 {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string());
    let t = Instant::now();
    let out = Command::new(&cargo)
        .args(["build", "--release", "--offline", "--quiet"])
        .current_dir(dir)
        .env("CARGO_TARGET_DIR", scaling_dir().join("target"))
        .output()
        .expect("cargo");
    assert!(out.status.success(), "{} failed to build:\n{}", dir.display(), String::from_utf8_lossy(&out.stderr));
    t.elapsed().as_secs_f64()
}

fn build_and_run(n: usize, code: bool) -> Built {
    // The dependencies first, through a one-segment chain: their compile
    // time is not the model's.
    static WARM: std::sync::Once = std::sync::Once::new();
    WARM.call_once(|| {
        cargo_build(&scratch_crate("chain_warmup", 1, false));
    });
    let name = if code { format!("chain_{n}_code") } else { format!("chain_{n}") };
    let dir = scratch_crate(&name, n, code);
    let total = cargo_build(&dir);
    let report = std::fs::read_to_string(dir.join("generation.txt")).expect("the build script's report");
    let r: Vec<f64> = report.split_whitespace().map(|v| v.parse().expect("number")).collect();
    let exe = scaling_dir().join("target").join("release").join(&name);
    let run = Command::new(exe).output().expect("run the chain");
    assert!(run.status.success(), "chain {n} failed:\n{}", String::from_utf8_lossy(&run.stderr));
    let line = String::from_utf8_lossy(&run.stdout).to_string();
    let v: Vec<f64> = line.split_whitespace().map(|v| v.parse().expect("number")).collect();
    Built {
        script_seconds: r[0],
        script_peak_mb: r[1] / 1024.0,
        // The rest of the build: compiling the build script (small) and
        // rustc on the generated crate.
        rustc_seconds: total - r[0],
        residual_us: v[0],
        jacobian_us: v[1],
        solve_us: v[2],
        iterations: v[3] as usize,
    }
}

/// Least-squares slope of log y against log n over the rows with n ≥ 16.
fn exponent(points: &[(usize, f64)]) -> Option<f64> {
    let p: Vec<(f64, f64)> =
        points.iter().filter(|(n, y)| *n >= 16 && *y > 0.0).map(|&(n, y)| ((n as f64).ln(), y.ln())).collect();
    if p.len() < 2 {
        return None;
    }
    let k = p.len() as f64;
    let (mx, my) = (p.iter().map(|a| a.0).sum::<f64>() / k, p.iter().map(|a| a.1).sum::<f64>() / k);
    let sxy: f64 = p.iter().map(|a| (a.0 - mx) * (a.1 - my)).sum();
    let sxx: f64 = p.iter().map(|a| (a.0 - mx).powi(2)).sum();
    Some(sxy / sxx)
}

fn print_table(rows: &[(usize, Generated, Option<Built>)]) {
    println!("| n | generation (release) | build script | build-script memory | rustc | file | lines | residual ops | Jacobian ops | all functions ops | residual | Jacobian | solve (iterations) |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut cols: Vec<(&str, Vec<(usize, f64)>)> = [
        "generation (release)",
        "build script",
        "build-script memory",
        "rustc",
        "file",
        "residual ops",
        "Jacobian ops",
        "all functions ops",
        "residual time",
        "Jacobian time",
        "solve time",
    ]
    .iter()
    .map(|&c| (c, Vec::new()))
    .collect();
    for (n, g, b) in rows {
        let all: u64 = g.ops.iter().map(|o| o.1).sum();
        let (script, mem, rustc, res, jac, solve) = match b {
            Some(b) => (
                format!("{:.2} s", b.script_seconds),
                format!("{:.0} MB", b.script_peak_mb),
                format!("{:.1} s", b.rustc_seconds),
                format!("{:.2} µs", b.residual_us),
                format!("{:.2} µs", b.jacobian_us),
                format!("{:.1} µs ({})", b.solve_us, b.iterations),
            ),
            None => Default::default(),
        };
        println!(
            "| {n} | {:.3} s ({:.0} MB) | {script} | {mem} | {rustc} | {:.2} MB | {} | {} | {} | {all} | {res} | {jac} | {solve} |",
            g.seconds,
            g.peak_mb,
            g.bytes as f64 / 1e6,
            g.lines,
            g.op("residual"),
            g.op("jacobian"),
        );
        let vals = [
            Some(g.seconds),
            b.as_ref().map(|b| b.script_seconds),
            b.as_ref().map(|b| b.script_peak_mb),
            b.as_ref().map(|b| b.rustc_seconds),
            Some(g.bytes as f64),
            Some(g.op("residual") as f64),
            Some(g.op("jacobian") as f64),
            Some(all as f64),
            b.as_ref().map(|b| b.residual_us),
            b.as_ref().map(|b| b.jacobian_us),
            b.as_ref().map(|b| b.solve_us),
        ];
        for (c, v) in cols.iter_mut().zip(vals) {
            if let Some(v) = v {
                c.1.push((*n, v));
            }
        }
    }
    println!();
    let fits: Vec<String> = cols.iter().filter_map(|(c, p)| exponent(p).map(|e| format!("{c} ∝ n^{e:.2}"))).collect();
    println!("Fitted over n ≥ 16: {}.", fits.join(", "));
    println!();
    println!("Operation counts per function:");
    println!();
    let names: Vec<&String> = rows.first().map(|r| r.1.ops.iter().map(|o| &o.0).collect()).unwrap_or_default();
    let header: Vec<String> = rows.iter().map(|r| format!("n = {}", r.0)).collect();
    println!("| function | {} | growth |", header.join(" | "));
    println!("|---|{}---|", "---|".repeat(rows.len()));
    for name in names {
        let vals: Vec<(usize, f64)> = rows.iter().map(|r| (r.0, r.1.op(name) as f64)).collect();
        let cells: Vec<String> = vals.iter().map(|v| format!("{}", v.1)).collect();
        let e = exponent(&vals).map_or(String::new(), |e| format!("n^{e:.2}"));
        println!("| {name} | {} | {e} |", cells.join(" | "));
    }
}
