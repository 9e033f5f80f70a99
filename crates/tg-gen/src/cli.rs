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
