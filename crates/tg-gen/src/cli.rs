//! Command-line arguments (clap derive).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// tgrasp's generator and inspection tool.
#[derive(Debug, Parser)]
#[command(name = "tg-gen", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Load a mesh file, repair it and print its report and mass properties.
    Mesh(MeshArgs),
    /// Write the built-in objects as OFF files plus a TOML catalogue.
    Objects(ObjectsArgs),
    /// Load a hand and print every link's pose in the palm frame for a DoF vector.
    Hand(HandArgs),
    /// Map a point of [0,1]^6 to a pregrasp, run the grasp policy, print the contacts.
    Grasp(GraspArgs),
    /// Generate data: a process pool with a watchdog writing MCAP shards (the main job).
    Generate(GenerateArgs),
    /// Merge a run's shards into one file per object, in sample-index order.
    Merge(MergeArgs),
    /// Summarise shards: record counts, viable fraction, statuses, schemas, damage.
    Inspect(InspectArgs),
    /// The top-K (grasp, use) pairs of a task per object (thesis 6.2, direct optimisation).
    Best(BestArgs),
    /// Export a run to another dataset format.
    Export(ExportArgs),
    /// Measure throughput on a fixed workload (the thesis' round 2 as the yardstick).
    Bench(BenchArgs),
    /// A worker process of `generate` (started by the supervisor, not by hand).
    #[command(hide = true)]
    Worker(WorkerArgs),
    /// Score one grasp (a pregrasp run through the grasp policy, or contacts from a JSON file): every metric and task.
    #[command(long_about = crate::commands::metrics::LONG_ABOUT)]
    Metrics(MetricsArgs),
}

/// How to scale a mesh from file units to metres.
#[derive(Debug, Args)]
#[group(multiple = false)]
pub struct ScaleArgs {
    /// Multiply the file's coordinates by this factor to get metres.
    #[arg(long)]
    pub scale: Option<f64>,
    /// Scale so that the longest bounding-box side is this many metres.
    #[arg(long = "size-m")]
    pub size_m: Option<f64>,
}

/// Arguments of `tg-gen mesh`.
#[derive(Debug, Args)]
pub struct MeshArgs {
    /// The mesh file (.off, .obj, .stl, .ply).
    pub path: PathBuf,
    /// Scaling to metres.
    #[command(flatten)]
    pub scale: ScaleArgs,
    /// Density of the homogeneous solid (kg/m^3).
    #[arg(long, default_value_t = tg_core::mass::DEFAULT_DENSITY_KG_M3)]
    pub density: f64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `tg-gen objects`.
#[derive(Debug, Args)]
pub struct ObjectsArgs {
    /// Output folder (created if missing).
    #[arg(long, default_value = "tgrasp-objects")]
    pub out: PathBuf,
    /// Density of the objects (kg/m^3).
    #[arg(long, default_value_t = tg_core::mass::DEFAULT_DENSITY_KG_M3)]
    pub density: f64,
    /// Print the reports as a JSON array instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `tg-gen hand`.
#[derive(Debug, Args)]
pub struct HandArgs {
    /// `barrett`, `parallel-jaw`, a TOML hand description or a URDF file.
    #[arg(long, default_value = "barrett")]
    pub hand: String,
    /// TOML sidecar of a URDF hand (couplings, closing directions, materials).
    #[arg(long)]
    pub sidecar: Option<PathBuf>,
    /// DoF values, comma separated, in the hand's units (rad or m); default: open.
    #[arg(long, allow_hyphen_values = true)]
    pub dofs: Option<String>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `tg-gen grasp`.
#[derive(Debug, Args)]
pub struct GraspArgs {
    /// A mesh file, or `builtin:NAME` for a built-in object.
    #[arg(long)]
    pub object: String,
    /// Scaling of a mesh file to metres.
    #[command(flatten)]
    pub scale: ScaleArgs,
    /// Density of the object (kg/m^3).
    #[arg(long, default_value_t = tg_core::mass::DEFAULT_DENSITY_KG_M3)]
    pub density: f64,
    /// `barrett`, `parallel-jaw`, a TOML hand description or a URDF file.
    #[arg(long, default_value = "barrett")]
    pub hand: String,
    /// TOML sidecar of a URDF hand.
    #[arg(long)]
    pub sidecar: Option<PathBuf>,
    /// The pregrasp parameterisation: `unbiased` or `minimal` (thesis 5.3.1.2).
    #[arg(long, default_value = "unbiased")]
    pub param: String,
    /// Six numbers in [0,1]: unbiased (dof, s0, s1, q0, q1, q2), minimal (ox, oy, roll, pitch, yaw, dof).
    #[arg(long)]
    pub x: String,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `tg-gen generate`.
#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// TOML configuration (default: the thesis' second round on the built-in objects).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output folder (default `tgrasp-data`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker processes (default: one per core).
    #[arg(long)]
    pub workers: Option<usize>,
    /// Samples (pregrasps) per object.
    #[arg(long)]
    pub samples: Option<u64>,
    /// Time budget in seconds; with it, `--samples 0` runs until the time is up.
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Run seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Objects, comma separated: mesh files, `builtin:NAME` or `builtin:*`.
    #[arg(long)]
    pub objects: Option<String>,
    /// Continue the run in this folder (stopped, killed or with a larger --samples).
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Print the manifest as JSON at the end (and no progress bars).
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `tg-gen merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The run folder.
    pub dir: PathBuf,
    /// Output folder (default DIR/merged).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `tg-gen inspect`.
#[derive(Debug, Args)]
pub struct InspectArgs {
    /// A shard (.mcap) or a run folder.
    pub path: PathBuf,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `tg-gen best`.
#[derive(Debug, Args)]
pub struct BestArgs {
    /// The run folder (its merged files if present, else its shards).
    pub dir: PathBuf,
    /// `pick`, `cut`, `beat` or a user task of the run's config.
    #[arg(long)]
    pub task: String,
    /// Threshold mode of Table 6.2: `default`, `no_robustness`, `extra_robustness`.
    #[arg(long, default_value = "default")]
    pub mode: String,
    /// How many pairs per object.
    #[arg(short = 'k', long = "top", default_value_t = 1)]
    pub k: usize,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `tg-gen export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The run folder.
    pub dir: PathBuf,
    /// Target format: `graspgen`.
    #[arg(long, default_value = "graspgen")]
    pub format: String,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `tg-gen bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Samples per object of the fixed workload.
    #[arg(long, default_value_t = 300)]
    pub samples: u64,
    /// Scratch folder (default: a fresh folder under the system temp dir).
    #[arg(long)]
    pub scratch: Option<PathBuf>,
    /// TOML configuration to measure instead of the thesis' round 2 defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of the hidden `tg-gen worker`.
#[derive(Debug, Args)]
pub struct WorkerArgs {
    /// The run folder.
    #[arg(long)]
    pub run: PathBuf,
    /// Threads of the worker's pool.
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
}
/// Arguments of `tg-gen metrics`: grasp mode (`--object`) or contacts mode (`--contacts`).
#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("input").required(true).args(["object", "contacts"])))]
#[command(group(clap::ArgGroup::new("use_location").args(["use_x", "use_dir"])))]
pub struct MetricsArgs {
    /// Grasp mode: a mesh file, or `builtin:NAME` for a built-in object.
    #[arg(long, requires = "x")]
    pub object: Option<String>,
    /// Contacts mode: a JSON file of contacts (format in `tg-gen metrics --help`).
    #[arg(
        long,
        conflicts_with_all = ["scale", "size_m", "density", "hand", "sidecar", "param", "x", "use_x", "use_dir"]
    )]
    pub contacts: Option<PathBuf>,
    /// Scaling of a mesh file to metres.
    #[command(flatten)]
    pub scale: ScaleArgs,
    /// Density of the object (kg/m^3).
    #[arg(long, default_value_t = tg_core::mass::DEFAULT_DENSITY_KG_M3)]
    pub density: f64,
    /// `barrett`, `parallel-jaw`, a TOML hand description or a URDF file.
    #[arg(long, default_value = "barrett")]
    pub hand: String,
    /// TOML sidecar of a URDF hand.
    #[arg(long)]
    pub sidecar: Option<PathBuf>,
    /// The pregrasp parameterisation: `unbiased` or `minimal` (thesis 5.3.1.2).
    #[arg(long, default_value = "unbiased")]
    pub param: String,
    /// Six numbers in [0,1]: unbiased (dof, s0, s1, q0, q1, q2), minimal (ox, oy, roll, pitch, yaw, dof).
    #[arg(long)]
    pub x: Option<String>,
    /// The use location uniformly on the surface: two numbers s0,s1 in [0,1].
    #[arg(long = "use-x")]
    pub use_x: Option<String>,
    /// The use location by the direction mapping DM: two numbers u,v in [0,1].
    #[arg(long = "use-dir")]
    pub use_dir: Option<String>,
    /// A TOML task configuration (tg_core::task::TaskConfig: modes, U_g threshold, user tasks).
    #[arg(long)]
    pub tasks: Option<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}
