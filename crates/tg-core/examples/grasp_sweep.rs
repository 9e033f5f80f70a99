//! Grasp sweep: every built-in object and every mesh of the shared test set, grasped by
//! the Barrett hand from N random unbiased pregrasps (issue 3's robustness check).
//!
//! `cargo run --release -p tg-core --example grasp_sweep -- [N] [seed]` (N default 10000).
//! Meshes come from `$TGRASP_SHARED_MESHES` or `../shared/meshes` beside the repository:
//! PSB `.off` files have no unit and are scaled to a 0.3 m longest side; scanned `.obj`
//! files are in metres. Each simulate runs under `catch_unwind`, so a panic is counted,
//! not fatal. Prints one row per object: status fractions, errors, panics, mean contacts
//! of ok grasps and the mean time per grasp.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::Instant;

use tg_core::grasp::{GraspConfig, GraspObject, GraspSim, GraspStatus};
use tg_core::hand::Hand;
use tg_core::mass::mass_properties;
use tg_core::mesh::{Mesh, Scale};
use tg_core::sample::PregraspMapper;
use tg_core::stream::{Stream, object_id};

/// The longest side PSB meshes (unitless) are scaled to, in metres.
pub const PSB_LONGEST_SIDE_M: f64 = 0.3;

/// The tally of one object's sweep.
#[derive(Debug, Clone, Default)]
pub struct Tally {
    /// Object name (built-in name or path relative to the mesh folder).
    pub name: String,
    /// Triangles of the repaired mesh.
    pub triangles: usize,
    /// Grasps tried.
    pub n: usize,
    /// Outcomes per status: ok, missed, start_in_collision, no_contact_after_close.
    pub status: [usize; 4],
    /// Simulations that returned an error, with the first message.
    pub errors: usize,
    /// The first error message, if any.
    pub first_error: Option<String>,
    /// Simulations that panicked.
    pub panics: usize,
    /// Sum of the contact counts of ok grasps.
    pub contacts_ok: usize,
    /// Seconds spent in simulate.
    pub seconds: f64,
    /// Why the object could not be set up at all (mesh, mass or sampler failure).
    pub setup_error: Option<String>,
}

impl Tally {
    /// The fraction of grasps with status index `k`.
    pub fn fraction(&self, k: usize) -> f64 {
        self.status.get(k).copied().unwrap_or(0) as f64 / self.n.max(1) as f64
    }
}

/// The folder of shared meshes, if it exists.
pub fn shared_meshes() -> Option<PathBuf> {
    let dir = std::env::var_os("TGRASP_SHARED_MESHES").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/meshes"),
        PathBuf::from,
    );
    dir.is_dir().then_some(dir)
}

/// Every `.off` and `.obj` file under `dir`, sorted, with the scale it is loaded at.
pub fn mesh_files(dir: &Path) -> Vec<(PathBuf, Scale)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
                continue;
            }
            match p.extension().and_then(|x| x.to_str()) {
                Some("off") => out.push((p, Scale::LongestSideM(PSB_LONGEST_SIDE_M))),
                Some("obj") => out.push((p, Scale::Factor(1.0))),
                _ => {}
            }
        }
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

/// Grasps `mesh` from `n` unbiased pregrasps of stream (`seed`, object id of `name`).
pub fn sweep_mesh(sim: &GraspSim, name: &str, mesh: &Mesh, n: usize, seed: u64) -> Tally {
    let mut t = Tally {
        name: name.to_string(),
        triangles: mesh.tri.triangles.len(),
        n,
        ..Tally::default()
    };
    let setup = || -> Result<(PregraspMapper, GraspObject), String> {
        let mass = mass_properties(mesh, 1000.0).map_err(|e| format!("mass: {e}"))?;
        let mapper = PregraspMapper::new(&mesh.tri, mass.center_of_mass, mass.max_radius_m)
            .map_err(|e| format!("mapper: {e}"))?;
        let object = GraspObject::new(&mesh.tri).map_err(|e| format!("object: {e}"))?;
        Ok((mapper, object))
    };
    let (mapper, object) = match setup() {
        Ok(x) => x,
        Err(e) => {
            t.setup_error = Some(e);
            return t;
        }
    };
    let id = object_id(name);
    for i in 0..n {
        let pregrasp = mapper.unbiased(&Stream::new(seed, id, i as u64).unit_point::<6>());
        let start = Instant::now();
        let result = catch_unwind(AssertUnwindSafe(|| sim.simulate(&object, &pregrasp)));
        t.seconds += start.elapsed().as_secs_f64();
        match result {
            Err(_) => t.panics += 1,
            Ok(Err(e)) => {
                t.errors += 1;
                t.first_error.get_or_insert_with(|| e.to_string());
            }
            Ok(Ok(out)) => {
                let k = match out.status {
                    GraspStatus::Ok => 0,
                    GraspStatus::Missed => 1,
                    GraspStatus::StartInCollision => 2,
                    GraspStatus::NoContactAfterClose => 3,
                };
                if let Some(s) = t.status.get_mut(k) {
                    *s += 1;
                }
                if k == 0 {
                    t.contacts_ok += out.contacts.len();
                }
            }
        }
    }
    t
}

/// Sweeps every built-in object (`n` grasps each) and every shared mesh (`n_shared`
/// each) with the Barrett hand, calling `each` on every finished tally.
pub fn sweep_all(n: usize, n_shared: usize, seed: u64, mut each: impl FnMut(&Tally)) -> Vec<Tally> {
    let sim = GraspSim::new(
        Hand::barrett_bh8_280().expect("the built-in Barrett hand is valid"),
        GraspConfig::default(),
    )
    .expect("the default config is valid");
    let mut out = Vec::new();
    let mut push = |t: Tally| {
        each(&t);
        out.push(t);
    };
    for spec in tg_core::objects::catalogue() {
        let name = spec.name;
        let t = match tg_core::objects::build(name).map(|tri| Mesh::from_trimesh(name, tri)) {
            Some(Ok(mesh)) => sweep_mesh(&sim, name, &mesh, n, seed),
            other => Tally {
                name: name.to_string(),
                n,
                setup_error: Some(format!("cannot build: {other:?}")),
                ..Tally::default()
            },
        };
        push(t);
    }
    if let Some(dir) = shared_meshes() {
        for (path, scale) in mesh_files(&dir) {
            let name = path
                .strip_prefix(&dir)
                .unwrap_or(&path)
                .display()
                .to_string();
            let t = match Mesh::load(&path, scale) {
                Ok(mesh) => sweep_mesh(&sim, &name, &mesh, n_shared, seed),
                Err(e) => Tally {
                    name,
                    n: n_shared,
                    setup_error: Some(format!("load: {e}")),
                    ..Tally::default()
                },
            };
            push(t);
        }
    }
    out
}

/// One table row.
pub fn row(t: &Tally) -> String {
    let ok = t.status.first().copied().unwrap_or(0);
    format!(
        "| {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {} | {} | {:.1} | {:.0} |{}",
        t.name,
        t.triangles,
        t.fraction(0),
        t.fraction(1),
        t.fraction(2),
        t.fraction(3),
        t.errors,
        t.panics,
        t.contacts_ok as f64 / ok.max(1) as f64,
        1e6 * t.seconds / t.n.max(1) as f64,
        t.setup_error
            .as_deref()
            .or(t.first_error.as_deref())
            .map_or_else(String::new, |e| format!(" {e}")),
    )
}

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args
        .next()
        .map_or(10_000, |a| a.parse().expect("N: a count"));
    let seed: u64 = args
        .next()
        .map_or(1, |a| a.parse().expect("seed: an integer"));
    match shared_meshes() {
        Some(dir) => println!(
            "Barrett, {n} unbiased pregrasps per object, seed {seed}; shared meshes from {} \
             (PSB .off scaled to a {PSB_LONGEST_SIDE_M} m longest side, .obj in metres)",
            dir.display()
        ),
        None => println!(
            "Barrett, {n} unbiased pregrasps per object, seed {seed}; no shared mesh folder \
             (set TGRASP_SHARED_MESHES): built-in objects only"
        ),
    }
    println!(
        "| object | triangles | ok | missed | start_in_collision | no_contact_after_close | errors | panics | contacts/ok | us/grasp |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let all = sweep_all(n, n, seed, |t| println!("{}", row(t)));
    let total: usize = all.iter().map(|t| t.n).sum();
    let ok: usize = all.iter().map(|t| t.status[0]).sum();
    let secs: f64 = all.iter().map(|t| t.seconds).sum();
    let panics: usize = all.iter().map(|t| t.panics).sum();
    let errors: usize = all.iter().map(|t| t.errors).sum();
    println!(
        "total: {} objects, {total} grasps, ok {:.3}, {errors} errors, {panics} panics, {:.0} us/grasp",
        all.len(),
        ok as f64 / total.max(1) as f64,
        1e6 * secs / total.max(1) as f64
    );
}
