//! A hostile user of the `dsguard` binary (audit 9): each test is the
//! regression test of one defect found by running the subcommands on the
//! user's own arm and files, and asserts what the tool must do instead.

use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_dsguard"))
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A fresh, empty directory for one test.
fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "dsguard_hostile_user9_{name}_{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The run's single stderr line, after checking that the tool failed with
/// status 1 or 2 (no signal, no panic's 101).
fn one_error_line(out: &Output) -> String {
    let err = text(&out.stderr);
    assert_eq!(out.status.signal(), None, "killed by a signal: {err}");
    let code = out.status.code();
    assert!(matches!(code, Some(1 | 2)), "exit {code:?}: {err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "one stderr line expected: {err}");
    lines[0].to_owned()
}

/// Defect: `dsguard workspace` reserved its grid with `Vec::with_capacity`
/// as it went: where memory is bounded (an address-space limit, a strict
/// overcommit policy) the largest grid allowed for the 6-joint arm (40^5
/// points, 5 gridded joints, 32 bytes each) aborted the process (SIGABRT,
/// "memory allocation of 819200000 bytes failed"). Every grid-sized
/// buffer is now reserved with `try_reserve_exact` before the first
/// evaluation, and the tool says so and exits 1 at once.
#[test]
fn a_grid_beyond_the_memory_is_an_error_not_an_abort() {
    let dir = tmp("oom");
    let robot = root().join("robots/spatial6.urdf");
    // 1.5 GB of address space: the binary runs, the 3.3 GB grid does not fit.
    let out = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 1500000 && exec \"$0\" \"$@\"")
        .arg(bin())
        .args(["workspace", "--quiet", "--grid", "40", "--robot"])
        .arg(&robot)
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    let line = one_error_line(&out);
    assert_eq!(out.status.code(), Some(1), "{line}");
    let want = format!(
        "a grid of {} points needs {:.1} MB that could not be reserved (out of memory): \
         choose a coarser --grid",
        40_u64.pow(5),
        40_f64.powi(5) * 32.0 / 1e6
    );
    assert!(line.contains(&want), "{line}");
    assert!(text(&out.stdout).is_empty(), "no report for a failed run");
}

/// The one error line of `dsguard robust --samples 2` on a robust
/// scenario `dir/robust.toml` holding `body`.
fn robust_error(dir: &Path, body: &str) -> String {
    let rs = dir.join("robust.toml");
    std::fs::write(&rs, body).unwrap();
    let out = Command::new(bin())
        .args(["robust", "--quiet", "--samples", "2", "--scenario"])
        .arg(&rs)
        .arg("--out")
        .arg(dir.join("robust"))
        .output()
        .unwrap();
    one_error_line(&out)
}

/// A spatial arm of `n` revolute joints (axes z, y, x, ...; tilted
/// origins) on a 300 kg base, ending in a massless `tool` frame.
fn spatial_arm(n: usize) -> String {
    let inertial = |m: f64| {
        format!(
            r#"<inertial><origin xyz="0.25 0 0" rpy="0 0 0"/><mass value="{m}"/>
            <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>"#
        )
    };
    let axes = ["0 0 1", "0 1 0", "1 0 0"];
    let mut s = format!(r#"<?xml version="1.0"?><robot name="arm{n}"><link name="base">"#);
    s += r#"<inertial><mass value="300"/><inertia ixx="50" ixy="0" ixz="0" iyy="60" iyz="0" izz="70"/></inertial></link>"#;
    let mut parent = "base".to_owned();
    for k in 1..=n {
        s += &format!(r#"<link name="l{k}">{}</link>"#, inertial(5.0));
        s += &format!(
            r#"<joint name="j{k}" type="revolute"><parent link="{parent}"/><child link="l{k}"/>
            <origin xyz="0.3 0.1 0.2" rpy="0.1 0.2 0.3"/><axis xyz="{}"/>
            <limit lower="-3" upper="3" effort="0" velocity="0"/></joint>"#,
            axes[(k - 1) % 3]
        );
        parent = format!("l{k}");
    }
    s += &format!(
        r#"<link name="tool"/><joint name="tj" type="fixed"><parent link="{parent}"/>
        <child link="tool"/><origin xyz="0.5 0 0" rpy="0 0 0"/></joint></robot>"#
    );
    s
}

/// Defect: a 1- or 2-joint spatial arm cannot be planned (a spatial path
/// needs all of vx vy vz or none and all of wx wy wz or none: three rows at
/// least), but `dsguard plan` and `dsguard robust` said only that the full
/// task had too many rows and suggested `--task vx`, which then failed with
/// the path rule and no joint count. Every task now gets one error naming
/// the count and the rule.
#[test]
fn a_one_or_two_joint_spatial_arm_is_refused_by_plan_with_the_rule() {
    let dir = tmp("few_joints");
    for n in [1_usize, 2] {
        let robot = dir.join(format!("arm{n}.urdf"));
        std::fs::write(&robot, spatial_arm(n)).unwrap();
        let sc = dir.join(format!("arm{n}.toml"));
        std::fs::write(
            &sc,
            format!(
                "robot = {robot:?}\nt_f = 10.0\nh = [0.0, 0.0, 0.0]\ns0 = 1e-6\n\
                 [path]\nkind = \"line\"\ndelta = [0.01, 0.0, 0.0]\n"
            ),
        )
        .unwrap();
        let want = format!(
            "a {n}-joint spatial arm cannot be planned: a spatial path is followed with all of \
             vx vy vz or none and all of wx wy wz or none, so a plan needs at least 3 joints"
        );
        for task in [None, Some("vx"), Some("position"), Some("wx,wy")] {
            let mut cmd = Command::new(bin());
            cmd.args(["plan", "--quiet", "--scenario"])
                .arg(&sc)
                .arg("--out")
                .arg(dir.join("out"));
            if let Some(t) = task {
                cmd.args(["--task", t]);
            }
            let out = cmd.output().unwrap();
            let line = one_error_line(&out);
            assert!(line.contains(&want), "{n} joints, task {task:?}: {line}");
            assert!(line.contains(&format!("arm{n}.urdf")), "{line}");
        }
        // The same scenario under `dsguard robust`.
        let line = robust_error(
            &dir,
            &format!("plan = \"arm{n}.toml\"\ngrid = 4\n[dispersion]\nmass_rel = 0.01\n"),
        );
        assert!(line.contains(&want), "robust, {n} joints: {line}");
    }
    // Three spatial joints with the position task are planned.
    let robot = dir.join("arm3.urdf");
    std::fs::write(&robot, spatial_arm(3)).unwrap();
    let sc = dir.join("arm3.toml");
    std::fs::write(
        &sc,
        format!(
            "robot = {robot:?}\ntask = \"position\"\nt_f = 10.0\nh = [0.0, 0.0, 0.0]\n\
             s0 = 1e-9\nsteps = 10\n[path]\nkind = \"line\"\ndelta = [0.01, 0.0, 0.0]\n\
             [spatial]\ngrid = 4\nrefine_rounds = 0\nseed = [0.3, 0.8, -0.5]\n"
        ),
    )
    .unwrap();
    let out = Command::new(bin())
        .args(["plan", "--quiet", "--scenario"])
        .arg(&sc)
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
}

/// Runs `dsguard robust --shard i/2 --samples 4` of the shipped planar
/// campaign into `dir/shI` and returns the shard report's path.
fn planar_shard(dir: &Path, i: u32) -> PathBuf {
    let sc = root().join("scenarios/robust/planar3_robust.toml");
    let out_dir = dir.join(format!("sh{i}"));
    let out = Command::new(bin())
        .args([
            "robust",
            "--quiet",
            "--samples",
            "4",
            "--shard",
            &format!("{i}/2"),
        ])
        .arg("--scenario")
        .arg(&sc)
        .arg("--out")
        .arg(&out_dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    out_dir.join(format!("planar3_robust.shard-{i}-of-2.json"))
}

fn merge(dir: &Path, shards: &[&Path]) -> Output {
    Command::new(bin())
        .arg("merge")
        .arg("--out")
        .arg(dir.join("merged.json"))
        .args(shards)
        .output()
        .unwrap()
}

/// Defect: `dsguard merge` took a shard's `index` and `covered` as written.
/// Shard 0's report copied with its index set to 7 (of 2) merged with
/// shard 0 into a "complete" campaign (2 of 2 shards, 4 of 4 samples)
/// that counted shard 0's samples twice and shard 1's never; a shard
/// claiming more or fewer samples than its share was refused only by the
/// sum. Now the index must be below the count and each shard must cover
/// exactly its share `k mod n = i` of the samples.
#[test]
fn merge_refuses_a_shard_index_or_sample_count_that_cannot_be() {
    let dir = tmp("merge");
    let s0 = planar_shard(&dir, 0);
    let s1 = planar_shard(&dir, 1);
    let good = merge(&dir, &[&s0, &s1]);
    assert_eq!(good.status.code(), Some(0), "{}", text(&good.stderr));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&s0).unwrap()).unwrap();
    let forge = |name: &str, f: &dyn Fn(&mut serde_json::Value)| {
        let mut r = report.clone();
        f(&mut r);
        let p = dir.join(name);
        std::fs::write(&p, serde_json::to_string(&r).unwrap()).unwrap();
        p
    };
    let index7 = forge("index7.json", &|r| r["shard"]["index"] = 7.into());
    let line = one_error_line(&merge(&dir, &[&s0, &index7]));
    assert!(
        line.contains("merge: shard 7/2: the index must be below the count"),
        "{line}"
    );
    // Shard 0 of 2 over 4 samples holds k = 0, 2.
    let covered3 = forge("covered3.json", &|r| r["covered"] = 3.into());
    let line = one_error_line(&merge(&dir, &[&covered3, &s1]));
    assert!(
        line.contains(
            "merge: shard 0/2 says it ran 3 samples; of 4 samples it holds 2 (k mod 2 = 0)"
        ),
        "{line}"
    );
}

/// Defects in scenario messages: `h = [0.5, 0.3]` gave serde's "data did
/// not match any variant of untagged enum MomentumSpec", and a turn angle
/// of 1e300 deg was printed with 301 digits. Both now say what is wanted
/// in a line a person can read.
#[test]
fn scenario_messages_for_h_and_a_huge_turn_are_readable() {
    let dir = tmp("messages");
    let base = std::fs::read_to_string(hostile_scenario(&dir, "", "")).unwrap();
    let h2 = dir.join("h2.toml");
    std::fs::write(&h2, base.replace("h = [0.5, 0.3, 0.1]", "h = [0.5, 0.3]")).unwrap();
    let line = one_error_line(&plan_quiet(&h2, &dir));
    assert!(
        line.contains(
            "h: a number h_z (planar) or a list [hx, hy, hz] of three numbers (spatial), N m s"
        ) && line.contains("line 3"),
        "{line}"
    );
    assert!(!line.contains("untagged"), "{line}");
    let turn = hostile_scenario(&dir, "turn = [0.0, 0.0, 1.0, 1e300]\n", "");
    let line = one_error_line(&plan_quiet(&turn, &dir));
    assert!(
        line.contains("path.turn: the angle must be within [-360, 360] deg (got 1e300)"),
        "{line}"
    );
    assert!(line.len() < 200, "{line}");
    // The same for a dispersion of `dsguard robust`.
    let plan = root().join("scenarios/planar3_parabola.toml");
    let line = robust_error(
        &dir,
        &format!("plan = {plan:?}\nscan = 8\n[dispersion]\nmass_rel = 1e300\n"),
    );
    assert!(
        line.contains("dispersion.mass_rel must be in 0..=0.3 (got 1e300)"),
        "{line}"
    );
}

/// The shipped 6-joint line on a 12-attitude grid; `path_extra` goes into
/// `[path]`, `top_extra` before it.
fn hostile_scenario(dir: &Path, path_extra: &str, top_extra: &str) -> PathBuf {
    let robot = root().join("robots/spatial6.urdf");
    let file = dir.join("line.toml");
    std::fs::write(
        &file,
        format!(
            "robot = {robot:?}\nt_f = 20.0\nh = [0.5, 0.3, 0.1]\ns0 = -1.0e6\nsteps = 20\n\
             {top_extra}[path]\nkind = \"line\"\ndelta = [0.1, -0.1, 0.05]\n{path_extra}\
             [spatial]\nseed = [0.3, -1.0, 2.2, 0.4, 0.9, -0.5]\ngrid = 12\nrefine_rounds = 0\n"
        ),
    )
    .unwrap();
    file
}

fn plan_quiet(sc: &Path, dir: &Path) -> Output {
    Command::new(bin())
        .args(["plan", "--quiet", "--scenario"])
        .arg(sc)
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap()
}

/// Defect: a configurations file with a UTF-8 byte-order mark was refused
/// by `dsguard eval` ("expected value at line 1 column 1"); the same mark
/// on a URDF or TOML file is accepted. The reader now drops it, and the
/// records equal those of the file without it.
#[test]
fn eval_reads_a_configs_file_with_a_byte_order_mark() {
    let dir = tmp("bom");
    let body = r#"{"configs": [{"q": [0.1, 0.2, 0.3, 0.4, 0.5, 0.6], "quat_wxyz": [1, 0, 0, 0]}]}"#;
    let plain = dir.join("plain.json");
    std::fs::write(&plain, body).unwrap();
    let bom = dir.join("bom.json");
    std::fs::write(&bom, format!("\u{feff}{body}")).unwrap();
    let robot = root().join("robots/spatial6.urdf");
    let eval = |configs: &Path| {
        Command::new(bin())
            .args(["eval", "--robot"])
            .arg(&robot)
            .arg("--configs")
            .arg(configs)
            .output()
            .unwrap()
    };
    let (a, b) = (eval(&plain), eval(&bom));
    assert_eq!(b.status.code(), Some(0), "{}", text(&b.stderr));
    assert_eq!(a.stdout, b.stdout);
    assert!(text(&b.stdout).contains("\"S\":"));
}

/// Defect: the path's lengths had no bound. `path.delta = [1e300, 0, 0]`
/// on the 6-joint arm ran, found 10 of 12 attitudes "reachable" and
/// reported each run "singular" at t = 0 (exit 0, a report and plots): the
/// reason was wrong, the path simply leaves every workspace. Lengths
/// beyond ±1e4 m are now refused by name; 10 m (beyond the reach) still
/// runs and is infeasible.
#[test]
fn a_path_of_absurd_length_is_refused_by_name() {
    let dir = tmp("path_length");
    let sc = hostile_scenario(&dir, "", "");
    let base = std::fs::read_to_string(&sc).unwrap();
    let huge = dir.join("huge.toml");
    std::fs::write(
        &huge,
        base.replace("delta = [0.1, -0.1, 0.05]", "delta = [1e300, 0.0, 0.0]"),
    )
    .unwrap();
    let line = one_error_line(&plan_quiet(&huge, &dir));
    assert!(
        line.contains("path.delta: each length must be within ±1e4 m (got 1e300)"),
        "{line}"
    );
    let far = dir.join("far.toml");
    std::fs::write(
        &far,
        base.replace("delta = [0.1, -0.1, 0.05]", "delta = [10.0, 0.0, 0.0]"),
    )
    .unwrap();
    let out = plan_quiet(&far, &dir);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(
        text(&out.stdout).contains("feasible grid attitudes: 0 of 12"),
        "{}",
        text(&out.stdout)
    );
}
