//! The command line as a user runs it: outputs in the contract's format, one-line errors and
//! a non-zero exit on bad input, and no half-written files.

use std::path::PathBuf;
use std::process::Command;

fn wildhand(args: &[&str]) -> (bool, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_wildhand")).args(args).output().unwrap();
    (o.status.success(), String::from_utf8_lossy(&o.stdout).into(), String::from_utf8_lossy(&o.stderr).into())
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wildhand-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn demo_writes_meshes_and_a_summary_and_is_deterministic() {
    let d = tmp("demo");
    let (a, b) = (d.join("a"), d.join("b"));
    for out in [&a, &b] {
        let (ok, stdout, err) = wildhand(&["demo", "--out", out.to_str().unwrap(), "--count", "3", "--seed", "5"]);
        assert!(ok, "{err}");
        assert!(stdout.starts_with("demo: posed 3 hands"), "{stdout}");
    }
    for f in ["hand_00.obj", "hand_02.glb", "summary.json"] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f} differs between runs");
    }
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(a.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["hands"].as_array().unwrap().len(), 3);
    let (ok, stdout, _) = wildhand(&["demo", "--out", a.to_str().unwrap(), "--count", "1", "--json"]);
    assert!(ok);
    let j: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(j["count"], 1);
}

#[test]
fn mesh_json_follows_the_contract() {
    let d = tmp("mesh");
    let out = d.join("m.json");
    let (ok, _, err) = wildhand(&["mesh", "--betas", "0.5,-1", "--pose", "1,-0.5", "--rot", "0,1.57,0", "--out", out.to_str().unwrap()]);
    assert!(ok, "{err}");
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(m["units"], "m");
    assert_eq!(m["joints"].as_array().unwrap().len(), 21);
    let nv = m["vertices"].as_array().unwrap().len();
    assert!(nv > 700);
    assert!(m["faces"].as_array().unwrap().iter().all(|f| f.as_array().unwrap().iter().all(|i| (i.as_u64().unwrap() as usize) < nv)));
    for ext in ["obj", "ply", "glb"] {
        let p = d.join(format!("m.{ext}"));
        let (ok, _, err) = wildhand(&["mesh", "--pose-space", "axis-angle", "--flat-hand-mean", "--out", p.to_str().unwrap()]);
        assert!(ok, "{err}");
        let bytes = std::fs::read(&p).unwrap();
        match ext {
            "glb" => {
                assert_eq!(&bytes[..4], b"glTF");
                assert_eq!(u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize, bytes.len());
            }
            "ply" => assert!(bytes.starts_with(b"ply\nformat binary_little_endian 1.0\n")),
            _ => assert_eq!(String::from_utf8(bytes).unwrap().lines().filter(|l| l.starts_with("v ")).count(), nv),
        }
    }
}

#[test]
fn export_then_info_on_the_file() {
    let d = tmp("export");
    let p = d.join("MANO_LEFT.npz");
    let (ok, _, err) = wildhand(&["model", "export", "--side", "left", "--out", p.to_str().unwrap()]);
    assert!(ok, "{err}");
    let (ok, stdout, err) = wildhand(&["model", "info", "--model", p.to_str().unwrap(), "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["side"], "left");
    let l = v["wrist_to_middle_tip_m"].as_f64().unwrap();
    assert!((0.18..0.19).contains(&l));
}

#[test]
fn bad_input_gives_one_line_errors_and_no_output() {
    let d = tmp("bad");
    let out = d.join("never.json");
    let o = out.to_str().unwrap();
    let bad_model = d.join("junk.pkl");
    std::fs::write(&bad_model, b"\x80\x02cos\nsystem\n(S'true'\ntR.").unwrap();
    let stl = d.join("x.stl");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["mesh", "--pose", "1,2,3,4,5,6,7,8,9,10,11", "--out", o], "at most 10"),
        (vec!["mesh", "--pose-space", "axis-angle", "--pose", "1,2", "--out", o], "needs 45"),
        (vec!["mesh", "--rot", "1,2", "--out", o], "needs 3"),
        (vec!["mesh", "--betas", "nan", "--out", o], "not a finite number"),
        (vec!["mesh", "--ncomps", "50", "--out", o], "outside 1..=45"),
        (vec!["mesh", "--model", "/no/such/MANO_RIGHT.pkl", "--out", o], "/no/such/MANO_RIGHT.pkl"),
        (vec!["mesh", "--model", bad_model.to_str().unwrap(), "--out", o], "os.system"),
        (vec!["mesh", "--out", stl.to_str().unwrap()], "unknown mesh format"),
    ];
    for (args, want) in cases {
        let (ok, _, err) = wildhand(&args);
        assert!(!ok, "{args:?} succeeded");
        assert!(err.starts_with("error: ") && err.trim_end().lines().count() == 1 && err.contains(want), "{args:?}: {err}");
    }
    assert!(std::fs::read_dir(&d).unwrap().all(|e| e.unwrap().file_name() == "junk.pkl"), "a failed command left a file");
}
