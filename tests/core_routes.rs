//! The spatial evaluation against a reference route written out here from
//! the definitions, over thousands of random configurations of random robots.
//!
//! The reference (`Reference::new`) shares nothing with the crate beyond the
//! model's accessors: it chains the link frames with nalgebra's
//! `Rotation3::from_axis_angle`, sums `D` and `Dq` body by body as double
//! sums (no suffix sums, positions from the base frame origin as well as
//! from the system CM), forms `J* = J12 - J11 D^-1 Dq` with a heap LU solve
//! and takes `det J*` from a heap LU, the redundant volume from the SVD.
//!
//! Two families of robots: [`random_robot`] (skew joint frames, random
//! unit axes, full inertias: the general paths) and [`common_robot`]
//! (identity joint frames, axes `±e_i`, principal-axis inertias: the fast
//! paths of the kinematics and of the rotated inertia).
//!
//! Bounds (relative, asserted for every sample):
//!
//! * `D`, `Dq`, `J*` and `J*_t`: max-entry deviation `<= 1e-13` times the
//!   matrix's largest entry (the routes differ in summation order, in the
//!   frame positions are taken from and in the form of `Dq`; measured
//!   worst: 4.5e-15).
//! * `det J*_t` (square task) or the redundant volume: deviation `<= 1e-13 ·
//!   sigma_1 · (sigma_1 ... sigma_{m-1})`, the rounding scale of a
//!   determinant (`eps kappa |det|`, which stays meaningful at a rank loss),
//!   with the singular values from the reference's SVD (measured worst:
//!   6e-15 times that scale).
//! * `S = det D · det J*_t`: `det D` times that bound plus `1e-13 |S|` for
//!   the rounding of `det D`.
//!
//! Each test prints its worst deviations as fractions of their bounds.

mod core_common;

use core_common::*;
use dsguard::frames::{Mat3, Vec3};
use dsguard::{Evaluation, RobotModel, Row, Task};
use nalgebra::{DMatrix, Rotation3, Unit};

/// Configurations per robot.
const CONFIGS: usize = 25;
/// Robots per family and arm.
const ROBOTS: u64 = 80;

/// `J*`, `D`, `Dq` of one configuration by the reference route.
struct Reference {
    d: Mat3,
    dq: DMatrix<f64>,
    jstar: DMatrix<f64>,
}

impl Reference {
    fn new<const N: usize>(m: &RobotModel<N>, q: &[f64; N]) -> Reference {
        // Link frames, base coordinates.
        let mut r = Mat3::identity();
        let mut o = Vec3::zeros();
        let mut rots = Vec::new();
        let mut origins = Vec::new();
        let mut axes = Vec::new();
        let mut rhos = Vec::new();
        for (j, (joint, link)) in m.joints().iter().zip(m.links()).enumerate() {
            let o_j = o + r * joint.origin();
            let r_joint = r * joint.rot();
            let turn = Rotation3::from_axis_angle(&Unit::new_normalize(*joint.axis()), q[j]);
            let r_j = r_joint * turn.matrix();
            axes.push(r_joint * joint.axis());
            origins.push(o_j);
            rots.push(r_j);
            rhos.push(o_j + r_j * link.com());
            r = r_j;
            o = o_j;
        }
        let rho_e = o + r * m.ee().point();
        let base = m.base();
        let mut m_total = base.mass();
        let mut c = base.com() * base.mass();
        for (link, rho) in m.links().iter().zip(&rhos) {
            m_total += link.mass();
            c += rho * link.mass();
        }
        c /= m_total;
        let p_e = rho_e - c;

        // D = Σ over all bodies of R I Rᵀ + m (|p|² I - p pᵀ).
        let parallel =
            |p: &Vec3, mass: f64| (Mat3::identity() * p.dot(p) - p * p.transpose()) * mass;
        let mut d = base.inertia() + parallel(&(base.com() - c), base.mass());
        for ((link, rho), r_k) in m.links().iter().zip(&rhos).zip(&rots) {
            d += r_k * link.inertia() * r_k.transpose() + parallel(&(rho - c), link.mass());
        }
        // Column j: the angular momentum about the system CM of a unit rate of
        // joint j with the base not turning, body by body. Body k >= j moves
        // with k_j × (rho_k - o_j) from the base frame and turns at k_j; the
        // CM moves with dc_j, so every body moves with its own velocity
        // minus dc_j from the CM.
        let mut dq = DMatrix::zeros(3, N);
        let mut jstar_12 = DMatrix::zeros(6, N);
        for (j, (k_j, o_j)) in axes.iter().zip(&origins).enumerate() {
            let mut dc = Vec3::zeros();
            for (rho, link) in rhos.iter().zip(m.links()).skip(j) {
                dc += k_j.cross(&(rho - o_j)) * link.mass();
            }
            dc /= m_total;
            let mut h = Vec3::zeros();
            let bodies = m.links().iter().zip(&rhos).zip(&rots);
            for (k, ((link, rho), r_k)) in bodies.enumerate() {
                if k >= j {
                    let i_k = r_k * link.inertia() * r_k.transpose();
                    let v_k = k_j.cross(&(rho - o_j)) - dc;
                    h += i_k * k_j + (rho - c).cross(&v_k) * link.mass();
                } else {
                    // Inboard links only translate with the base, at -dc
                    // from the system CM.
                    h += (rho - c).cross(&(-dc)) * link.mass();
                }
            }
            // So does the base.
            h += (base.com() - c).cross(&(-dc)) * base.mass();
            dq.set_column(j, &h);
            let dpe = k_j.cross(&(rho_e - o_j)) - dc;
            for i in 0..3 {
                jstar_12[(i, j)] = dpe[i];
                jstar_12[(i + 3, j)] = k_j[i];
            }
        }
        let mut j11 = DMatrix::zeros(6, 3);
        let skew = Mat3::new(0.0, -p_e.z, p_e.y, p_e.z, 0.0, -p_e.x, -p_e.y, p_e.x, 0.0);
        for a in 0..3 {
            for b in 0..3 {
                j11[(a, b)] = -skew[(a, b)];
            }
            j11[(a + 3, a)] = 1.0;
        }
        let d_heap = DMatrix::from_fn(3, 3, |a, b| d[(a, b)]);
        let x = d_heap.lu().solve(&dq).expect("D is regular");
        let jstar = jstar_12 - j11 * x;
        Reference { d, dq, jstar }
    }

    /// The task's rows of `J*` (`m x N`).
    fn task_rows(&self, task: &Task) -> DMatrix<f64> {
        let rows = task.rows();
        DMatrix::from_fn(rows.len(), self.jstar.ncols(), |i, j| {
            self.jstar[(rows[i].index(), j)]
        })
    }
}

/// Largest |entry| of the difference over the largest |entry| of `b`.
fn rel_dev(a: impl Iterator<Item = f64>, b: impl Iterator<Item = f64>) -> f64 {
    let (mut dev, mut scale) = (0.0_f64, 0.0_f64);
    for (x, y) in a.zip(b) {
        dev = dev.max((x - y).abs());
        scale = scale.max(y.abs());
    }
    dev / scale
}

/// A robot taking the kinematics' and the inertia's fast paths: identity
/// joint frames, joint axes `±e_i`, principal-axis link inertias.
fn common_robot<const N: usize>(d: &mut Draw) -> RobotModel<N> {
    let base_mass = d.range(80.0, 800.0);
    let base = (
        base_mass,
        d.vec3(0.2),
        d.inertia(0.02 * base_mass, 0.2 * base_mass),
    );
    let pick = |d: &mut Draw| {
        let sign = if d.u() < 0.0 { -1.0 } else { 1.0 };
        let e = match d.range(0.0, 2.999) as usize {
            0 => Vec3::x(),
            1 => Vec3::y(),
            _ => Vec3::z(),
        };
        e * sign
    };
    let joints: [(Vec3, Mat3, Vec3); N] = core::array::from_fn(|_| {
        let origin = Vec3::new(0.6, 0.1, 0.2) + d.vec3(0.5);
        (origin, Mat3::identity(), pick(d))
    });
    let links: [(f64, Vec3, Mat3); N] = core::array::from_fn(|_| {
        let m = d.range(1.0, 40.0);
        let com = Vec3::new(0.3, 0.1, -0.05) + d.vec3(0.3);
        let (x, y, z) = (
            d.range(0.002 * m, 0.08 * m),
            d.range(0.002 * m, 0.08 * m),
            d.range(0.002 * m, 0.08 * m),
        );
        (m, com, Mat3::from_diagonal(&Vec3::new(y + z, x + z, x + y)))
    });
    let ee = (d.vec3(0.5), d.rotation());
    RobotModel::try_from_parts(base, joints, links, ee).unwrap()
}

/// Worst deviations over a run, each relative to its bound (<= 1 passes).
#[derive(Default, Debug)]
struct Worst {
    d: f64,
    dq: f64,
    jstar: f64,
    det: f64,
    s: f64,
    samples: usize,
}

/// Checks every sample of `ROBOTS` robots of both families for `task`
/// (`None`: the evaluation's default) and returns the worst ratios.
fn run<const N: usize>(task: Option<Task>, seed: u64) -> Worst {
    let mut worst = Worst::default();
    for r in 0..2 * ROBOTS {
        let numbers = fixed_numbers(seed + r, 4096);
        let mut draw = Draw::new(&numbers);
        let model = if r % 2 == 0 {
            random_robot::<N>(&mut draw)
        } else {
            common_robot::<N>(&mut draw)
        };
        let mut e = match task {
            Some(t) => Evaluation::<N>::with_task(t).unwrap(),
            None => Evaluation::<N>::new(),
        };
        let task = e.task().unwrap();
        for _ in 0..CONFIGS {
            let q = draw.angles::<N>();
            e.update(&model, &q).unwrap();
            let reference = Reference::new(&model, &q);

            let dev_d = rel_dev(e.d().iter().copied(), reference.d.iter().copied());
            let dev_dq = rel_dev(e.dq().iter().copied(), reference.dq.iter().copied());
            let dev_j = rel_dev(
                e.jstar_base().iter().copied(),
                reference.jstar.iter().copied(),
            );
            assert!(dev_d <= 1e-13, "D deviates {dev_d:e} (robot {r}, q {q:?})");
            assert!(
                dev_dq <= 1e-13,
                "Dq deviates {dev_dq:e} (robot {r}, q {q:?})"
            );
            assert!(dev_j <= 1e-13, "J* deviates {dev_j:e} (robot {r}, q {q:?})");

            // The task's rows, the reference determinant or volume and its
            // rounding scale sigma_1 · (sigma_1 ... sigma_{m-1}).
            let jt = reference.task_rows(&task);
            let mut sv: Vec<f64> = jt
                .clone()
                .svd(false, false)
                .singular_values
                .iter()
                .copied()
                .collect();
            sv.sort_by(|a, b| b.total_cmp(a));
            let m = task.dim();
            let scale = sv[0] * sv[..m - 1].iter().product::<f64>();
            let det_ref = if m == N {
                jt.clone().lu().determinant()
            } else {
                sv.iter().product::<f64>()
            };
            let det_d_ref = reference.d.determinant();
            let meas = e.measures();
            let bound_det = 1e-13 * scale;
            let dev_det = (meas.det_jstar - det_ref).abs();
            assert!(
                dev_det <= bound_det,
                "det J*_t {} vs {det_ref} (bound {bound_det:e}, robot {r}, q {q:?})",
                meas.det_jstar
            );
            let s_ref = det_d_ref * det_ref;
            let bound_s = det_d_ref * bound_det + 1e-13 * s_ref.abs();
            let dev_s = (meas.s - s_ref).abs();
            assert!(
                dev_s <= bound_s,
                "S {} vs {s_ref} (bound {bound_s:e}, robot {r}, q {q:?})",
                meas.s
            );
            // The stored J*_t is the task's rows of J*.
            let dev_t = rel_dev(
                (0..m)
                    .flat_map(|i| (0..N).map(move |j| (i, j)))
                    .map(|(i, j)| e.jstar_task()[(i, j)]),
                (0..m)
                    .flat_map(|i| (0..N).map(move |j| (i, j)))
                    .map(|(i, j)| jt[(i, j)]),
            );
            assert!(dev_t <= 1e-13, "J*_t deviates {dev_t:e} (robot {r})");

            worst.d = worst.d.max(dev_d / 1e-13);
            worst.dq = worst.dq.max(dev_dq / 1e-13);
            worst.jstar = worst.jstar.max(dev_j / 1e-13);
            worst.det = worst.det.max(dev_det / bound_det);
            worst.s = worst.s.max(dev_s / bound_s);
            worst.samples += 1;
        }
    }
    worst
}

#[test]
fn six_joints_full_task_matches_the_reference() {
    let w = run::<6>(None, 1_000);
    println!("N = 6, full task: {w:?}");
    assert_eq!(w.samples, 2 * ROBOTS as usize * CONFIGS);
}

#[test]
fn six_joints_permuted_full_task_matches_the_reference() {
    let rows = [Row::Wz, Row::Vx, Row::Wy, Row::Vy, Row::Wx, Row::Vz];
    let w = run::<6>(Some(Task::try_new(&rows).unwrap()), 2_000);
    println!("N = 6, permuted full task: {w:?}");
    assert_eq!(w.samples, 2 * ROBOTS as usize * CONFIGS);
}

#[test]
fn six_joints_position_task_matches_the_reference() {
    let w = run::<6>(Some(Task::POSITION), 3_000);
    println!("N = 6, position task: {w:?}");
    assert_eq!(w.samples, 2 * ROBOTS as usize * CONFIGS);
}

#[test]
fn seven_joints_redundant_full_task_matches_the_reference() {
    let w = run::<7>(None, 4_000);
    println!("N = 7, full task (redundant): {w:?}");
    assert_eq!(w.samples, 2 * ROBOTS as usize * CONFIGS);
}

#[test]
fn seven_joints_position_task_matches_the_reference() {
    let w = run::<7>(Some(Task::POSITION), 5_000);
    println!("N = 7, position task: {w:?}");
    assert_eq!(w.samples, 2 * ROBOTS as usize * CONFIGS);
}

/// The reference itself against the finite-difference momentum route of
/// `core_common` on a few samples: `D`, `Dq` and `J*` from the poses alone.
#[test]
fn the_reference_matches_finite_differences() {
    for r in 0..6u64 {
        let numbers = fixed_numbers(9_000 + r, 4096);
        let mut draw = Draw::new(&numbers);
        let model = if r % 2 == 0 {
            random_robot::<6>(&mut draw)
        } else {
            common_robot::<6>(&mut draw)
        };
        let att = draw.attitude();
        let q = draw.angles::<6>();
        let reference = Reference::new(&model, &q);
        let (jstar_fd, det_d_fd) = jstar_fd(&model, &att, &q);
        let dev = rel_dev(jstar_fd.iter().copied(), reference.jstar.iter().copied());
        assert!(dev <= 1e-7, "reference J* vs finite differences {dev:e}");
        let rel = (det_d_fd - reference.d.determinant()).abs() / reference.d.determinant();
        assert!(rel <= 1e-7, "reference det D vs finite differences {rel:e}");
    }
}
