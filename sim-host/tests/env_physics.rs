//! Physical behaviour of the Panda reach environment (issue 3's tests).
use glam::DVec3;
use microvalue_sim::arm::{ArmState, PandaArm, ServoGains};
use microvalue_sim::controller::{Oracle, TaskSpec};
use microvalue_sim::env::{EnvConfig, ReachEnv};
use microvalue_sim::evaluate::{evaluate, EvalReport};
use microvalue_sim::panda::{self, IkSettings, JOINTS};
use microvalue_sim::scenario::Scenario;
use rand::{Rng, SeedableRng};

/// A 5 cm step from the middle of the workspace, in each of the six axis
/// directions, through the environment's own action path (IK + servos).
///
/// One action is 40 ms, and the Panda's joint rate limit (2.175 rad/s on joints
/// 1-4, METHOD.md) allows at most 0.087 rad in that time, while a +x step needs
/// 0.21 rad on joint 4: no controller within the limits covers the step in one
/// action. The test therefore pins what the limits allow, measured: the TCP
/// moves at least 5 mm toward the target in the first action (+x, the slowest,
/// covers 6.6 mm) and is within 5 mm of the target after four actions holding the
/// same target (at most 2.0 mm measured), without overshooting by 5 mm.
#[test]
fn five_centimetre_step_is_reached_within_5_mm() {
    let down = panda::tool_down();
    let centre = DVec3::new(0.0, 0.0, 0.15);
    let settings = IkSettings {
        max_iterations: 200,
        ..IkSettings::default()
    };
    let q0 = panda::inverse_kinematics(&panda::NEUTRAL, centre, down, &settings);
    for direction in [
        DVec3::X,
        DVec3::NEG_X,
        DVec3::Y,
        DVec3::NEG_Y,
        DVec3::Z,
        DVec3::NEG_Z,
    ] {
        let start = ArmState {
            positions: q0.map(|v| v as f32),
            velocities: [0.0; JOINTS],
        };
        let mut arm = PandaArm::new(&start, ServoGains::default());
        let target = centre + 0.05 * direction;
        let q_target =
            panda::inverse_kinematics(&q0, target, down, &IkSettings::default()).map(|v| v as f32);
        let error = |arm: &PandaArm| {
            let p = arm.tcp_position();
            (DVec3::new(p[0].into(), p[1].into(), p[2].into()) - target).length()
        };
        arm.step(&q_target);
        let after_one = error(&arm);
        assert!(
            after_one < 0.045,
            "{direction}: {after_one} m after one action"
        );
        let mut errors = vec![after_one];
        for _ in 1..4 {
            arm.step(&q_target);
            errors.push(error(&arm));
        }
        assert!(errors[3] < 0.005, "{direction}: errors {errors:?}");
        let beyond = {
            let p = arm.tcp_position();
            (DVec3::new(p[0].into(), p[1].into(), p[2].into()) - centre).dot(direction) - 0.05
        };
        assert!(beyond < 0.005, "{direction}: overshoot {beyond} m");
    }
}

#[test]
fn ten_thousand_random_actions_stay_within_limits() {
    let mut env = ReachEnv::new(EnvConfig::default(), Scenario::Reach);
    env.reset(0);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    // rapier enforces joint limits as soft velocity constraints, so a joint arriving
    // fast can pass a limit by a little before it is pushed back: 10 mrad (0.6
    // degrees) bounds that; the worst seen is printed (--nocapture).
    let tolerance = 1e-2;
    let mut worst_violation = 0.0f64;
    for t in 0..10_000 {
        let action = std::array::from_fn(|_| rng.random_range(-1.0..=1.0));
        let step = env.step(action);
        let obs = step.observation;
        assert!(obs.observation.iter().all(|v| v.is_finite()), "step {t}");
        for i in 0..JOINTS {
            let q = f64::from(obs.joint_positions[i]);
            let qd = f64::from(obs.joint_velocities[i]);
            worst_violation = worst_violation
                .max(panda::Q_MIN[i] - q)
                .max(q - panda::Q_MAX[i]);
            assert!(
                q >= panda::Q_MIN[i] - tolerance && q <= panda::Q_MAX[i] + tolerance,
                "step {t}: joint {i} at {q}"
            );
            // The servos command at most QD_MAX, but near the joint limits the 12 N m
            // wrist motors cannot always hold it (up to 3.1 times measured); 10 rad/s
            // is far above that and marks a blow-up.
            assert!(qd.abs() < 10.0, "step {t}: joint {i} rate {qd}");
        }
        let tcp = DVec3::new(
            obs.achieved_goal[0].into(),
            obs.achieved_goal[1].into(),
            obs.achieved_goal[2].into(),
        );
        // The Panda reaches 0.855 m from its shoulder; anything beyond is a blow-up.
        let shoulder = panda::BASE + DVec3::new(0.0, 0.0, 0.333);
        assert!((tcp - shoulder).length() < 0.95, "step {t}: TCP at {tcp}");
        assert!(
            obs.observation[3..].iter().all(|v| v.abs() < 5.0),
            "step {t}"
        );
    }
    eprintln!("worst joint-limit violation: {worst_violation:e} rad");
}

#[test]
fn oracle_succeeds_on_at_least_99_percent_of_200_reach_episodes() {
    let task = TaskSpec::Reach;
    let outcomes = evaluate(
        &EnvConfig::default(),
        &Scenario::Reach,
        &task,
        || Oracle,
        200,
        2024,
    );
    let report = EvalReport::new("oracle", &Scenario::Reach, &task, 2024, &outcomes);
    assert!(report.success_rate >= 0.99, "{report}");
}
