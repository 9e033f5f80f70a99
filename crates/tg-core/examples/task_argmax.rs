//! Viable fraction and task argmax (thesis 6.1, 6.2 "direct optimisation") on the
//! built-in objects with the Barrett hand.
//!
//! `cargo run --release -p tg-core --example task_argmax -- [N] [OBJECT|all|FILE] [MATERIAL|-] [TAU_UG]`:
//! for every built-in object (or only OBJECT, or a mesh FILE: PSB `.off` scaled to a
//! 0.3 m longest side, others in metres), with the Barrett's links made of MATERIAL
//! (default the hand file's rubber, mu = 1.0 on plastic; `metal` is the thesis' stated
//! assumption, mu = 0.2; `-` keeps it), with cut's U_g threshold TAU_UG in 1/m^2 (default
//! the library's), N random unbiased grasps (default 2000) from run
//! seed 1, K = 8 uniform use locations per force-closure grasp. Prints per object the grasp
//! outcomes, the force-closure and viable fractions, and for pick, cut and beat
//! the argmax (grasp, use) pair, over viable grasps in the default mode and over all
//! force-closure grasps (cut and beat in the `no_robustness` mode), with its metrics and where it
//! grips: the contact centroid's and the wrist axis' distance from the centre of mass,
//! and for blades the use point's distance from the nearest cutting edge. For blades it
//! also prints the best cut use (`no_robustness`, force closure) in each region of the
//! blade, as the thesis compared them when it excluded the handle (6.2.2): `handle`
//! (behind the heel, the plane of the cutting edge's first vertex), `heel` (that plane),
//! `bevel` (within [`BEVEL_BAND_M`] of the cutting edge), `spine` (outward normal along
//! +y, the back of a single-edged blade), `flat` (normal along +-z) and `other`.

use nalgebra::{Point3, Vector3};
use tg_core::evaluate::{EvalConfig, Evaluator, GraspRecord, UseRecord};
use tg_core::grasp::{GraspConfig, GraspSim, GraspStatus};
use tg_core::hand::Hand;
use tg_core::mesh::{Mesh, Scale};
use tg_core::stream::Stream;
use tg_core::task::{TaskConfig, TaskSet, ThresholdMode};

const RUN_SEED: u64 = 1;

/// K: use locations per force-closure grasp.
const USES: usize = 8;

/// The rankings printed: (task, threshold mode, viable grasps only).
const RANKINGS: [(&str, ThresholdMode, bool); 6] = [
    ("pick", ThresholdMode::Default, true),
    ("cut", ThresholdMode::Default, true),
    ("beat", ThresholdMode::Default, true),
    ("pick", ThresholdMode::Default, false),
    ("cut", ThresholdMode::NoRobustness, false),
    ("beat", ThresholdMode::NoRobustness, false),
];

struct Best {
    value: f64,
    sample: u64,
    grasp: GraspRecord,
    use_record: UseRecord,
}

fn distance_to_segment(p: &Point3<f64>, a: &Point3<f64>, b: &Point3<f64>) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

/// Uses this close to the cutting edge count as on the bevel (m): the built-in blades'
/// bevels are 3.8 to 5.6 mm wide.
const BEVEL_BAND_M: f64 = 3e-3;

/// The blade regions of [`Blade::region`], in print order.
const REGIONS: [&str; 7] = ["bevel", "spine", "flat", "heel", "handle", "tip", "other"];

/// A built-in blade's cutting edge, built once per object.
struct Blade {
    /// The cutting-edge segments.
    segments: Vec<(Point3<f64>, Point3<f64>)>,
    /// The x of the heel (the cutting edge's first vertex) and of the tip.
    heel: f64,
    tip: f64,
}

impl Blade {
    /// The cutting edge of built-in object `name`, or `None` for objects without one.
    fn of(name: &str) -> Option<Self> {
        let built = tg_core::objects::build_detailed(name)?;
        let v = &built.mesh.vertices;
        let segments: Vec<_> = built
            .cutting_edges
            .iter()
            .flat_map(|chain| chain.windows(2))
            .filter_map(|w| Some((*v.get(w[0] as usize)?, *v.get(w[1] as usize)?)))
            .collect();
        let xs = segments.iter().flat_map(|(a, b)| [a.x, b.x]);
        let heel = xs.clone().reduce(f64::min)?;
        let tip = xs.reduce(f64::max)?;
        Some(Self {
            segments,
            heel,
            tip,
        })
    }

    /// Distance from `p` to the nearest cutting-edge segment.
    fn edge_distance(&self, p: &Point3<f64>) -> f64 {
        self.segments
            .iter()
            .map(|(a, b)| distance_to_segment(p, a, b))
            .fold(f64::INFINITY, f64::min)
    }

    /// Which region (see the module doc) a use point with outward normal `n` is in.
    fn region(&self, p: &Point3<f64>, n: &Vector3<f64>) -> &'static str {
        if p.x < self.heel - 1e-4 {
            "handle"
        } else if p.x <= self.heel + 1e-4 {
            "heel"
        } else if self.edge_distance(p) <= BEVEL_BAND_M {
            "bevel"
        } else if p.x > self.tip - 1e-4 {
            "tip"
        } else if n.y > 0.9 {
            "spine"
        } else if n.z.abs() > 0.9 {
            "flat"
        } else {
            "other"
        }
    }
}

fn centroid(g: &GraspRecord) -> Option<Point3<f64>> {
    if g.contacts.is_empty() {
        return None;
    }
    let sum: Vector3<f64> = g.contacts.iter().map(|c| c.point.coords).sum();
    Some(Point3::from(sum / g.contacts.len() as f64))
}

fn axis_distance(g: &GraspRecord, com: &Point3<f64>) -> f64 {
    let d = g.approach().normalize();
    let r = com - g.palm_pose.position;
    (r - d * r.dot(&d)).norm()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let n: u64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(2000);
    let only = args.get(2).cloned().filter(|o| o != "all");
    let mut hand = Hand::builtin("barrett")?;
    if let Some(material) = args.get(3).filter(|m| *m != "-") {
        hand = hand.with_material(material);
    }
    let grasp_config = GraspConfig::default();
    let tasks = match args.get(4) {
        Some(t) => TaskSet::new(&TaskConfig {
            u_g_threshold_per_m2: t.parse()?,
            ..TaskConfig::default()
        })?,
        None => TaskSet::default(),
    };
    let mut total = (0u64, 0u64, 0u64);
    println!(
        "{:<17} {:>6} {:>5} {:>5} {:>5} {:>5} {:>6} {:>5} {:>7} {:>7} {:>6} {:>6} {:>6} {:>6} {:>6}",
        "object",
        "tris",
        "ok",
        "miss",
        "start",
        "nocon",
        "contac",
        "fc",
        "eps_med",
        "eps_max",
        "eps_ok",
        "eh_ok",
        "viable",
        "viab%",
        "s"
    );
    let mut reports = Vec::new();
    let mut meshes = Vec::new();
    match only.as_deref().map(std::path::Path::new) {
        Some(path) if path.is_file() => {
            // PSB .off files have no unit: a 0.3 m longest side, as the grasp sweep.
            let scale = if path.extension().is_some_and(|e| e == "off") {
                Scale::LongestSideM(0.3)
            } else {
                Scale::Factor(1.0)
            };
            meshes.push(Mesh::load(path, scale)?);
        }
        _ => {
            for spec in tg_core::objects::catalogue() {
                if only.as_deref().is_none_or(|o| o == spec.name) {
                    let tri = tg_core::objects::build(spec.name).ok_or("unknown object")?;
                    meshes.push(Mesh::from_trimesh(spec.name, tri)?);
                }
            }
        }
    }
    for mesh in meshes {
        let name = mesh.name.clone();
        let sim = GraspSim::new(hand.clone(), grasp_config.clone())?;
        let ev = Evaluator::new(mesh, sim, EvalConfig::default(), tasks.clone())?;
        let com = ev.mass().center_of_mass;
        let r_max = ev.mass().max_radius_m;
        let started = std::time::Instant::now();
        let (mut ok, mut missed, mut start, mut nocontact, mut contacts) = (0, 0, 0, 0, 0usize);
        let (mut fc, mut viable) = (0u64, 0u64);
        // Of the force-closure grasps: epsilon values, and how many pass each half of eq. 6.1.
        let (mut fc_eps, mut eps_ok, mut e_h_ok) = (Vec::new(), 0u64, 0u64);
        let mut best: [Option<Best>; 6] = Default::default();
        let blade = Blade::of(&name);
        let mut regions: [(usize, Option<Best>); REGIONS.len()] = Default::default();
        for i in 0..n {
            // evaluate_sample's stream layout, but use locations for every force-closure
            // grasp, so that tasks can also be ranked without the viable filter.
            let mut stream = Stream::new(RUN_SEED, ev.object_id(), i);
            let x = stream.unit_point::<6>();
            let grasp = ev.evaluate_grasp(&ev.pregrasp_mapper().unbiased(&x))?;
            match grasp.status {
                GraspStatus::Ok => {
                    ok += 1;
                    contacts += grasp.contacts.len();
                }
                GraspStatus::Missed => missed += 1,
                GraspStatus::StartInCollision => start += 1,
                GraspStatus::NoContactAfterClose => nocontact += 1,
            }
            fc += u64::from(grasp.force_closure);
            viable += u64::from(grasp.viable);
            if !grasp.force_closure {
                continue;
            }
            fc_eps.push(grasp.epsilon.value);
            eps_ok += u64::from(grasp.epsilon.value > tg_core::task::VIABLE_EPS);
            e_h_ok += u64::from(grasp.metrics().e_h_sum() < tg_core::task::VIABLE_E_H_SUM);
            for k in 0..USES {
                let [a, b] = stream.unit_point::<2>();
                let u = ev.evaluate_use(&grasp, &ev.use_mapper().uniform(a, b), k)?;
                if let Some(blade) = &blade {
                    let region = blade.region(&u.point, &u.normal_out);
                    let v = u
                        .score(ev.tasks(), "cut", ThresholdMode::NoRobustness)
                        .unwrap_or(f64::NEG_INFINITY);
                    if let Some((count, slot)) = REGIONS
                        .iter()
                        .position(|r| *r == region)
                        .and_then(|i| regions.get_mut(i))
                    {
                        *count += 1;
                        if v > f64::NEG_INFINITY && slot.as_ref().is_none_or(|b| v > b.value) {
                            *slot = Some(Best {
                                value: v,
                                sample: i,
                                grasp: grasp.clone(),
                                use_record: u.clone(),
                            });
                        }
                    }
                }
                for (slot, (task, mode, viable_only)) in best.iter_mut().zip(RANKINGS) {
                    if viable_only && !grasp.viable {
                        continue;
                    }
                    let v = u.score(ev.tasks(), task, mode).unwrap_or(f64::NEG_INFINITY);
                    if v > f64::NEG_INFINITY && slot.as_ref().is_none_or(|b| v > b.value) {
                        *slot = Some(Best {
                            value: v,
                            sample: i,
                            grasp: grasp.clone(),
                            use_record: u.clone(),
                        });
                    }
                }
            }
        }
        let secs = started.elapsed().as_secs_f64();
        fc_eps.sort_by(f64::total_cmp);
        let eps_med = fc_eps.get(fc_eps.len() / 2).copied().unwrap_or(f64::NAN);
        let eps_max = fc_eps.last().copied().unwrap_or(f64::NAN);
        total.0 += n;
        total.1 += fc;
        total.2 += viable;
        println!(
            "{:<17} {:>6} {:>5} {:>5} {:>5} {:>5} {:>6.2} {:>5} {:>7.4} {:>7.4} {:>6} {:>6} {:>6} {:>6.2} {:>6.1}",
            name,
            ev.mesh().tri.triangles.len(),
            ok,
            missed,
            start,
            nocontact,
            contacts as f64 / f64::from(ok.max(1)),
            fc,
            eps_med,
            eps_max,
            eps_ok,
            e_h_ok,
            viable,
            100.0 * viable as f64 / n as f64,
            secs
        );
        reports.push((name.clone(), com, r_max, best, regions, blade));
    }
    println!(
        "all: {} grasps, force closure {:.2} %, viable {:.2} %",
        total.0,
        100.0 * total.1 as f64 / total.0.max(1) as f64,
        100.0 * total.2 as f64 / total.0.max(1) as f64
    );
    for (name, com, r_max, best, regions, blade) in &reports {
        println!("\n{name}: max radius {:.1} mm", r_max * 1e3);
        for ((task, mode, viable_only), b) in RANKINGS.iter().zip(best) {
            let over = if *viable_only {
                "viable"
            } else {
                "force closure"
            };
            let task = format!("{task} [{mode}, {over}]");
            let Some(b) = b else {
                println!("  {task:<34}: no feasible (grasp, use) pair");
                continue;
            };
            let g = &b.grasp;
            let u = &b.use_record;
            let m = u.metrics(g);
            let grip = centroid(g).map_or(f64::NAN, |c| (c - com).norm());
            let edge = blade.as_ref().map_or(String::new(), |bl| {
                format!(" edge_dist={:.2}mm", bl.edge_distance(&u.point) * 1e3)
            });
            println!(
                "  {task:<34}: value={:.4e} sample={} use={} contacts={} eps={:.3} E_h_sum={:.2} I={:.3e} E_i={:.3} delta={:.3} U_tau={:.2} U_g={:.3e} grip_com_dist={:.1}mm axis_com_dist={:.1}mm use_com_dist={:.1}mm use=({:.1},{:.1},{:.1})mm{edge}",
                b.value,
                b.sample,
                u.index,
                g.contacts.len(),
                m.eps,
                m.e_h_sum(),
                m.inertia,
                m.e_i,
                m.delta,
                m.u_tau,
                m.u_g,
                grip * 1e3,
                axis_distance(g, com) * 1e3,
                (u.point - com).norm() * 1e3,
                u.point.x * 1e3,
                u.point.y * 1e3,
                u.point.z * 1e3,
            );
        }
        if regions.iter().any(|(count, _)| *count > 0) {
            println!("  best cut use by blade region [no_robustness, force closure]:");
        }
        for (region, (count, b)) in REGIONS.iter().zip(regions) {
            let Some(b) = b else {
                if *count > 0 {
                    println!("    {region:<7} {count:>5} uses, none feasible");
                }
                continue;
            };
            let u = &b.use_record;
            let edge = blade
                .as_ref()
                .map_or(f64::NAN, |bl| bl.edge_distance(&u.point));
            println!(
                "    {region:<7} {count:>5} uses, best U_tau={:.2} sample={} eps={:.3} U_g={:.3e} edge_dist={:.2}mm use=({:.1},{:.1},{:.1})mm normal=({:.2},{:.2},{:.2})",
                b.value,
                b.sample,
                b.grasp.epsilon.value,
                u.u_g,
                edge * 1e3,
                u.point.x * 1e3,
                u.point.y * 1e3,
                u.point.z * 1e3,
                u.normal_out.x,
                u.normal_out.y,
                u.normal_out.z,
            );
        }
    }
    Ok(())
}
