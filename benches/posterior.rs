//! The posterior built from scratch (a restarted server's first request, a refit, a large
//! imported study): one forward solve per row (`append` n times, the old path) against the
//! blocked factorisation of `extend`, at n = 1000, 2000, 5000; and what keeping the blocked
//! form costs between refits: one point that completes a block (the block is recomputed)
//! against one plain append. d = 4, 3 budgets.
//!
//! The row path at n = 5000 takes tens of seconds, so it is timed once, not by criterion.

use std::hint::black_box;
use std::time::{Duration, Instant};

use besd::gp::kernel::{Hyper, Kernel};
use besd::gp::posterior::Posterior;
use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

type Point = (Vec<f64>, f64, f64, f64);

fn kernel() -> Kernel {
    let h = Hyper {
        signal_variance: 1.3,
        length_scales: vec![0.4, 0.6, 0.8, 1.0],
        tau_cholesky: vec![0.9, -0.4, 0.6],
        noise_variance: 0.01,
        tau_exponent: 1.0,
        shared_variance: 0.0,
    };
    Kernel::new(&h, 1000.0)
}

fn points(n: usize) -> Vec<Point> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(n as u64);
    (0..n)
        .map(|_| {
            let t: Vec<f64> = (0..4).map(|_| rng.random::<f64>() * 3.0).collect();
            let tau = [200.0, 600.0, 1000.0][rng.random_range(0..3)];
            let y = t.iter().map(|x| x.sin()).sum::<f64>() + 0.1 * rng.random::<f64>();
            (t, tau, y, 0.01 + 0.01 * rng.random::<f64>())
        })
        .collect()
}

fn by_rows(pts: &[Point]) -> Posterior {
    let mut p = Posterior::prior(kernel(), 0.0, 1e-10);
    for (t, tau, y, v) in pts {
        p.append(t, *tau, *y, *v);
    }
    p
}

fn blocked(pts: &[Point]) -> Posterior {
    let mut p = Posterior::prior(kernel(), 0.0, 1e-10);
    p.extend(pts.iter().cloned());
    p
}

fn benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("posterior");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    for n in [1000, 2000, 5000] {
        let pts = points(n);
        g.bench_function(format!("blocked_n{n}"), |b| {
            b.iter(|| black_box(blocked(&pts)))
        });
        if n < 5000 {
            g.bench_function(format!("rows_n{n}"), |b| {
                b.iter(|| black_box(by_rows(&pts)))
            });
        } else {
            let t = Instant::now();
            black_box(by_rows(&pts));
            println!(
                "posterior/rows_n{n}: one run {:.2} s",
                t.elapsed().as_secs_f64()
            );
        }
    }
    let n = 16 * 128;
    let pts = points(n);
    let base = blocked(&pts[..n - 1]);
    let last = pts[n - 1].clone();
    g.bench_function(format!("extend_one_completing_a_block_n{n}"), |b| {
        b.iter_batched(
            || base.clone(),
            |mut p| {
                p.extend([last.clone()]);
                p
            },
            BatchSize::LargeInput,
        )
    });
    g.bench_function(format!("append_one_n{n}"), |b| {
        b.iter_batched(
            || base.clone(),
            |mut p| {
                p.append(&last.0, last.1, last.2, last.3);
                p
            },
            BatchSize::LargeInput,
        )
    });
    g.finish();
}

criterion_group!(posterior, benches);
criterion_main!(posterior);
