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
    bench_object(
        c,
        "uv_sphere",
        tg_core::objects::uv_sphere(Point3::origin(), 0.04, 100, 51),
    );
}

criterion_group!(benches, bench_grasp);
criterion_main!(benches);
