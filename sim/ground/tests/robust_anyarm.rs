//! Spatial robust campaigns for arms other than the 6-joint one: the
//! 7-joint Gen3 (full pose, redundant measure) and a 3-joint arm of it
//! following the position only. Zero dispersion gives the plan's map
//! (`parallel::map_attitudes`, its own planners) attitude by attitude, and
//! the robust set equals the nominal set; the biased flow with zero bias in
//! open loop is the core's run of the task to round-off; a biased campaign
//! on the 3-joint arm runs without failures and records its deviation.

mod same_run;

use std::path::{Path, PathBuf};

use dsguard::follow::{follow, join_state, RunSpec, Sample, SpatialFlow};
use dsguard::motion::NullSpace;
use dsguard::planner::spatial::{super_fibonacci, Refine, SpatialPlanner};
use dsguard_ground::parallel;
use dsguard_ground::robust::biased::{BiasedSpatialFlow, Feedback};
use dsguard_ground::robust::spatial::ArmCampaign;
use dsguard_ground::robust::{self, Verdict};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scenario(name: &str) -> PathBuf {
    root().join("scenarios/robust").join(name)
}

fn quiet(_: u64, _: u64) {}

/// Nominal verdicts against the plan's map, zero dispersion against the
/// nominal set; returns the nominal feasible count.
fn zero_dispersion_is_the_map<const N: usize, const D: usize>(c: &ArmCampaign<N, D>) -> usize {
    let n = c.attitudes.len() as u32;
    let mut feasible = Vec::new();
    parallel::map_attitudes::<N, D>(
        c.problem(),
        c.task(),
        NullSpace::OFF,
        n,
        &Refine {
            rounds: 0,
            step: 0.0,
        },
        |_, cand| feasible.push(cand.feasible()),
    )
    .unwrap();
    let nominal: Vec<bool> = c
        .verdicts(None)
        .iter()
        .map(|v| *v == Verdict::Clear)
        .collect();
    assert_eq!(nominal, feasible, "nominal verdicts vs the plan's map");
    let zero = c.with_dispersion(c.dispersion.scaled(0.0));
    let r = robust::spatial::run(&zero, 3, 7, None, &quiet).unwrap();
    assert_eq!(r.robust_set_index, r.nominal_set_index);
    assert_eq!(r.nominal_clear, nominal);
    for (p, ok) in r.probability.as_ref().unwrap().iter().zip(&nominal) {
        assert_eq!(*p, if *ok { 1.0 } else { 0.0 });
    }
    assert!(r.failed.iter().all(|&f| f == 0));
    nominal.iter().filter(|&&ok| ok).count()
}

/// Zero bias in open loop: the biased flow's run from a grid attitude is
/// the core's `SpatialFlow::with_task` run to round-off (`same_run`).
fn zero_bias_is_the_core_run<const N: usize, const D: usize>(c: &ArmCampaign<N, D>, i: usize) {
    let p = c.problem();
    let mut planner = SpatialPlanner::<N, D>::try_with_task(p, c.task(), NullSpace::OFF).unwrap();
    let att = c.attitudes[i];
    let q0 = planner.initial_q(&att).expect("a reachable grid attitude");
    let x0 = join_state::<N, D>(&q0, &att);
    let spec = RunSpec {
        duration: p.path.t_f(),
        s0: p.s0,
        stop_on_breach: false,
        tol: p.tol,
    };
    let (mut na, mut nb) = (
        vec![Sample::<D>::default(); 41],
        vec![Sample::<D>::default(); 41],
    );
    let mut core =
        SpatialFlow::<N, D>::with_task(p.model, p.path, p.h, 0.0, c.task(), NullSpace::OFF)
            .unwrap();
    let a = follow(&mut core, &x0, &spec, &mut na).unwrap();
    let mut biased = BiasedSpatialFlow::<N, D>::try_new(
        p.model,
        p.path,
        p.h,
        c.task(),
        [0.0; N],
        Feedback::OPEN_LOOP,
    )
    .unwrap();
    let b = follow(&mut biased, &x0, &spec, &mut nb).unwrap();
    same_run::assert_same_run(&a, &b, p.s0.abs());
    println!(
        "{N} joints, attitude {i}: {} steps, outcome {}, worst margin {:.4e}",
        a.steps_taken,
        a.outcome.name(),
        a.worst_margin.0
    );
}

fn first_reachable<const N: usize, const D: usize>(c: &ArmCampaign<N, D>) -> usize {
    let mut planner =
        SpatialPlanner::<N, D>::try_with_task(c.problem(), c.task(), NullSpace::OFF).unwrap();
    (0..c.attitudes.len())
        .find(|&i| planner.initial_q(&c.attitudes[i]).is_some())
        .unwrap()
}

#[test]
fn seven_joint_campaign_is_the_plan_map_at_zero_dispersion() {
    let c = ArmCampaign::<7, 11>::read(&scenario("gen3_robust.toml")).unwrap();
    assert_eq!(c.task(), dsguard::Task::FULL);
    let n = zero_dispersion_is_the_map(&c);
    println!("gen3 (7 joints): nominal {n} of {}", c.attitudes.len());
    assert!(n >= 1, "the example has a feasible attitude");
    zero_bias_is_the_core_run(&c, first_reachable(&c));
    // The wrong size is refused with the size named.
    match ArmCampaign::<6, 10>::read(&scenario("gen3_robust.toml")) {
        Err(e) => assert!(e.to_string().contains("6-joint"), "{e}"),
        Ok(_) => panic!("a 7-joint robot taken as a 6-joint one"),
    }
    assert_eq!(super_fibonacci(0, 60).wxyz(), c.attitudes[0].wxyz());
}

#[test]
fn three_joint_position_campaign_is_the_plan_map_and_flies_a_bias() {
    let c = ArmCampaign::<3, 7>::read(&scenario("gen3_position3_robust.toml")).unwrap();
    assert_eq!(c.task(), dsguard::Task::POSITION);
    let n = zero_dispersion_is_the_map(&c);
    println!(
        "gen3 position (3 joints): nominal {n} of {}",
        c.attitudes.len()
    );
    assert!(n >= 1);
    zero_bias_is_the_core_run(&c, first_reachable(&c));
    // The shipped dispersions, with the encoder bias flown by the biased control.
    let r = robust::spatial::run(&c, 8, 1, None, &quiet).unwrap();
    let dev = r.deviation_max.clone().unwrap();
    let nom = r.nominal_set_index.clone().unwrap();
    println!(
        "clear {:?} of 8 on the nominal set {nom:?}; failed {}; deviation {:?}",
        nom.iter().map(|&i| r.clear[i]).collect::<Vec<_>>(),
        r.failed.iter().sum::<u64>(),
        nom.iter().map(|&i| dev[i]).collect::<Vec<_>>()
    );
    assert!(r.failed.iter().all(|&f| f == 0));
    assert!(nom.iter().any(|&i| dev[i][0] > 0.0 && r.clear[i] > 0));
    // orientation is free in a position task: never counted
    assert!(dev.iter().all(|d| d[1] == 0.0));
}
