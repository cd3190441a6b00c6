//! h(a, b) over 3000 lines (target ≤ 0.5 ms): random lines, whose upper envelope holds a few
//! dozen of them, and lines tangent to a parabola, which all lie on it (the worst case).

use besd::acquisition::kg::Kg;
use criterion::{criterion_group, criterion_main, Criterion};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use std::hint::black_box;

const LINES: usize = 3000;

fn cases() -> [(&'static str, Vec<f64>, Vec<f64>); 2] {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let a: Vec<f64> = (0..LINES).map(|_| rng.random_range(-1.0..1.0)).collect();
    let b: Vec<f64> = (0..LINES).map(|_| rng.random_range(-1.0..1.0)).collect();
    let tangent_b: Vec<f64> = (0..LINES).map(|_| rng.random_range(-3.0..3.0)).collect();
    let tangent_a = tangent_b.iter().map(|b| -0.5 * b * b).collect();
    [
        ("random", a, b),
        ("all on the envelope", tangent_a, tangent_b),
    ]
}

fn bench(c: &mut Criterion) {
    let mut kg = Kg::with_capacity(LINES);
    let (mut da, mut db) = (vec![0.0; LINES], vec![0.0; LINES]);
    for (name, a, b) in cases() {
        c.bench_function(&format!("h, 3000 {name} lines"), |bench| {
            bench.iter(|| kg.value(black_box(&a), black_box(&b)))
        });
        c.bench_function(&format!("h and gradient, 3000 {name} lines"), |bench| {
            bench.iter(|| kg.value_and_grad(black_box(&a), black_box(&b), &mut da, &mut db))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
