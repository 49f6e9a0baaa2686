//! Physical behaviour of the Panda reach environment: a small step is reached, random actions
//! stay within the limits and above the table, and the oracle reaches its goals.
use glam::DVec3;
use microvalue_sim::arm::{ArmState, PandaArm, ServoGains};
use microvalue_sim::env::{EnvConfig, ReachEnv};
use microvalue_sim::evaluate::{evaluate, EvalReport};
use microvalue_sim::panda::{self, IkSettings, JOINTS};
use microvalue_sim::policy::{Oracle, TaskSpec};
use microvalue_sim::scenario::Scenario;
use rand::{Rng, SeedableRng};

/// A 5 cm step from the middle of the workspace, in each of the six axis
/// directions, through the environment's own action path (IK + servos).
///
/// One action is 40 ms, and the Panda's joint rate limit (2.175 rad/s on joints
/// 1-4, `docs/method.md`) allows at most 0.087 rad in that time, while a +x step needs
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
        let millimetres: Vec<String> = errors.iter().map(|e| format!("{:.1}", e * 1e3)).collect();
        eprintln!(
            "{direction}: {} mm after 1-4 actions",
            millimetres.join(", ")
        );
        assert!(errors[3] < 0.005, "{direction}: errors {errors:?}");
        let beyond = {
            let p = arm.tcp_position();
            (DVec3::new(p[0].into(), p[1].into(), p[2].into()) - centre).dot(direction) - 0.05
        };
        assert!(beyond < 0.005, "{direction}: overshoot {beyond} m");
    }
}

/// 10,000 uniform random actions in one episode (no truncation: `step` is called
/// past 50 actions) from the neutral pose, which fold the arm into every corner
/// of its range and press the fingers onto the table again and again.
#[test]
fn ten_thousand_random_actions_stay_within_the_limits_and_above_the_table() {
    let mut env = ReachEnv::new(EnvConfig::default(), Scenario::Reach);
    env.reset(0);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    // The arm holds angles and rates within their limits after every physics
    // step; what is left is f32 rounding of the f64 limits (below 1e-6).
    let rounding = 1e-6;
    // The fingertips meet the table through rapier's soft contact, which lets them
    // sink a little while the arm pushes down (this walk: 0.8 mm at most). In folded
    // poses where joint 6 sits on its limit stop, the stop and the contact fight and
    // the tool can sink a few millimetres for a step (5.0 mm the deepest seen in
    // other walks). 6 mm bounds that; without colliders the tool sank 75 mm.
    let table_tolerance = 0.006;
    let mut lowest = f32::INFINITY;
    let mut on_table = 0;
    for t in 0..10_000 {
        let action = std::array::from_fn(|_| rng.random_range(-1.0..=1.0));
        let step = env.step(action);
        let obs = step.observation;
        assert!(obs.observation.iter().all(|v| v.is_finite()), "step {t}");
        for i in 0..JOINTS {
            let q = f64::from(obs.joint_positions[i]);
            let qd = f64::from(obs.joint_velocities[i]);
            assert!(
                q >= panda::Q_MIN[i] - rounding && q <= panda::Q_MAX[i] + rounding,
                "step {t}: joint {i} at {q}"
            );
            assert!(
                qd.abs() <= panda::QD_MAX[i] + rounding,
                "step {t}: joint {i} rate {qd}"
            );
        }
        let z = obs.achieved_goal[2];
        assert!(z >= -table_tolerance, "step {t}: tool at z = {z}");
        lowest = lowest.min(z);
        on_table += usize::from(z < 0.005);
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
    eprintln!("lowest tool point: {lowest} m; {on_table} steps within 5 mm of the table");
    assert!(
        on_table >= 100,
        "the walk touched the table {on_table} times"
    );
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
