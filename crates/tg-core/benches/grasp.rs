//! Grasp policy benchmark: one unbiased pregrasp simulated to its contacts, Barrett and
//! parallel jaw, on the built-in wine bottle (about 5.6k triangles) and on a 10k-triangle
//! UV sphere (40 mm radius: a finely tessellated surface that flat link faces meet
//! almost tangentially, the costly case of the closing phase).

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Point3;
use tg_core::grasp::{GraspConfig, GraspObject, GraspSim};
use tg_core::hand::Hand;
use tg_core::mass::mass_properties;
use tg_core::mesh::{Mesh, TriMesh};
use tg_core::sample::{Pregrasp, PregraspMapper};
use tg_core::stream::Stream;

/// A UV sphere of radius `r` with `naz` segments and `nlat` bands: 2 naz (nlat - 1) triangles.
fn uv_sphere(r: f64, naz: u32, nlat: u32) -> TriMesh {
    let mut vertices = vec![Point3::new(0.0, 0.0, r)];
    for i in 1..nlat {
        let theta = std::f64::consts::PI * f64::from(i) / f64::from(nlat);
        for k in 0..naz {
            let phi = std::f64::consts::TAU * f64::from(k) / f64::from(naz);
            vertices.push(Point3::new(
                r * theta.sin() * phi.cos(),
                r * theta.sin() * phi.sin(),
                r * theta.cos(),
            ));
        }
    }
    vertices.push(Point3::new(0.0, 0.0, -r));
    let south = (vertices.len() - 1) as u32;
    let ring = |i: u32, k: u32| 1 + (i - 1) * naz + k % naz;
    let mut triangles = Vec::new();
    for k in 0..naz {
        triangles.push([0, ring(1, k), ring(1, k + 1)]);
        triangles.push([south, ring(nlat - 1, k + 1), ring(nlat - 1, k)]);
    }
    for i in 1..nlat - 1 {
        for k in 0..naz {
            let (a, b, c, d) = (
                ring(i, k),
                ring(i, k + 1),
                ring(i + 1, k),
                ring(i + 1, k + 1),
            );
            triangles.push([a, c, d]);
            triangles.push([a, d, b]);
        }
    }
    TriMesh {
        vertices,
        triangles,
    }
}

fn bench_object(c: &mut Criterion, name: &str, tri: TriMesh) {
    let mesh = Mesh::from_trimesh(name, tri).expect("repairs");
    let mass = mass_properties(&mesh, 1000.0).expect("mass properties");
    let mapper =
        PregraspMapper::new(&mesh.tri, mass.center_of_mass, mass.max_radius_m).expect("mapper");
    let object = GraspObject::new(&mesh.tri).expect("object");
    let pregrasps: Vec<Pregrasp> = (0..256)
        .map(|i| {
            let mut s = Stream::new(1, 0, i);
            mapper.unbiased(&s.unit_point::<6>())
        })
        .collect();
    let mut group = c.benchmark_group(format!("grasp_{name}_{}", mesh.tri.triangles.len()));
    group.sample_size(10);
    for hand in ["barrett", "parallel_jaw"] {
        let sim =
            GraspSim::new(Hand::builtin(hand).expect("hand"), GraspConfig::default()).expect("sim");
        let mut k = 0;
        group.bench_function(format!("{hand}_unbiased"), |b| {
            b.iter(|| {
                k = (k + 1) % pregrasps.len();
                sim.simulate(&object, &pregrasps[k])
                    .ok()
                    .map(|o| o.contacts.len())
            });
        });
    }
    group.finish();
}

fn bench_grasp(c: &mut Criterion) {
    let bottle = tg_core::objects::build("wine_bottle").expect("built-in object");
    bench_object(c, "wine_bottle", bottle);
    bench_object(c, "uv_sphere", uv_sphere(0.04, 100, 51));
}

criterion_group!(benches, bench_grasp);
criterion_main!(benches);
