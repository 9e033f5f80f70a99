//! Times the LP metrics and epsilon on the problems the `metrics` bench writes
//! (`target/tgrasp-bench/metrics_problems.json`), without the bench's grasp search, so
//! that a profiler sees only the metric code:
//!
//!     cargo run --release -p tg-core --example lp_profile -- [PATH] [WHAT] [SECONDS] [METHOD]
//!
//! WHAT is one of `all` (default), `e_h`, `e_i`, `u_tau`, `eps`, `hull`; METHOD is
//! `auto` (default) or `clarabel` ([`LpMethod`]).

use std::time::Instant;

use nalgebra::{Point3, Vector3};
use serde_json::Value;
use tg_core::lp::{GraspLp, LpMethod, LpSettings, LpSolver, Physics, UseLocation, e_h, e_i, u_tau};
use tg_core::metrics::{HullMode, epsilon_of_wrenches, wrench_hull};
use tg_core::wrench::{ContactPoint, EdgeWrenches, FrictionModel, Wrench};

struct Case {
    points: Vec<ContactPoint>,
    com: Point3<f64>,
    wrenches: EdgeWrenches,
    at: UseLocation,
    approach: Vector3<f64>,
    inertia: f64,
    mass: f64,
}

fn v3(v: &Value) -> Vector3<f64> {
    Vector3::new(
        v[0].as_f64().unwrap_or(f64::NAN),
        v[1].as_f64().unwrap_or(f64::NAN),
        v[2].as_f64().unwrap_or(f64::NAN),
    )
}

fn case(c: &Value) -> Case {
    let points = c["contacts"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|k| ContactPoint {
                    point: Point3::from(v3(&k["p"])),
                    normal_in: v3(&k["n"]),
                    mu: k["mu"].as_f64().unwrap_or(0.0),
                })
                .collect()
        })
        .unwrap_or_default();
    let wrenches = c["edges"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|w| Wrench::from_fn(|r, _| w[r].as_f64().unwrap_or(f64::NAN)))
                .collect()
        })
        .unwrap_or_default();
    Case {
        points,
        com: Point3::from(v3(&c["com"])),
        wrenches: EdgeWrenches {
            wrenches,
            torque_normaliser_m: 1.0,
        },
        at: UseLocation {
            point: Point3::from(v3(&c["use_point"])),
            normal_out: v3(&c["use_normal"]),
        },
        approach: v3(&c["approach"]),
        inertia: c["inertia"].as_f64().unwrap_or(0.0),
        mass: c["mass"].as_f64().unwrap_or(0.0),
    }
}

/// CPU time of this thread (ns) from /proc: robust to other processes sharing the cores.
fn cpu_ns() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|t| t.split_whitespace().next().and_then(|x| x.parse().ok()))
        .unwrap_or(f64::NAN)
}

fn time(
    name: &str,
    cases: &[Case],
    (seconds, fixed): (f64, Option<usize>),
    mut f: impl FnMut(&Case) -> f64,
) {
    // The scheduler's CPU time advances in ticks (ms): a pass repeats the cases until
    // it is 50 ms of wall time or more.
    let first: f64 = cases.iter().map(&mut f).filter(|v| v.is_finite()).sum();
    let t = Instant::now();
    let mut reps = 0usize;
    while fixed.is_none() && t.elapsed().as_secs_f64() < 0.05 || reps == 0 {
        cases.iter().for_each(|c| {
            std::hint::black_box(f(c));
        });
        reps += 1;
    }
    let start = Instant::now();
    let mut passes = Vec::new();
    while match fixed {
        Some(n) => passes.len() < n,
        None => start.elapsed().as_secs_f64() < seconds || passes.len() < 3,
    } {
        let t = cpu_ns();
        for _ in 0..reps {
            cases.iter().for_each(|c| {
                std::hint::black_box(f(c));
            });
        }
        passes.push(1e-3 * (cpu_ns() - t) / (reps * cases.len()) as f64);
    }
    passes.sort_by(f64::total_cmp);
    let median = passes[passes.len() / 2];
    println!(
        "{name:<10} cpu median {median:9.1} us  range {:9.1} .. {:9.1} us  ({} passes, finite sum {first:.9e})",
        passes[0],
        passes[passes.len() - 1],
        passes.len()
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = args
        .get(1)
        .cloned()
        .unwrap_or_else(|| "target/tgrasp-bench/metrics_problems.json".into());
    let what = args.get(2).cloned().unwrap_or_else(|| "all".into());
    // "n20": exactly 20 passes (for `perf stat`); a number: seconds.
    let budget = args.get(3).cloned().unwrap_or_else(|| "2".into());
    let (seconds, fixed) = match budget.strip_prefix('n') {
        Some(n) => (0.0, n.parse::<usize>().ok()),
        None => (budget.parse().unwrap_or(2.0), None),
    };
    let text = std::fs::read_to_string(&path).expect("problems file");
    let doc: Value = serde_json::from_str(&text).expect("json");
    let cases: Vec<Case> = doc["cases"]
        .as_array()
        .expect("cases")
        .iter()
        .map(case)
        .collect();
    let method = match args.get(4).map(String::as_str) {
        Some("clarabel") => LpMethod::Clarabel,
        _ => LpMethod::Auto,
    };
    let s = LpSettings {
        method,
        ..LpSettings::default()
    };
    let p = Physics::default();
    let all = what == "all";
    let (mut it_eh, mut it_ei, mut it_ut) = (0u32, 0u32, 0u32);
    let mut by_clarabel = 0;
    let mut count = |o: &tg_core::lp::LpOutcome| {
        by_clarabel += usize::from(o.solver == LpSolver::Clarabel);
        o.iterations
    };
    for c in cases.iter().filter(|_| fixed.is_none()) {
        if let Ok(o) = e_h(&c.points, c.com, FrictionModel::Pyramid8, &s) {
            it_eh += o.iter().map(&mut count).sum::<u32>();
        }
        if let Ok(o) = e_i(&c.points, c.com, &c.at, &c.approach, c.inertia, &p, &s) {
            it_ei += count(&o);
        }
        if let Ok(o) = u_tau(&c.points, c.com, &c.at, c.mass, &p, &s) {
            it_ut += count(&o);
        }
    }
    let n = cases.len() as f64;
    println!(
        "mean iterations: e_h {:.1} per LP, e_i {:.1}, u_tau {:.1}; {by_clarabel} of {} LPs by clarabel",
        it_eh as f64 / (6.0 * n),
        it_ei as f64 / n,
        it_ut as f64 / n,
        8 * cases.len()
    );
    if all || what == "e_h" {
        time("e_h x6", &cases, (seconds, fixed), |c| {
            e_h(&c.points, c.com, FrictionModel::Pyramid8, &s)
                .map(|o| o.iter().map(|x| x.value).sum())
                .unwrap_or(f64::NAN)
        });
    }
    if all || what == "setup" {
        time("assemble", &cases, (seconds, fixed), |c| {
            GraspLp::new(&c.points, c.com, FrictionModel::Pyramid8)
                .and_then(|lp| lp.assemble(&s))
                .map_or(f64::NAN, |a| {
                    drop(std::hint::black_box(a));
                    0.0
                })
        });
    }
    if all || what == "e_i" {
        time("e_i", &cases, (seconds, fixed), |c| {
            e_i(&c.points, c.com, &c.at, &c.approach, c.inertia, &p, &s)
                .map(|o| o.value)
                .unwrap_or(f64::NAN)
        });
    }
    if all || what == "u_tau" {
        time("u_tau", &cases, (seconds, fixed), |c| {
            u_tau(&c.points, c.com, &c.at, c.mass, &p, &s)
                .map(|o| o.value)
                .unwrap_or(f64::NAN)
        });
    }
    if all || what == "eps" {
        time("epsilon", &cases, (seconds, fixed), |c| {
            epsilon_of_wrenches(&c.wrenches, HullMode::UnlessNotClosure, &s).value
        });
    }
    if all || what == "hull" {
        time("hull", &cases, (seconds, fixed), |c| {
            wrench_hull(&c.wrenches.wrenches).map_or(f64::NAN, |h| h.min_distance)
        });
    }
}
