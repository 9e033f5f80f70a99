//! Mesh pipeline benchmark: load + weld + validate + mass properties of a
//! 100k-triangle mesh (issue 2 target: under 50 ms on one core).

use std::fmt::Write as _;

use criterion::{Criterion, criterion_group, criterion_main};
use tg_core::mass::mass_properties;
use tg_core::mesh::{Mesh, Scale};

/// A closed UV sphere as OFF text (quads between the polar triangle fans), with
/// `2 * segments * (rings - 1)` triangles once the quads are split.
fn sphere_off(rings: usize, segments: usize) -> String {
    let mut out = String::from("OFF\n");
    let vertices = 2 + (rings - 1) * segments;
    let faces = 2 * segments + (rings - 2) * segments;
    writeln!(out, "{vertices} {faces} 0").ok();
    writeln!(out, "0 0 1").ok();
    for r in 1..rings {
        let theta = std::f64::consts::PI * r as f64 / rings as f64;
        for s in 0..segments {
            let phi = std::f64::consts::TAU * s as f64 / segments as f64;
            writeln!(
                out,
                "{} {} {}",
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos()
            )
            .ok();
        }
    }
    writeln!(out, "0 0 -1").ok();
    let ring = |r: usize, s: usize| 1 + (r - 1) * segments + s % segments;
    for s in 0..segments {
        writeln!(out, "3 0 {} {}", ring(1, s), ring(1, s + 1)).ok();
    }
    for r in 1..rings - 1 {
        for s in 0..segments {
            writeln!(
                out,
                "4 {} {} {} {}",
                ring(r, s),
                ring(r + 1, s),
                ring(r + 1, s + 1),
                ring(r, s + 1)
            )
            .ok();
        }
    }
    for s in 0..segments {
        writeln!(
            out,
            "3 {} {} {}",
            vertices - 1,
            ring(rings - 1, s + 1),
            ring(rings - 1, s)
        )
        .ok();
    }
    out
}

fn bench_mesh(c: &mut Criterion) {
    let text = sphere_off(224, 224);
    let dir = std::env::temp_dir().join(format!("tgrasp-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).ok();
    let path = dir.join("sphere100k.off");
    std::fs::write(&path, &text).ok();
    let mesh = Mesh::load(&path, Scale::Factor(1.0)).expect("the benchmark sphere loads");
    assert!(mesh.report.watertight);
    let triangles = mesh.tri.triangles.len();
    let mut group = c.benchmark_group(format!("mesh_pipeline_{triangles}_triangles"));
    group.sample_size(20);
    group.bench_function("load_weld_validate_mass_off", |b| {
        b.iter(|| {
            let mesh = Mesh::load(&path, Scale::LongestSideM(0.3)).ok();
            mesh.and_then(|m| mass_properties(&m, 1000.0).ok())
        });
    });
    group.finish();
    std::fs::remove_dir_all(&dir).ok();
}

criterion_group!(benches, bench_mesh);
criterion_main!(benches);
