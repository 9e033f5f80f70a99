//! Grasp policy benchmark: one unbiased pregrasp simulated to its contacts on a
//! built-in object (the wine bottle, about 5.6k triangles), Barrett and parallel jaw.

use criterion::{Criterion, criterion_group, criterion_main};
use tg_core::grasp::{GraspConfig, GraspObject, GraspSim};
use tg_core::hand::Hand;
use tg_core::mass::mass_properties;
use tg_core::mesh::Mesh;
use tg_core::sample::{Pregrasp, PregraspMapper};
use tg_core::stream::Stream;

fn bench_grasp(c: &mut Criterion) {
    let tri = tg_core::objects::build("wine_bottle").expect("built-in object");
    let mesh = Mesh::from_trimesh("wine_bottle", tri).expect("repairs");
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
    let mut group = c.benchmark_group(format!("grasp_{}_triangles", mesh.tri.triangles.len()));
    group.sample_size(10);
    for name in ["barrett", "parallel_jaw"] {
        let sim =
            GraspSim::new(Hand::builtin(name).expect("hand"), GraspConfig::default()).expect("sim");
        let mut k = 0;
        group.bench_function(format!("{name}_unbiased"), |b| {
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

criterion_group!(benches, bench_grasp);
criterion_main!(benches);
