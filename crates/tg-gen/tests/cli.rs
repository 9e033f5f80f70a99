//! End-to-end tests of the `tg-gen` inspection commands.

use std::path::PathBuf;
use std::process::Command;

fn tg_gen() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tg-gen"))
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tg-gen-test-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A 2 x 1 x 0.5 box as OFF text with quads (file units).
const BOX_OFF: &str = "OFF\n# a box\n8 6 0\n0 0 0\n2 0 0\n2 1 0\n0 1 0\n0 0 0.5\n2 0 0.5\n2 1 0.5\n0 1 0.5\n\
4 0 3 2 1\n4 4 5 6 7\n4 0 1 5 4\n4 1 2 6 5\n4 2 3 7 6\n4 3 0 4 7\n";

#[test]
fn mesh_json_reports_scaled_mass_properties() {
    let dir = temp_dir("mesh");
    let path = dir.join("box.off");
    std::fs::write(&path, BOX_OFF).unwrap();
    let out = tg_gen()
        .args([
            "mesh",
            path.to_str().unwrap(),
            "--size-m",
            "0.2",
            "--density",
            "500",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "vertices",
        "faces",
        "shells",
        "watertight",
        "flipped_shells",
        "welded_vertices",
        "degenerate_faces_dropped",
        "volume_m3",
        "mass_kg",
        "center_of_mass",
        "inertia_kg_m2",
        "max_radius_m",
        "bbox_min",
        "bbox_max",
        "mass_method",
        "warnings",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    // Longest side 2 -> 0.2 m: the box is 0.2 x 0.1 x 0.05 m.
    let (a, b, c) = (0.2, 0.1, 0.05);
    let mass = a * b * c * 500.0;
    assert!((v["volume_m3"].as_f64().unwrap() - a * b * c).abs() < 1e-15);
    assert!((v["mass_kg"].as_f64().unwrap() - mass).abs() < 1e-12);
    assert_eq!(v["faces"], 12);
    assert_eq!(v["vertices"], 8);
    assert_eq!(v["watertight"], true);
    assert_eq!(v["mass_method"], "exact");
    let izz = v["inertia_kg_m2"][2][2].as_f64().unwrap();
    assert!((izz - mass * (a * a + b * b) / 12.0).abs() < 1e-15);
    let com: Vec<f64> = v["center_of_mass"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(
        (com[0] - 0.1).abs() < 1e-15
            && (com[1] - 0.05).abs() < 1e-15
            && (com[2] - 0.025).abs() < 1e-15
    );
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn invalid_mesh_fails_with_file_and_line_on_stderr() {
    let dir = temp_dir("bad");
    let path = dir.join("broken.off");
    std::fs::write(&path, "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n").unwrap();
    let out = tg_gen()
        .args(["mesh", path.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(out.stdout.is_empty());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("broken.off") && err.contains("line 6"),
        "{err}"
    );

    let missing = tg_gen()
        .args(["mesh", "/no/such/file.obj"])
        .output()
        .unwrap();
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("/no/such/file.obj"));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn objects_writes_meshes_and_a_catalogue() {
    let dir = temp_dir("objects");
    let out = tg_gen()
        .args(["objects", "--out", dir.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let reports: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let reports = reports.as_array().unwrap();
    assert!(reports.len() >= 12);
    let catalogue: toml::Table = std::fs::read_to_string(dir.join("catalogue.toml"))
        .unwrap()
        .parse()
        .unwrap();
    let entries = catalogue["object"].as_array().unwrap();
    assert_eq!(entries.len(), reports.len());
    let mut splits = std::collections::BTreeSet::new();
    for (entry, report) in entries.iter().zip(reports) {
        let file = dir.join(entry["file"].as_str().unwrap());
        // Each written file reads back as the same closed mesh.
        let back = tg_gen()
            .args(["mesh", file.to_str().unwrap(), "--json"])
            .output()
            .unwrap();
        assert!(back.status.success());
        let back: serde_json::Value = serde_json::from_slice(&back.stdout).unwrap();
        assert_eq!(back["faces"], report["faces"]);
        assert_eq!(back["watertight"], true);
        let (v0, v1) = (
            back["volume_m3"].as_f64().unwrap(),
            report["volume_m3"].as_f64().unwrap(),
        );
        assert!((v0 - v1).abs() <= 1e-12 * v1);
        splits.insert(entry["split"].as_str().unwrap().to_string());
    }
    assert_eq!(
        splits.into_iter().collect::<Vec<_>>(),
        ["test", "train", "val"]
    );
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn hand_prints_link_poses_and_rejects_bad_dofs() {
    let out = tg_gen()
        .args(["hand", "--hand", "barrett", "--dofs", "0.5,1,1,1", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["dofs"].as_array().unwrap().len(), 4);
    assert_eq!(v["dofs"][0]["value"], 0.5);
    let links = v["links"].as_array().unwrap();
    assert_eq!(
        links.len(),
        9,
        "palm, 2 knuckles, 3 proximal and 3 distal links"
    );
    for link in links {
        let q: Vec<f64> = link["quaternion_wxyz"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!((q.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-12);
    }
    let jaw = tg_gen()
        .args(["hand", "--hand", "parallel-jaw", "--json"])
        .output()
        .unwrap();
    assert!(
        jaw.status.success(),
        "{}",
        String::from_utf8_lossy(&jaw.stderr)
    );

    let bad = tg_gen()
        .args(["hand", "--dofs", "0,1,x,1"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("'x' is not a number"));
    let short = tg_gen().args(["hand", "--dofs", "0,1"]).output().unwrap();
    assert!(!short.status.success());
    let unknown = tg_gen()
        .args(["hand", "--hand", "shadow"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&unknown.stderr).contains("shadow"));
}

#[test]
fn grasp_maps_a_point_to_contacts() {
    let out = tg_gen()
        .args([
            "grasp",
            "--object",
            "builtin:mug",
            "--hand",
            "barrett",
            "--x",
            "0.3,0.2,0.7,0.5,0.5,0.5",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["status"], "ok");
    let contacts = v["contacts"].as_array().unwrap();
    assert!(contacts.len() >= 3, "{contacts:?}");
    for c in contacts {
        let n: Vec<f64> = c["normal"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!((n.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-9);
        assert_eq!(c["mu"], 1.0, "rubber Barrett links on plastic");
        assert!(c["separation_m"].as_f64().unwrap().abs() <= 2e-4 + 1e-12);
    }
    // The palm started behind the aimed point and moved along the approach.
    assert!(v["approach_travel_m"].as_f64().unwrap() > 0.0);
    // Same input, same output.
    let again = tg_gen()
        .args([
            "grasp",
            "--object",
            "builtin:mug",
            "--hand",
            "barrett",
            "--x",
            "0.3,0.2,0.7,0.5,0.5,0.5",
            "--json",
        ])
        .output()
        .unwrap();
    assert_eq!(out.stdout, again.stdout);

    let bad = tg_gen()
        .args(["grasp", "--object", "builtin:mug", "--x", "0.1,0.2"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("6 numbers"));
    let outside = tg_gen()
        .args(["grasp", "--object", "builtin:mug", "--x", "0,0,0,0,0,2"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&outside.stderr).contains("outside the unit interval"));
    let unknown = tg_gen()
        .args(["grasp", "--object", "builtin:teapot", "--x", "0,0,0,0,0,0"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&unknown.stderr).contains("teapot"));
}

#[test]
fn a_closed_stdout_pipe_ends_quietly_without_a_panic() {
    let mut child = tg_gen()
        .args(["hand", "--hand", "barrett", "--json"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Close the reading end before the command writes, as `| head -0` would.
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}
