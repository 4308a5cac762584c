//! The `tandem kin` and `tandem solve` commands, run as a user runs them.

use std::io::Write;
use std::process::{Command, Output, Stdio};

use serde_json::Value;

fn tandem(args: &[&str], stdin: Option<&str>) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn tandem");
    if let Some(text) = stdin {
        child
            .stdin
            .take()
            .unwrap()
            .write_all(text.as_bytes())
            .unwrap();
    }
    drop(child.stdin.take());
    child.wait_with_output().expect("tandem runs")
}

fn reference(name: &str) -> Value {
    let path = format!("{}/tests/data/reference/{name}", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(&path).expect(&path)).unwrap()
}

fn max_abs_diff(a: &Value, b: &Value) -> f64 {
    match (a, b) {
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "shapes differ: {a} vs {b}");
            x.iter()
                .zip(y)
                .map(|(p, q)| max_abs_diff(p, q))
                .fold(0.0, f64::max)
        }
        _ => (a.as_f64().unwrap() - b.as_f64().unwrap()).abs(),
    }
}

#[test]
fn kin_json_matches_the_panda_reference() {
    let samples = reference("panda_fk.json");
    for sample in samples["samples"].as_array().unwrap() {
        let q: Vec<String> = sample["q"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.to_string())
            .collect();
        for frame in ["flange", "tool"] {
            let out = tandem(
                &[
                    "kin",
                    "panda",
                    &format!("--q={}", q.join(",")),
                    "--frame",
                    frame,
                    "--json",
                ],
                None,
            );
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
            let got: Value = serde_json::from_slice(&out.stdout).unwrap();
            for key in [
                "position",
                "rotation",
                "jacobian_linear",
                "jacobian_angular",
            ] {
                let e = max_abs_diff(&got[key], &sample[frame][key]);
                assert!(e < 1e-9, "{frame} {key}: {e:e}");
            }
        }
    }
}

#[test]
fn kin_json_matches_the_robust_reference() {
    let samples = reference("robust_arm_fk.json");
    for sample in samples["samples"].as_array().unwrap() {
        let q: Vec<String> = sample["q"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.to_string())
            .collect();
        let out = tandem(
            &["kin", "robust", &format!("--q={}", q.join(",")), "--json"],
            None,
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let got: Value = serde_json::from_slice(&out.stdout).unwrap();
        for key in [
            "position",
            "rotation",
            "jacobian_linear",
            "jacobian_angular",
        ] {
            // The samples print q with 11 decimals, so the model sees q within 5e-12.
            let e = max_abs_diff(&got[key], &sample[key]);
            assert!(e < 1e-9, "{key}: {e:e}");
        }
    }
}

#[test]
fn kin_rejects_a_wrong_number_of_joints() {
    let out = tandem(&["kin", "panda", "--q=0,0,0"], None);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("expected 7 joint positions, got 3"));
}

#[test]
fn solve_reproduces_every_reference_stack_from_stdin() {
    let stacks = reference("icat_stacks.json");
    for (k, case) in stacks["cases"].as_array().unwrap().iter().enumerate() {
        let out = tandem(&["solve", "-"], Some(&case.to_string()));
        assert!(
            out.status.success(),
            "case {k}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let got: Value = serde_json::from_slice(&out.stdout).unwrap();
        let e = max_abs_diff(&got["ydot"], &case["expected_ydot"]);
        assert!(e < 1e-9, "case {k}: {e:e}");
    }
}

#[test]
fn solve_explain_reports_every_level() {
    let stacks = reference("icat_stacks.json");
    let case = &stacks["cases"][2];
    let out = tandem(&["solve", "-", "--explain"], Some(&case.to_string()));
    assert!(out.status.success());
    let got: Value = serde_json::from_slice(&out.stdout).unwrap();
    let levels = got["levels"].as_array().unwrap();
    assert_eq!(levels.len(), case["levels"].as_array().unwrap().len());
    for level in levels {
        let before = level["free_dof_before"].as_f64().unwrap();
        let after = level["free_dof_after"].as_f64().unwrap();
        assert!(after <= before + 1e-12, "a level cannot free control space");
        assert!(level["residual_norm"].as_f64().unwrap().is_finite());
    }
}

#[test]
fn malformed_stack_is_exit_2_naming_the_level() {
    let ragged = r#"{"dof": 3, "levels": [{"activation": [1], "jacobian": [[1, 0, 0]], "reference": [0]},
        {"activation": [1, 1], "jacobian": [[1, 0, 0], [0, 1]], "reference": [0, 0]}]}"#;
    let out = tandem(&["solve", "-"], Some(ragged));
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("level 1: jacobian row 1 has 2 columns, expected dof = 3"),
        "{err}"
    );
    assert!(out.stdout.is_empty());
}

#[test]
fn abi_doc_is_the_output_of_tandem_abi() {
    let out = tandem(&["abi"], None);
    assert!(out.status.success());
    let doc =
        std::fs::read_to_string(format!("{}/docs/ABI.md", env!("CARGO_MANIFEST_DIR"))).unwrap();
    assert_eq!(
        String::from_utf8_lossy(&out.stdout),
        doc,
        "docs/ABI.md is stale: run `tandem abi > docs/ABI.md`"
    );
}
