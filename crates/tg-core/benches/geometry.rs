//! Geometry benchmarks of tg-core (criterion).
//!
//! Groups: `sampling` (surface sampling and the pregrasp maps). Each group lives
//! in its own function so more groups can be added beside it.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::{Point3, Vector3};
use tg_core::sample::{Parameterisation, PregraspMapper, SurfaceSampler};
use tg_core::stream::{Stream, stream_key};

// ---------------------------------------------------------------- sampling

/// Surface sampling on a ~100k-triangle mesh, and the two pregrasp maps.
fn sampling_benches(c: &mut Criterion) {
    // 100 480 triangles of widely varying areas (slivers at the poles).
    let mesh = tg_core::objects::uv_sphere(Point3::origin(), 0.1, 320, 158);
    let sampler = SurfaceSampler::new(&mesh).expect("valid benchmark mesh");
    let n = 1_000_000usize;
    let mut stream = Stream::new(1, 2, 3);
    let inputs: Vec<[f64; 2]> = (0..n).map(|_| stream.unit_point::<2>()).collect();

    let mut group = c.benchmark_group("sampling");
    group.throughput(Throughput::Elements(n as u64));
    group.bench_function("surface_sample_100k_tris", |b| {
        b.iter(|| {
            let mut acc = Vector3::zeros();
            for &[s0, s1] in &inputs {
                acc += sampler.sample(black_box(s0), black_box(s1)).point.coords;
            }
            acc
        })
    });
    // As a generator runs it: the key is derived once per object, each sample
    // index opens its own stream.
    let key = stream_key(7, 11);
    group.bench_function("stream_plus_surface_sample_100k_tris", |b| {
        b.iter(|| {
            let mut acc = Vector3::zeros();
            for i in 0..n as u64 {
                let [s0, s1] = Stream::from_key(key, black_box(i)).unit_point::<2>();
                acc += sampler.sample(s0, s1).point.coords;
            }
            acc
        })
    });
    let mapper = PregraspMapper::from_sampler(sampler.clone(), Point3::origin(), 0.1)
        .expect("valid benchmark mapper");
    let points: Vec<[f64; 6]> = (0..n / 10).map(|_| stream.unit_point::<6>()).collect();
    group.throughput(Throughput::Elements(points.len() as u64));
    for param in [Parameterisation::Unbiased, Parameterisation::Minimal] {
        group.bench_function(format!("pregrasp_{param:?}_100k_tris"), |b| {
            b.iter(|| {
                let mut acc = Vector3::zeros();
                for x in &points {
                    acc += mapper.map(param, black_box(x)).pose.position.coords;
                }
                acc
            })
        });
    }
    group.finish();
}

criterion_group!(sampling, sampling_benches);
criterion_main!(sampling);
