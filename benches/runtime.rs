//! Runtime benchmarks (release, criterion medians): the governor at
//! Ω = 4 rad/s with its model tolerances. `cargo bench --bench runtime`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use spintol::models::governor::Governor;
use spintol::sensitivity::sensitivities;
use spintol::solve::{resolve, solve, Settings};
use spintol::stats::monte_carlo::{monte_carlo, McSettings, Sampler};
use spintol::stats::propagate::{first_order_sigma, propagate};
use spintol::stats::Tolerances;
use spintol::sweep::continuation::continuation;
use spintol::sweep::natural::natural_sweep;
use spintol::sweep::ContinuationSettings;
use spintol::Model;

fn governor(c: &mut Criterion) {
    let m = Governor;
    let set = Settings::default();
    let eq = solve(&m, &Governor::INITIAL_GUESS, &Governor::NOMINAL, 4.0, &set).unwrap();
    let sens = sensitivities(&m, &eq);
    let tol = Tolerances::from_model(&Governor);
    let cov = tol.covariance();
    let mut g = c.benchmark_group("governor");
    g.bench_function("residual", |b| {
        let mut out = [0.0; 5];
        b.iter(|| m.residual(black_box(&eq.z), black_box(&eq.b), black_box(4.0), &mut out))
    });
    g.bench_function("jacobian", |b| {
        let mut out = [[0.0; 5]; 5];
        b.iter(|| m.jacobian(black_box(&eq.z), black_box(&eq.b), black_box(4.0), &mut out))
    });
    g.bench_function("residual_jacobian", |b| {
        let (mut f, mut j) = ([0.0; 5], [[0.0; 5]; 5]);
        b.iter(|| m.residual_jacobian(black_box(&eq.z), black_box(&eq.b), black_box(4.0), &mut f, &mut j))
    });
    g.bench_function("lu_condition", |b| b.iter(|| black_box(&eq).condition()));
    g.bench_function("jacobian_magnitude", |b| {
        let mut out = [[0.0; 5]; 5];
        b.iter(|| m.jacobian_magnitude(black_box(&eq.z), black_box(&eq.b), black_box(4.0), &mut out))
    });
    g.bench_function("cold_solve", |b| {
        b.iter(|| solve(&m, &Governor::INITIAL_GUESS, &Governor::NOMINAL, black_box(4.0), &set).unwrap())
    });
    g.bench_function("sensitivities_and_sigma", |b| {
        b.iter(|| {
            let s = sensitivities(&m, black_box(&eq));
            first_order_sigma(&s.dz_db, &cov)
        })
    });
    g.bench_function("propagate_full_report", |b| b.iter(|| propagate(&m, black_box(&eq), &tol).unwrap()));
    let mut bk = Governor::NOMINAL;
    bk[3] *= 1.002;
    bk[5] *= 0.99;
    g.bench_function("warm_resolve", |b| b.iter(|| resolve(&m, &eq, &sens.dz_db, black_box(&bk), &set).unwrap()));
    g.sample_size(20);
    for sampler in [Sampler::Plain, Sampler::ControlVariate] {
        g.bench_function(format!("monte_carlo_30000_{}", sampler.name()), |b| {
            b.iter(|| monte_carlo(&m, &eq, &sens, &tol, &McSettings::new(30_000, 1, sampler), None).unwrap())
        });
    }
    g.bench_function("monte_carlo_32768_sobol", |b| {
        b.iter(|| monte_carlo(&m, &eq, &sens, &tol, &McSettings::new(32_768, 1, Sampler::Sobol), None).unwrap())
    });
    g.finish();
}

fn sweeps(c: &mut Criterion) {
    let mut g = c.benchmark_group("sweep");
    g.sample_size(10);
    // 1 000 grid points with first-order σ at each, on the governor.
    g.bench_function("governor_1000_points_with_sigma", |b| {
        b.iter(|| {
            let mut set = ContinuationSettings::new(0.5, 10.5).grid(0.01);
            set.tolerances = Some(Tolerances::from_model(&Governor));
            continuation(&Governor, &Governor::INITIAL_GUESS, &Governor::NOMINAL, 0.5, &set).unwrap()
        })
    });
    // The same by natural continuation (tangent predictor + Newton) with σ.
    g.bench_function("governor_1000_points_natural_with_sigma", |b| {
        let omegas: Vec<f64> = (0..1000).map(|i| 0.5 + 0.01 * i as f64).collect();
        let cov = Tolerances::<8>::from_model(&Governor).covariance();
        b.iter(|| {
            natural_sweep(&Governor, &Governor::INITIAL_GUESS, &Governor::NOMINAL, &omegas, &Settings::default())
                .iter()
                .map(|e| first_order_sigma(&sensitivities(&Governor, e.as_ref().unwrap()).dz_db, &cov)[0])
                .sum::<f64>()
        })
    });
    g.finish();
}

criterion_group!(benches, governor, sweeps);
criterion_main!(benches);
