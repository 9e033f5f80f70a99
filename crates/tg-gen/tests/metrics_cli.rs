//! End-to-end tests of `tg-gen metrics`: contacts files with hand-computed metrics, a
//! real grasp of a built-in object, and malformed files.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::{Value, json};

fn tg_gen() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tg-gen"))
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tg-gen-metrics-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn run(args: &[&str]) -> Output {
    tg_gen().args(args).output().unwrap()
}

/// Runs `args` and parses the JSON it prints, failing with its stderr.
fn run_json(args: &[&str]) -> Value {
    let out = run(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn contacts_json(path: &Path) -> Value {
    run_json(&["metrics", "--contacts", path.to_str().unwrap(), "--json"])
}

/// A printed number: a JSON number, or `"inf"`, `"-inf"`, `"nan"`.
fn num(v: &Value) -> f64 {
    match v {
        Value::Number(n) => n.as_f64().unwrap(),
        Value::String(s) if s == "inf" => f64::INFINITY,
        Value::String(s) if s == "-inf" => f64::NEG_INFINITY,
        Value::String(s) if s == "nan" => f64::NAN,
        other => panic!("not a number: {other}"),
    }
}

/// Interior-point LP values: 1e-6 relative.
fn assert_close(got: f64, want: f64, what: &str) {
    assert!(
        (got - want).abs() <= 1e-6 * want.abs().max(1e-9),
        "{what}: got {got}, want {want}"
    );
}

/// `a` and `b` agree: numbers to 1e-9 relative (serde_json reads decimals to within
/// an ulp, without its `float_roundtrip` feature), everything else exactly.
fn assert_same_json(a: &Value, b: &Value, path: &str) {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!(
                (x - y).abs() <= 1e-9 * x.abs().max(y.abs()).max(1e-300),
                "{path}: {x} != {y}"
            );
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{path}");
            for (k, (x, y)) in x.iter().zip(y).enumerate() {
                assert_same_json(x, y, &format!("{path}[{k}]"));
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            let keys = |o: &serde_json::Map<String, Value>| o.keys().cloned().collect::<Vec<_>>();
            assert_eq!(keys(x), keys(y), "{path}");
            for (k, x) in x {
                assert_same_json(x, &y[k], &format!("{path}.{k}"));
            }
        }
        _ => assert_eq!(a, b, "{path}"),
    }
}

fn e_h(v: &Value) -> Vec<f64> {
    v["grasp"]["e_h"]["values"]
        .as_array()
        .unwrap()
        .iter()
        .map(num)
        .collect()
}

/// The task values of `task` in the three modes of Table 6.2, in that order.
fn task(v: &Value, name: &str) -> Vec<f64> {
    let modes: Vec<&str> = v["modes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["mode"].as_str().unwrap())
        .collect();
    assert_eq!(modes, ["default", "no_robustness", "extra_robustness"]);
    let values: Vec<f64> = v["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|t| t["task"] == name)
        .map(|t| num(&t["value"]))
        .collect();
    assert_eq!(values.len(), 3, "{name}");
    values
}

/// Two fingers squeeze the object along x at x = +-a (inward normals -+x), centre of
/// mass at the origin, a use point at height h.
fn two_fingers(a: f64, mu: f64, h: f64, normal_out: [f64; 3], extra: Value) -> Value {
    let mut file = json!({
        "contacts": [
            {"point": [a, 0.0, 0.0], "normal_in": [-1.0, 0.0, 0.0], "mu": mu},
            {"point": [-a, 0.0, 0.0], "normal_in": [1.0, 0.0, 0.0], "mu": mu},
        ],
        "center_of_mass": [0.0, 0.0, 0.0],
        "max_radius_m": 0.05,
        "mass_kg": 0.2,
        "inertia_kg_m2": 0.002,
        "approach": [0.0, -1.0, 0.0],
        "use": {"point": [0.0, 0.0, h], "normal_out": normal_out, "u_g_per_m2": 2e8},
    });
    if let (Some(obj), Value::Object(more)) = (file.as_object_mut(), extra) {
        obj.extend(more);
    }
    file
}

#[test]
fn two_opposing_contacts_match_hand_calculations() {
    let dir = temp_dir("two");
    let (a, mu, h, mass, inertia) = (0.03, 0.5, 0.2, 0.2, 0.002);
    let (g, f_max, alpha) = (9.81, 15.0, 1000.0);
    let tau = inertia * alpha;

    // Use face on top (outward +z), the wrist turning about -y.
    let top = write(
        &dir,
        "top.json",
        &two_fingers(a, mu, h, [0.0, 0.0, 1.0], json!({})).to_string(),
    );
    let v = contacts_json(&top);
    let grasp = &v["grasp"];
    assert_eq!(grasp["contacts"], 2);
    // Two point contacts cannot resist a torque about the line through them.
    assert_eq!(num(&grasp["epsilon"]["value"]), -1.0);
    assert_eq!(grasp["epsilon"]["status"], "not_force_closure");
    assert_eq!(grasp["force_closure"], false);
    assert_eq!(num(&grasp["epsilon"]["torque_normaliser_m"]), 0.05);
    // E_h (thesis eq. 5.5), unit weight: along x one finger pushes it (sum n = 1); along y
    // or z friction holds it, both fingers pressing n with mu n each (the basis of a
    // normal +-x puts pyramid edges on y and z), torque balance splitting it evenly:
    // 2 n mu = 1, sum n = 1 / mu.
    let want = [1.0, 1.0, 1.0 / mu, 1.0 / mu, 1.0 / mu, 1.0 / mu];
    for (k, (got, want)) in e_h(&v).iter().zip(want).enumerate() {
        assert_close(*got, want, &format!("E_h[{k}]"));
        assert_eq!(grasp["e_h"]["status"][k], "solved");
    }
    let sum = num(&grasp["e_h"]["sum"]);
    assert_close(sum, 2.0 + 4.0 / mu, "sum E_h");
    assert_eq!(grasp["viable"], false);
    assert_eq!(num(&grasp["inertia_kg_m2"]), inertia);
    let u = &v["use"];
    // E_i (eq. 5.4): the reaction along -z at (0, 0, h) passes through the centre of
    // mass, so friction alone takes the torque tau about y: 2 a mu n = tau.
    assert_close(num(&u["e_i"]["value"]), tau / (a * mu), "E_i");
    assert_eq!(u["e_i"]["status"], "solved");
    // U_tau (eq. 5.6): the fingers' z friction, each at most mu f_max, holds the push
    // w less the weight M g along +z: w = M g + 2 mu f_max.
    assert_close(
        num(&u["u_tau"]["value"]),
        mass * g + 2.0 * mu * f_max,
        "U_tau",
    );
    assert_eq!(u["u_tau"]["status"], "solved");
    // delta (eq. 5.3): no torque about the centre of mass.
    assert_eq!(num(&u["delta"]), 0.0);
    assert_eq!(num(&u["u_g_per_m2"]), 2e8);
    // Tasks: pick = -sum E_h in every mode; cut passes only without the eps threshold
    // (U_g 2e8 >= 1e8); beat fails on delta.
    assert_eq!(task(&v, "pick"), [-sum; 3]);
    let cut = task(&v, "cut");
    assert_eq!(cut[0], f64::NEG_INFINITY);
    assert_eq!(cut[1], num(&u["u_tau"]["value"]));
    assert_eq!(cut[2], f64::NEG_INFINITY);
    assert_eq!(task(&v, "beat"), [f64::NEG_INFINITY; 3]);

    // Use face at height h looking -x, the wrist turning about -y: the reaction +x at
    // the lever h alone takes the torque (delta = 1, E_i = tau / h, the finger at -a
    // balancing its force). U_tau: the push w along +x gives a torque h w about y that
    // the fingers' opposite z friction t = h w / (2 a) takes, t <= mu n_i, and
    // n_1 - n_2 = w - M g with n_i <= f_max: w = min(2 a mu f_max / h,
    // (f_max + M g) / (1 + h / (2 a mu))).
    let side = write(
        &dir,
        "side.json",
        &two_fingers(a, mu, h, [-1.0, 0.0, 0.0], json!({})).to_string(),
    );
    let v = contacts_json(&side);
    let u = &v["use"];
    assert_close(num(&u["e_i"]["value"]), tau / h, "E_i side");
    assert_eq!(num(&u["delta"]), 1.0);
    let w = (2.0 * a * mu * f_max / h).min((f_max + mass * g) / (1.0 + h / (2.0 * a * mu)));
    assert_close(num(&u["u_tau"]["value"]), w, "U_tau side");
    // beat without robustness (eps -1 >= -inf, delta 1, sum E_h finite): I / E_i.
    let beat = task(&v, "beat");
    assert_close(beat[1], inertia / (tau / h), "beat");
    assert_eq!((beat[0], beat[2]), (f64::NEG_INFINITY, f64::NEG_INFINITY));

    // Physics overrides are used and echoed: no gravity, f_max 10 N: w = 2 mu f_max.
    let physics =
        json!({"physics": {"f_max_n": 10.0, "gravity_m_s2": 0.0, "friction_model": "cone"}});
    let light = write(
        &dir,
        "light.json",
        &two_fingers(a, mu, h, [0.0, 0.0, 1.0], physics).to_string(),
    );
    let v = contacts_json(&light);
    assert_eq!(
        v["physics"],
        json!({"gravity_m_s2": 0.0, "f_max_n": 10.0, "alpha_impact_rad_s2": 1000.0, "friction_model": "cone"})
    );
    assert_close(
        num(&v["use"]["u_tau"]["value"]),
        2.0 * mu * 10.0,
        "U_tau light",
    );
    // The exact cone and the pyramid agree where the force lies along a pyramid edge.
    for (got, want) in e_h(&v).iter().zip(want) {
        assert_close(*got, want, "E_h cone");
    }
}

/// Three fingers at 120 degrees on a circle of radius r in the xy plane, normals radial
/// inward; contact 0 on +x.
fn three_fingers(r: f64, mu: f64) -> Vec<Value> {
    (0..3)
        .map(|k| {
            let t = 2.0 * PI * k as f64 / 3.0;
            json!({"point": [r * t.cos(), r * t.sin(), 0.0], "normal_in": [-t.cos(), -t.sin(), 0.0], "mu": mu})
        })
        .collect()
}

#[test]
fn symmetric_three_finger_grasp_matches_hand_calculations() {
    let dir = temp_dir("three");
    let mu: f64 = 0.5;
    let file = json!({
        "contacts": three_fingers(0.04, mu),
        "center_of_mass": [0.0, 0.0, 0.0],
        "max_radius_m": 0.05,
    });
    let path = write(&dir, "three.json", &file.to_string());
    let v = contacts_json(&path);
    let s3 = 3f64.sqrt();
    // +x load (E_h[0]: the contacts must push -x): finger 0 pushes along its normal
    // (sum n = 1); fingers 1 and 2 give at most -1/2 + mu sqrt3/2 < 1 per unit normal
    // force along -x, so they cannot do better.
    // -x load: fingers 1 and 2 push, each 1/2 + mu sqrt3/2 along +x per unit normal force
    // (opposite tangential forces, so no torque about z): sum n = 2 / (1 + sqrt3 mu).
    // y loads: -y = (u300 + u240) / sqrt3, finger 1's normal direction (cost 1) and the
    // -x case turned by 240 degrees: sum n <= (1 + 2 / (1 + sqrt3 mu)) / sqrt3, attained
    // (a dual certificate with a z torque exists: scipy's HiGHS gives the same optimum
    // for mu = 0.3, 0.5, 1). z loads: friction only, mu n per finger: sum n = 1 / mu.
    let minus_x = 2.0 / (1.0 + s3 * mu);
    let y = (1.0 + minus_x) / s3;
    let want = [1.0, minus_x, y, y, 1.0 / mu, 1.0 / mu];
    let got = e_h(&v);
    for (k, (got, want)) in got.iter().zip(want).enumerate() {
        assert_close(*got, want, &format!("E_h[{k}]"));
        assert_eq!(v["grasp"]["e_h"]["status"][k], "solved");
    }
    assert_eq!(
        v["grasp"]["e_h"]["gravity"],
        json!(["+x", "-x", "+y", "-y", "+z", "-z"])
    );
    let grasp = &v["grasp"];
    assert_eq!(grasp["force_closure"], true);
    assert_eq!(grasp["epsilon"]["status"], "force_closure");
    let eps = num(&grasp["epsilon"]["value"]);
    assert!(eps > 0.0 && num(&grasp["epsilon"]["hull_volume"]) > 0.0);
    // The viable test, eq. 6.1, on the printed values (here both hold).
    let viable = eps > 0.15 && got.iter().sum::<f64>() < 250.0;
    assert!(viable, "eps {eps}");
    assert_eq!(grasp["viable"], viable);
    // Without a use location and an inertia: grasp metrics only.
    assert_eq!(grasp["inertia_kg_m2"], Value::Null);
    assert_eq!(v["use"], Value::Null);
    assert_eq!(v["tasks"], Value::Null);

    // The inertia tensor about the centre of mass with the palm origin: thesis 5.3.3.1,
    // I = d^T T d + m |r_perp|^2 about the approach axis z through (0.1, 0, 0.3).
    let (m, t) = (0.5, [1e-4, 2e-4, 3e-4]);
    let mut with_use = file.clone();
    let obj = with_use.as_object_mut().unwrap();
    obj.insert("mass_kg".into(), json!(m));
    obj.insert(
        "inertia_tensor_kg_m2".into(),
        json!([[t[0], 0.0, 0.0], [0.0, t[1], 0.0], [0.0, 0.0, t[2]]]),
    );
    obj.insert("palm_origin".into(), json!([0.1, 0.0, 0.3]));
    obj.insert("approach".into(), json!([0.0, 0.0, 2.0]));
    obj.insert(
        "use".into(),
        json!({"point": [0.0, 0.04, 0.0], "normal_out": [0.0, 1.0, 0.0]}),
    );
    let path = write(&dir, "three-use.json", &with_use.to_string());
    let v = contacts_json(&path);
    let inertia = num(&v["grasp"]["inertia_kg_m2"]);
    assert!((inertia - (t[2] + m * 0.01)).abs() < 1e-15, "{inertia}");
    let u = &v["use"];
    // The inward normal at (0, r, 0) points at the centre of mass: no torque, delta 0.
    assert_eq!(num(&u["delta"]), 0.0);
    // Force closure: every LP is feasible.
    assert!(num(&u["e_i"]["value"]).is_finite() && u["e_i"]["status"] == "solved");
    assert!(num(&u["u_tau"]["value"]) > 0.0 && u["u_tau"]["status"] == "solved");
    // No U_g in the file: NaN, so cut is -inf in every mode.
    assert!(num(&u["u_g_per_m2"]).is_nan());
    assert_eq!(task(&v, "cut"), [f64::NEG_INFINITY; 3]);
    assert_eq!(task(&v, "beat"), [f64::NEG_INFINITY; 3]);
    let sum = num(&v["grasp"]["e_h"]["sum"]);
    assert_close(sum, e_h(&v).iter().sum(), "sum E_h");
    assert_eq!(task(&v, "pick"), [-sum; 3]);
}

#[test]
fn user_tasks_come_from_a_task_file() {
    let dir = temp_dir("tasks");
    let file = two_fingers(0.03, 0.5, 0.2, [-1.0, 0.0, 0.0], json!({}));
    let contacts = write(&dir, "two.json", &file.to_string());
    let tasks = write(
        &dir,
        "tasks.toml",
        "modes = [\"no_robustness\"]\n\n[[user]]\nname = \"lever\"\nrequire = \"delta >= tau_delta\"\nscore = \"U_tau - E_h\"\n",
    );
    let v = run_json(&[
        "metrics",
        "--contacts",
        contacts.to_str().unwrap(),
        "--tasks",
        tasks.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(v["modes"].as_array().unwrap().len(), 1);
    let names: Vec<&str> = v["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["task"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["pick", "cut", "beat", "lever"]);
    let lever = &v["tasks"][3];
    assert_eq!(lever["mode"], "no_robustness");
    let want = num(&v["use"]["u_tau"]["value"]) - num(&v["grasp"]["e_h"]["sum"]);
    assert!(
        (num(&lever["value"]) - want).abs() <= 1e-12 * want.abs(),
        "{lever}"
    );

    // A bad expression names the task file, the task and the token.
    let bad = write(
        &dir,
        "bad.toml",
        "[[user]]\nname = \"oops\"\nscore = \"U_tau + frobnicate\"\n",
    );
    let out = run(&[
        "metrics",
        "--contacts",
        contacts.to_str().unwrap(),
        "--tasks",
        bad.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("oops") && err.contains("frobnicate"),
        "{err}"
    );
}

/// A force-closure grasp of the built-in chess pawn by the Barrett hand (force closure
/// already at mu = 0.2, so also at the rubber links' 1.0).
const PAWN_X: &str = "0.463,0.373,0.139,0.867,0.006,0.503";

#[test]
fn builtin_grasp_with_a_use_location_is_consistent() {
    let v = run_json(&[
        "metrics",
        "--object",
        "builtin:chess_pawn",
        "--x",
        PAWN_X,
        "--use-x",
        "0.3,0.9",
        "--json",
    ]);
    assert_eq!(v["object"], "chess_pawn");
    assert_eq!(v["grasp_status"], "ok");
    let grasp = &v["grasp"];
    assert!(grasp["contacts"].as_u64().unwrap() >= 2);
    let eps = num(&grasp["epsilon"]["value"]);
    assert!(eps > 0.0 && eps.is_finite(), "{eps}");
    assert_eq!(grasp["force_closure"], true);
    assert!(num(&grasp["epsilon"]["hull_volume"]) > 0.0);
    let eh = e_h(&v);
    assert!(eh.iter().all(|e| e.is_finite() && *e > 0.0), "{eh:?}");
    for k in 0..6 {
        assert_eq!(grasp["e_h"]["status"][k], "solved");
    }
    let sum = num(&grasp["e_h"]["sum"]);
    assert_close(sum, eh.iter().sum(), "sum E_h");
    assert_eq!(grasp["viable"], eps > 0.15 && sum < 250.0);
    let inertia = num(&grasp["inertia_kg_m2"]);
    assert!(inertia.is_finite() && inertia > 0.0);
    let u = &v["use"];
    assert_eq!(u["mapping"], "uniform");
    assert!(u["triangle"].is_u64());
    let e_i = num(&u["e_i"]["value"]);
    assert!(e_i.is_finite() && e_i > 0.0, "force closure: E_i is finite");
    assert!(num(&u["u_tau"]["value"]) >= 0.0);
    let delta = num(&u["delta"]);
    assert!((0.0..=1.0).contains(&delta));
    assert!(num(&u["u_g_per_m2"]).is_finite());
    assert_eq!(task(&v, "pick"), [-sum; 3]);

    // The grasp as a contacts file gives the same numbers.
    let dir = temp_dir("pawn");
    let path = write(&dir, "pawn.json", &v["contacts_input"].to_string());
    let direct = contacts_json(&path);
    for key in ["grasp", "physics", "modes", "tasks"] {
        assert_same_json(&direct[key], &v[key], key);
    }
    let mut grasp_use = v["use"].as_object().unwrap().clone();
    for key in ["mapping", "map_input", "triangle"] {
        grasp_use.remove(key);
    }
    assert_same_json(&direct["use"], &Value::Object(grasp_use), "use");

    // The text form says the same in short.
    let text = run(&[
        "metrics",
        "--object",
        "builtin:chess_pawn",
        "--x",
        PAWN_X,
        "--use-dir",
        "0.3,0.9",
    ]);
    assert!(text.status.success());
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains("force_closure") && text.contains("pick"),
        "{text}"
    );

    // Without a use location: grasp metrics only; a grasp that is not force closure gets
    // no E_h (the data loop's rule) and reads as infeasible for pick.
    let v = run_json(&[
        "metrics",
        "--object",
        "builtin:mug",
        "--x",
        "0.9,0.2,0.7,0.5,0.5,0.5",
        "--json",
    ]);
    assert_eq!(v["grasp"]["force_closure"], false);
    assert_eq!(num(&v["grasp"]["epsilon"]["value"]), -1.0);
    assert_eq!(v["grasp"]["e_h"], Value::Null);
    assert_eq!(v["grasp"]["viable"], false);
    assert_eq!((&v["use"], &v["tasks"]), (&Value::Null, &Value::Null));
    let v = run_json(&[
        "metrics",
        "--object",
        "builtin:mug",
        "--x",
        "0.9,0.2,0.7,0.5,0.5,0.5",
        "--use-x",
        "0.5,0.5",
        "--json",
    ]);
    assert_eq!(task(&v, "pick"), [f64::NEG_INFINITY; 3]);

    // Bad points are refused by name.
    let out = run(&[
        "metrics",
        "--object",
        "builtin:mug",
        "--x",
        PAWN_X,
        "--use-x",
        "0.5,1.5",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--use-x"));
}

#[test]
fn malformed_contacts_files_fail_with_file_field_and_line() {
    let dir = temp_dir("bad");
    let cases = [
        // A syntax error: serde_json's line and column.
        (
            "syntax.json",
            "{\n  \"contacts\": [],\n  \"center_of_mass\": [0, 0, 0],\n  \"max_radius_m\": 0.1,\n}\n",
            vec!["line 5"],
        ),
        // A bad value: the field and its line.
        (
            "mu.json",
            "{\n  \"contacts\": [\n    {\"point\": [0, 0, 0], \"normal_in\": [1, 0, 0], \"mu\": -0.5}\n  ],\n  \"center_of_mass\": [0, 0, 0],\n  \"max_radius_m\": 0.1\n}\n",
            vec!["`mu`", "line 3"],
        ),
        (
            "type.json",
            "{\n  \"contacts\": [],\n  \"center_of_mass\": [0, \"zero\", 0],\n  \"max_radius_m\": 0.1\n}\n",
            vec!["`center_of_mass`", "line 3"],
        ),
        (
            "normal.json",
            "{\n  \"contacts\": [\n    {\"point\": [0, 0, 0], \"normal_in\": [0, 0, 0], \"mu\": 0.5}\n  ],\n  \"center_of_mass\": [0, 0, 0],\n  \"max_radius_m\": 0.1\n}\n",
            vec!["`normal_in`", "zero length", "line 3"],
        ),
        (
            "missing.json",
            "{\n  \"contacts\": [\n    {\"point\": [0, 0, 0], \"normal_in\": [1, 0, 0]}\n  ],\n  \"center_of_mass\": [0, 0, 0],\n  \"max_radius_m\": 0.1\n}\n",
            vec!["`mu`", "line 3"],
        ),
        (
            "unknown.json",
            "{\n  \"contacts\": [],\n  \"centre_of_mass\": [0, 0, 0],\n  \"max_radius_m\": 0.1\n}\n",
            vec!["`centre_of_mass`", "line 3"],
        ),
        // A rule between fields.
        (
            "use.json",
            "{\n  \"contacts\": [],\n  \"center_of_mass\": [0, 0, 0],\n  \"max_radius_m\": 0.1,\n  \"use\": {\"point\": [0, 0, 0], \"normal_out\": [0, 0, 1]}\n}\n",
            vec!["`use` needs `mass_kg`"],
        ),
    ];
    for (name, text, wants) in cases {
        let path = write(&dir, name, text);
        let out = run(&["metrics", "--contacts", path.to_str().unwrap(), "--json"]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{name} was accepted");
        assert_eq!(out.status.code(), Some(1), "{name}: {err}");
        assert!(err.contains(name), "{name}: {err}");
        for want in wants {
            assert!(err.contains(want), "{name}: no {want:?} in {err}");
        }
        assert!(!err.contains("panicked"), "{name}: {err}");
        assert!(out.stdout.is_empty(), "{name}");
    }
    let out = run(&[
        "metrics",
        "--contacts",
        dir.join("absent.json").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("absent.json"));
}
