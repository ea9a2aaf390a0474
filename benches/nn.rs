//! NEAREST in the joint space: the brute-force scan over a flat array
//! ([`relaynet::planner::nn::FlatPoints`]), the planner's exact bucket k-d tree
//! ([`relaynet::planner::nn::ExactKdTree`], the scan's answers) and a k-d tree of
//! `kiddo` 5 (incremental `KdTree`, squared Euclidean), for 10³–10⁵ nodes at 2N = 6..16.
//!
//! `cargo bench --bench nn` (criterion; `-- --quick` for a short run). Points are uniform in
//! [0, 50]^{2N}, as RRT samples over a map are; queries are fresh uniform points. A tight
//! cluster of points grown by short random steps and queried from afar is the hard case
//! of every k-d tree, kiddo's too; this bench does not measure it.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use kiddo::{KdTree, SquaredEuclidean};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use relaynet::planner::nn::{ExactKdTree, FlatPoints};

fn points<const K: usize>(rng: &mut StdRng, n: usize) -> Vec<[f64; K]> {
    (0..n)
        .map(|_| std::array::from_fn(|_| 50.0 * rng.random::<f64>()))
        .collect()
}

fn bench_dim<const K: usize>(c: &mut Criterion) {
    let mut group = c.benchmark_group(format!("nearest_2N={K}"));
    group
        .sample_size(20)
        .measurement_time(std::time::Duration::from_millis(800))
        .warm_up_time(std::time::Duration::from_millis(200));
    for &n in &[1_000usize, 10_000, 100_000] {
        let mut rng = StdRng::seed_from_u64(K as u64 * 1_000 + n as u64);
        let data = points::<K>(&mut rng, n);
        let queries = points::<K>(&mut rng, 256);
        let mut flat = FlatPoints::new(K);
        let mut tree: KdTree<f64, K> = KdTree::with_capacity(n);
        let mut exact = ExactKdTree::new(K);
        for (i, p) in data.iter().enumerate() {
            flat.push(p);
            exact.push(p);
            tree.add(p, i as u64);
        }
        // Both must agree before their speed means anything.
        for q in &queries[..16] {
            let (i, d) = flat.nearest(q).expect("non-empty");
            let nn = tree.nearest_one::<SquaredEuclidean>(q);
            assert!(
                (nn.distance - d).abs() <= 1e-9 * d.max(1.0),
                "kiddo {} vs scan {d}",
                nn.distance
            );
            assert_eq!(flat.get(nn.item as usize), flat.get(i));
            assert_eq!(exact.nearest(q), Some((i, d)));
        }
        let mut k = 0;
        group.bench_with_input(BenchmarkId::new("brute_force", n), &n, |b, _| {
            b.iter(|| {
                k = (k + 1) % queries.len();
                flat.nearest(&queries[k])
            })
        });
        group.bench_with_input(BenchmarkId::new("exact_kd", n), &n, |b, _| {
            b.iter(|| {
                k = (k + 1) % queries.len();
                exact.nearest(&queries[k])
            })
        });
        group.bench_with_input(BenchmarkId::new("kiddo", n), &n, |b, _| {
            b.iter(|| {
                k = (k + 1) % queries.len();
                tree.nearest_one::<SquaredEuclidean>(&queries[k])
            })
        });
    }
    group.finish();
}

fn nearest(c: &mut Criterion) {
    bench_dim::<6>(c);
    bench_dim::<10>(c);
    bench_dim::<12>(c);
    bench_dim::<16>(c);
}

criterion_group!(benches, nearest);
criterion_main!(benches);
