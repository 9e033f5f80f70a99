//! Metric benchmarks on real Barrett grasps of built-in objects (issue 4 targets): the six
//! E_h LPs of one grasp together (< 0.6 ms), one use location's metrics E_i + U_tau +
//! delta + U_g (< 0.3 ms), epsilon on the grasp's edge wrenches, and each LP alone.
//!
//! The same problems are written to `target/tgrasp-bench/metrics_problems.json` (the
//! input format of `tests/scipy_check.py`) so that `benches/scipy_side_by_side.py` can
//! time scipy's ConvexHull and linprog (HiGHS) on them: each benchmark cycles through
//! all problems, so its mean is the mean over the same set the script averages.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Point3;
use serde_json::{Value, json};
use tg_core::evaluate::{EvalConfig, Evaluator, GraspRecord, contact_points};
use tg_core::grasp::{GraspConfig, GraspSim};
use tg_core::hand::Hand;
use tg_core::lp::{LpSettings, Physics, UseLocation, e_h, e_i, u_tau};
use tg_core::mesh::Mesh;
use tg_core::metrics::{HullMode, epsilon_of_wrenches, wrench_hull};
use tg_core::sample::SurfacePoint;
use tg_core::stream::Stream;
use tg_core::task::TaskSet;
use tg_core::wrench::{ContactFrame, ContactPoint, EdgeWrenches, FrictionModel, edge_wrenches};

const OBJECTS: [&str; 4] = ["chess_pawn", "hammer", "kitchen_knife", "mug"];
const GRASPS_PER_OBJECT: usize = 8;

struct Problem {
    object: usize,
    grasp: GraspRecord,
    points: Vec<ContactPoint>,
    com: Point3<f64>,
    mass: f64,
    wrenches: EdgeWrenches,
    at: SurfacePoint,
}

fn v3(v: &nalgebra::Vector3<f64>) -> Value {
    json!([v.x, v.y, v.z])
}

fn case_json(p: &Problem) -> Value {
    let frames: Vec<ContactFrame> = p
        .points
        .iter()
        .enumerate()
        .map(|(k, c)| ContactFrame::new(c, k).expect("valid contact"))
        .collect();
    json!({
        "contacts": frames.iter().map(|f| json!({
            "p": [f.point.x, f.point.y, f.point.z],
            "n": v3(&f.normal), "u": v3(&f.u), "v": v3(&f.v), "mu": f.mu,
        })).collect::<Vec<_>>(),
        "com": [p.com.x, p.com.y, p.com.z],
        "edges": p.wrenches.wrenches.iter().map(|x| x.iter().copied().collect::<Vec<_>>()).collect::<Vec<_>>(),
        "use_point": [p.at.point.x, p.at.point.y, p.at.point.z],
        "use_normal": v3(&p.at.normal),
        "approach": v3(&p.grasp.approach()),
        "inertia": p.grasp.inertia,
        "mass": p.mass,
    })
}

/// Force-closure grasps (the ones whose LP metrics the data loop computes).
fn problems(evaluators: &[Evaluator]) -> Vec<Problem> {
    let mut out = Vec::new();
    for (object, ev) in evaluators.iter().enumerate() {
        let com = ev.mass().center_of_mass;
        let mut found = 0;
        for i in 0..20_000u64 {
            if found == GRASPS_PER_OBJECT {
                break;
            }
            let mut s = Stream::new(3, ev.object_id(), i);
            let x = s.unit_point::<6>();
            let Ok(grasp) = ev.evaluate_grasp(&ev.pregrasp_mapper().unbiased(&x)) else {
                continue;
            };
            if !grasp.force_closure {
                continue;
            }
            found += 1;
            let [a, b] = s.unit_point::<2>();
            let at = ev.use_mapper().uniform(a, b);
            let points = contact_points(&grasp.contacts);
            let wrenches =
                edge_wrenches(&points, &com, ev.mass().max_radius_m).expect("edge wrenches");
            out.push(Problem {
                object,
                grasp,
                points,
                com,
                mass: ev.mass().mass_kg,
                wrenches,
                at,
            });
        }
    }
    out
}

fn write_problems(problems: &[Problem]) {
    let physics = Physics::default();
    let target = std::env::var("CARGO_TARGET_DIR")
        .unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../../target").to_string());
    let dir = std::path::Path::new(&target).join("tgrasp-bench");
    let doc = json!({
        "physics": {"g": physics.gravity_m_s2, "f_max": physics.f_max_n, "alpha": physics.alpha_impact_rad_s2},
        "cases": problems.iter().map(case_json).collect::<Vec<_>>(),
    });
    let written = std::fs::create_dir_all(&dir).and_then(|()| {
        std::fs::write(
            dir.join("metrics_problems.json"),
            serde_json::to_vec(&doc).unwrap_or_default(),
        )
    });
    match written {
        Ok(()) => eprintln!(
            "wrote {} problems to {}",
            problems.len(),
            dir.join("metrics_problems.json").display()
        ),
        Err(e) => eprintln!("could not write the problems for scipy: {e}"),
    }
}

fn bench_metrics(c: &mut Criterion) {
    let evaluators: Vec<Evaluator> = OBJECTS
        .iter()
        .map(|name| {
            let tri = tg_core::objects::build(name).expect("built-in object");
            let mesh = Mesh::from_trimesh(name, tri).expect("repairs");
            let sim = GraspSim::new(
                Hand::builtin("barrett").expect("hand"),
                GraspConfig::default(),
            )
            .expect("sim");
            Evaluator::new(mesh, sim, EvalConfig::default(), TaskSet::default()).expect("evaluator")
        })
        .collect();
    let problems = problems(&evaluators);
    assert!(!problems.is_empty(), "no force-closure grasp found");
    write_problems(&problems);
    let contacts: usize = problems.iter().map(|p| p.points.len()).sum();
    eprintln!(
        "{} force-closure grasps, {:.1} contacts on average",
        problems.len(),
        contacts as f64 / problems.len() as f64
    );
    let settings = LpSettings::default();
    let physics = Physics::default();
    let mut group = c.benchmark_group("metrics_real_grasps");
    let cycle = |k: &mut usize| {
        *k = (*k + 1) % problems.len();
        &problems[*k]
    };

    let mut k = 0;
    group.bench_function("e_h_six_lps", |b| {
        b.iter(|| {
            let p = cycle(&mut k);
            e_h(
                black_box(&p.points),
                p.com,
                FrictionModel::Pyramid8,
                &settings,
            )
            .map(|o| o[0].value)
        })
    });
    let mut k = 0;
    group.bench_function("use_metrics_e_i_u_tau_delta_u_g_tasks", |b| {
        b.iter(|| {
            let p = cycle(&mut k);
            evaluators[p.object]
                .evaluate_use(black_box(&p.grasp), &p.at, 0)
                .map(|u| u.e_i)
        })
    });
    let mut k = 0;
    group.bench_function("e_i_lp", |b| {
        b.iter(|| {
            let p = cycle(&mut k);
            let loc = UseLocation {
                point: p.at.point,
                normal_out: p.at.normal,
            };
            e_i(
                black_box(&p.points),
                p.com,
                &loc,
                &p.grasp.approach(),
                p.grasp.inertia,
                &physics,
                &settings,
            )
            .map(|o| o.value)
        })
    });
    let mut k = 0;
    group.bench_function("u_tau_lp", |b| {
        b.iter(|| {
            let p = cycle(&mut k);
            let loc = UseLocation {
                point: p.at.point,
                normal_out: p.at.normal,
            };
            u_tau(
                black_box(&p.points),
                p.com,
                &loc,
                p.mass,
                &physics,
                &settings,
            )
            .map(|o| o.value)
        })
    });
    let mut k = 0;
    group.bench_function("epsilon_closure_lp_and_hull", |b| {
        b.iter(|| {
            let p = cycle(&mut k);
            epsilon_of_wrenches(
                black_box(&p.wrenches),
                HullMode::UnlessNotClosure,
                &settings,
            )
            .value
        })
    });
    let mut k = 0;
    group.bench_function("wrench_hull_qhull_only", |b| {
        b.iter(|| {
            let p = cycle(&mut k);
            wrench_hull(black_box(&p.wrenches.wrenches)).map(|h| h.min_distance)
        })
    });
    group.finish();
}

criterion_group!(benches, bench_metrics);
criterion_main!(benches);
