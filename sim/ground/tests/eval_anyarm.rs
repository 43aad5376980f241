//! `dsguard eval` on the 7-joint Kinova Gen3 with the full and the position
//! task (redundant), and with a joint locked (square): `S` checked against
//! `det(D) · Π σ_i(J*_t)` from the reported `D` and `J*` by an SVD of their
//! own, and the `--task` errors on the command line.

use std::path::PathBuf;
use std::process::Command;

use dsguard::Task;
use dsguard_files::urdf::{load_file, parse_task, LoadOptions, Lock};
use dsguard_ground::eval::{evaluate, Matrix, Record, RobotConfig};
use nalgebra::DMatrix;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn gen3() -> PathBuf {
    root().join("robots/gen3_7dof_spacecraft.urdf")
}

fn configs(n: usize) -> Vec<RobotConfig> {
    let qs: [[f64; 7]; 3] = [
        [0.0, 0.5, 0.0, 1.5, 0.0, 0.8, 0.0],
        [0.2, 0.6, -0.3, 1.4, 0.5, 0.9, 0.1],
        [-1.1, 1.2, 0.7, -0.9, 2.0, -0.4, 1.3],
    ];
    qs.iter()
        .map(|q| RobotConfig {
            q: q[..n].to_vec(),
            quat_wxyz: [0.9, 0.1, -0.3, 0.3],
        })
        .collect()
}

/// `det(D) · Π σ_i` of the task's rows of the reported `J*` (inertial; the
/// singular values do not depend on the frame of the full pose or the
/// position rows).
fn s_from_record(r: &Record, rows: &[usize]) -> f64 {
    let Matrix::Rows(d) = &r.d else {
        panic!("spatial D")
    };
    let d = DMatrix::from_fn(3, 3, |i, j| d[i][j]);
    let n = r.jstar[0].len();
    let j = DMatrix::from_fn(rows.len(), n, |i, k| r.jstar[rows[i]][k]);
    let sv = j.svd(false, false).singular_values;
    d.determinant() * sv.iter().product::<f64>()
}

fn near(a: f64, b: f64, rel: f64, what: &str) {
    assert!((a - b).abs() <= rel * b.abs(), "{what}: {a} vs {b}");
}

#[test]
fn redundant_and_square_measures_match_an_svd_of_the_reported_matrices() {
    for (task, rows) in [
        (None, vec![0, 1, 2, 3, 4, 5]),
        (Some(Task::POSITION), vec![0, 1, 2]),
    ] {
        let robot = load_file(
            &gen3(),
            &LoadOptions {
                task,
                ..LoadOptions::default()
            },
        )
        .unwrap();
        assert!(robot.task().is_redundant(7));
        let out = evaluate(&robot, &configs(7)).unwrap();
        for (k, r) in out.iter().enumerate() {
            assert!(r.s > 0.0, "redundant S >= 0: {}", r.s);
            assert_eq!(r.jstar.len(), 6);
            assert_eq!(r.jstar[0].len(), 7);
            near(r.s, s_from_record(r, &rows), 1e-9, &format!("S {k}"));
            let Matrix::Rows(d) = &r.d else { panic!() };
            let det_d = DMatrix::from_fn(3, 3, |i, j| d[i][j]).determinant();
            near(r.det_jstar, r.s / det_d, 1e-9, "det_jstar");
            // sigma_min: the smallest singular value of J*_t.
            let j = DMatrix::from_fn(rows.len(), 7, |i, c| r.jstar[rows[i]][c]);
            let sv = j.svd(false, false).singular_values;
            near(r.sigma_min, sv.min(), 1e-8, "sigma_min");
        }
    }
    // Joint 7 locked: a square 6-joint arm, signed S = det(D) det(J*).
    let robot = load_file(
        &gen3(),
        &LoadOptions {
            locks: vec![Lock::parse("joint_7=0.3").unwrap()],
            ..LoadOptions::default()
        },
    )
    .unwrap();
    assert_eq!(robot.joint_count(), 6);
    assert!(!robot.task().is_redundant(6));
    let out = evaluate(&robot, &configs(6)).unwrap();
    for r in &out {
        let Matrix::Rows(d) = &r.d else { panic!() };
        let det_d = DMatrix::from_fn(3, 3, |i, j| d[i][j]).determinant();
        let j = DMatrix::from_fn(6, 6, |i, c| r.jstar[i][c]);
        near(r.s, det_d * j.determinant(), 1e-9, "square S");
        near(
            r.s.abs(),
            s_from_record(r, &[0, 1, 2, 3, 4, 5]).abs(),
            1e-9,
            "|S|",
        );
    }
    // The wrong number of angles names the configuration and the count.
    let e = evaluate(&robot, &configs(7)).unwrap_err().to_string();
    assert!(
        e.contains("configuration 1") && e.contains("6 joints"),
        "{e}"
    );
}

#[test]
fn task_errors_on_the_command_line_are_one_line() {
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_dsguard"));
    let cfg = std::env::temp_dir().join(format!("dsguard_eval_anyarm_{}.json", std::process::id()));
    std::fs::write(
        &cfg,
        r#"{"configs": [{"q": [0.1, 0.2, 0.3], "quat_wxyz": [1, 0, 0, 0]}]}"#,
    )
    .unwrap();
    // A bad row name: an argument error (exit 2).
    let o = Command::new(&bin)
        .args(["eval", "--task", "vx,vq", "--robot"])
        .arg(gen3())
        .arg("--configs")
        .arg(&cfg)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("'vq' is not full, pose, position"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    // The default (full) task on the 6-joint file with 3 joints locked:
    // more rows than joints, a load error naming the task and the count.
    let o = Command::new(&bin)
        .args([
            "eval",
            "--lock",
            "j4_roll=0",
            "--lock",
            "j5_pitch=0",
            "--lock",
            "j6_roll=0",
            "--robot",
        ])
        .arg(root().join("robots/spatial6.urdf"))
        .arg("--configs")
        .arg(&cfg)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("task [vx vy vz wx wy wz] has 6 rows but the arm has only 3 joints"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
    // With --task position the same arm evaluates (square, 3 x 3).
    let o = Command::new(&bin)
        .args([
            "eval",
            "--task",
            "position",
            "--lock",
            "j4_roll=0",
            "--lock",
            "j5_pitch=0",
            "--lock",
            "j6_roll=0",
            "--robot",
        ])
        .arg(root().join("robots/spatial6.urdf"))
        .arg("--configs")
        .arg(&cfg)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out: Vec<Record> = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(out.len(), 1);
    let r = &out[0];
    let Matrix::Rows(d) = &r.d else { panic!() };
    let det_d = DMatrix::from_fn(3, 3, |i, j| d[i][j]).determinant();
    let j = DMatrix::from_fn(3, 3, |i, c| r.jstar[i][c]);
    near(r.s, det_d * j.determinant(), 1e-9, "position-task S");
    assert_eq!(parse_task("position"), Ok(Task::POSITION));
    let _ = std::fs::remove_file(&cfg);
}
