//! The physical Panda: a rapier3d multibody built from the modified-DH table,
//! driven by torque-limited joint position servos.
//!
//! Each link carries Franka's published mass and a simple collider (capsules
//! along the link, boxes for the hand and fingers, massless: the mass comes
//! from the published inertial parameters alone); the fingertip box ends at the
//! tool point, so the tool meets the table, a fixed box whose top is at z = 0.
//! Self-collision is off by specification: links touch only the table.
use rapier3d::prelude::*;

use crate::panda::{self, JOINTS};

/// Physics step, seconds.
pub const PHYSICS_DT: f32 = 0.002;
/// Physics steps per action (25 Hz control).
pub const SUBSTEPS: usize = 20;

/// rapier solver iterations per physics step. Each one recomputes the multibody
/// mass matrix, which is most of the cost. Measured on the 5 cm step from the
/// middle of the workspace (`tests/env_physics.rs`): with 1, 2 or 4 iterations the
/// error after four actions is at most 2.0, 0.3 and 0.3 mm, at about 1.0, 1.7 and
/// 3.3 times the cost of one iteration.
pub const SOLVER_ITERATIONS: usize = 1;

/// Link masses, kg (Franka's published inertial parameters; link 7 includes the hand).
const LINK_MASS: [f32; JOINTS] = [4.97, 0.65, 3.23, 3.59, 1.23, 1.67, 0.74 + 0.73];
/// Link centres of mass in their DH frames, metres (published values, hand folded into link 7).
const LINK_COM: [[f32; 3]; JOINTS] = [
    [0.004, 0.002, -0.175],
    [-0.003, -0.029, 0.003],
    [0.028, 0.039, -0.067],
    [-0.053, 0.104, 0.027],
    [-0.012, 0.041, -0.038],
    [0.060, -0.014, -0.011],
    [0.010, -0.004, 0.130],
];
/// Each link's rotational inertia is that of a solid sphere of this radius.
const LINK_INERTIA_RADIUS: f32 = 0.1;
/// Capsules of the links, in their DH frames: segment ends (m) and radius (m),
/// sized after the Panda's housings (outer diameter about 12 cm at the shoulder
/// and elbow, 10 cm at the wrist).
const LINK_CAPSULES: [([f32; 3], [f32; 3], f32); JOINTS] = [
    ([0.0, 0.0, -0.19], [0.0, 0.0, 0.0], 0.06),
    ([0.0, 0.0, 0.0], [0.0, -0.15, 0.0], 0.06),
    ([0.0, 0.0, -0.15], [0.0825, 0.0, 0.0], 0.06),
    ([0.0, 0.0, 0.0], [-0.0825, 0.12, 0.0], 0.06),
    ([0.0, 0.0, -0.26], [0.0, 0.0, 0.0], 0.05),
    ([0.0, 0.0, 0.0], [0.088, 0.0, 0.0], 0.05),
    ([0.0, 0.0, 0.0], [0.0, 0.0, 0.09], 0.045),
];
/// The hand (on link 7, beyond the flange): half extents (m) of its body, 20 cm
/// across the fingers and 6.5 cm tall, and of the closed fingers, which end at
/// the tool point. Both are turned -45 degrees about the flange axis, as the
/// Panda's hand is mounted.
const HAND_HALF_EXTENTS: [f32; 3] = [0.03, 0.1, 0.0325];
const FINGERS_HALF_EXTENTS: [f32; 3] = [0.01, 0.03, 0.02];

/// Gains of the joint servos (see [`PandaArm::step`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServoGains {
    /// Commanded joint rate per radian of position error, 1/s.
    pub position_gain: f32,
    /// Stiffness of the rate constraint (rapier's motor damping factor).
    pub rate_stiffness: f32,
    /// Deceleration the commanded rate profile plans with, per joint, rad/s^2: the
    /// rate is capped at sqrt(2 a |error|) so the torque-limited joint can stop on
    /// target. Joint 2 moving down with gravity manages about 28 rad/s^2
    /// ((87 N m - 45 N m of gravity) / 1.5 kg m^2); planning with 40 overshot there.
    pub deceleration: [f32; JOINTS],
}

impl Default for ServoGains {
    fn default() -> Self {
        Self {
            position_gain: 100.0,
            rate_stiffness: 1.0e4,
            deceleration: [20.0, 20.0, 20.0, 20.0, 40.0, 40.0, 40.0],
        }
    }
}

/// Joint-space state of the arm: enough to rebuild it exactly.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ArmState {
    /// Joint angles, rad.
    pub positions: [f32; JOINTS],
    /// Joint rates, rad/s.
    pub velocities: [f32; JOINTS],
}

/// The rapier world holding one Panda on a table.
pub struct PandaArm {
    world: PhysicsWorld,
    joints: [MultibodyJointHandle; JOINTS],
    gains: ServoGains,
}

impl PandaArm {
    /// Builds the arm at rest in `state`, with servo `gains`.
    pub fn new(state: &ArmState, gains: ServoGains) -> Self {
        let mut world = PhysicsWorld {
            gravity: Vector::new(0.0, 0.0, -9.81),
            ..PhysicsWorld::default()
        };
        world.integration_parameters.dt = PHYSICS_DT;
        world.integration_parameters.num_solver_iterations = SOLVER_ITERATIONS;

        let table = world.bodies.insert(RigidBodyBuilder::fixed());
        world.colliders.insert_with_parent(
            ColliderBuilder::cuboid(1.0, 1.0, 0.02).translation(Vector::new(0.0, 0.0, -0.02)),
            table,
            &mut world.bodies,
        );

        let base = to_vec(panda::BASE.to_array());
        let mut parent = world
            .bodies
            .insert(RigidBodyBuilder::fixed().translation(base));
        // rapier's revolute axis is the joint frames' x axis; DH joints turn about z.
        let x_to_z = Rotation::from_rotation_y(-std::f32::consts::FRAC_PI_2);
        let joints = std::array::from_fn(|i| {
            let com = Vector::from_array(LINK_COM[i]);
            let inertia = 0.4 * LINK_MASS[i] * LINK_INERTIA_RADIUS * LINK_INERTIA_RADIUS;
            let link = world.bodies.insert(
                RigidBodyBuilder::dynamic()
                    .can_sleep(false)
                    .additional_mass_properties(MassProperties::new(
                        com,
                        LINK_MASS[i],
                        Vector::splat(inertia),
                    )),
            );
            let (a, b, radius) = LINK_CAPSULES[i];
            world.colliders.insert_with_parent(
                ColliderBuilder::capsule_from_endpoints(
                    Vector::from_array(a),
                    Vector::from_array(b),
                    radius,
                )
                .density(0.0),
                link,
                &mut world.bodies,
            );
            let twist = Rotation::from_rotation_x(panda::DH_ALPHA[i] as f32);
            let origin = Vector::new(panda::DH_A[i] as f32, 0.0, 0.0)
                + twist * Vector::new(0.0, 0.0, panda::DH_D[i] as f32);
            let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                .local_frame1(Pose::from_parts(origin, twist * x_to_z))
                .local_frame2(Pose::from_rotation(x_to_z))
                .limits(
                    JointAxis::AngX,
                    [panda::Q_MIN[i] as f32, panda::Q_MAX[i] as f32],
                )
                .motor_max_force(JointAxis::AngX, panda::TORQUE_MAX[i] as f32)
                .build();
            let handle = world
                .multibody_joints
                .insert(parent, link, joint, true)
                .expect("each link joins the chain once");
            parent = link;
            handle
        });
        add_hand(&mut world, joints[JOINTS - 1]);
        world
            .multibody_joints
            .get_mut(joints[JOINTS - 1])
            .expect("the arm was just built")
            .0
            .set_self_contacts_enabled(false);
        let mut arm = Self {
            world,
            joints,
            gains,
        };
        arm.set_state(state);
        arm
    }

    /// The arm's multibody.
    fn multibody_mut(&mut self) -> &mut Multibody {
        self.bodies_and_multibody().1
    }

    /// The rigid bodies and the arm's multibody, borrowed together (forward kinematics needs both).
    fn bodies_and_multibody(&mut self) -> (&mut RigidBodySet, &mut Multibody) {
        let multibody = self
            .world
            .multibody_joints
            .get_mut(self.joints[JOINTS - 1])
            .expect("the arm's joints are never removed")
            .0;
        (&mut self.world.bodies, multibody)
    }

    fn multibody(&self) -> &Multibody {
        self.world
            .multibody_joints
            .get(self.joints[JOINTS - 1])
            .expect("the arm's joints are never removed")
            .0
    }

    /// Puts the arm in `state`. Joint angles are set from zero, so a state read
    /// back from [`Self::state`] is reproduced bit for bit.
    fn set_state(&mut self, state: &ArmState) {
        let (bodies, multibody) = self.bodies_and_multibody();
        multibody.forward_kinematics(bodies, true);
        for i in 0..JOINTS {
            let link = multibody.link_mut(i + 1).expect("seven links");
            let current = link.joint.coords()[3];
            link.joint
                .apply_displacement(&[state.positions[i] - current]);
        }
        multibody.forward_kinematics(bodies, true);
        multibody.update_rigid_bodies(bodies, true);
        let mut velocity = multibody.generalized_velocity_mut();
        for i in 0..JOINTS {
            velocity[i] = state.velocities[i];
        }
    }

    /// Joint angles and rates now.
    pub fn state(&self) -> ArmState {
        let multibody = self.multibody();
        let velocity = multibody.generalized_velocity();
        ArmState {
            positions: std::array::from_fn(|i| {
                multibody.link(i + 1).expect("seven links").joint().coords()[3]
            }),
            velocities: std::array::from_fn(|i| velocity[i]),
        }
    }

    /// Tool-point position from the simulated link 7 pose.
    pub fn tcp_position(&self) -> [f32; 3] {
        let flange = *self
            .multibody()
            .link(JOINTS)
            .expect("seven links")
            .local_to_world();
        let offset = (panda::FLANGE_D + panda::TCP_OFFSET) as f32;
        flange
            .transform_point(Vector::new(0.0, 0.0, offset))
            .to_array()
    }

    /// Runs one control period: [`SUBSTEPS`] physics steps of [`PHYSICS_DT`],
    /// servoing every joint towards `target`.
    ///
    /// Each physics step, joint i is commanded the rate
    /// `clamp(position_gain * (target_i - q_i), -QD_MAX_i, QD_MAX_i)`, which rapier
    /// enforces with a joint motor of at most `TORQUE_MAX_i`: a position servo that
    /// respects the velocity and torque limits. The joint limits are rapier limits too,
    /// and after every physics step the rates and angles are held within their limits
    /// (see `enforce_limits`).
    pub fn step(&mut self, target: &[f32; JOINTS]) {
        let gains = self.gains;
        for _ in 0..SUBSTEPS {
            let multibody = self.multibody_mut();
            for (i, &target) in target.iter().enumerate() {
                let link = multibody.link_mut(i + 1).expect("seven links");
                let q = link.joint.coords()[3];
                let limit = panda::QD_MAX[i] as f32;
                let error = target - q;
                let speed = (gains.position_gain * error.abs())
                    .min((2.0 * gains.deceleration[i] * error.abs()).sqrt())
                    .min(limit);
                let rate = speed.copysign(error);
                link.joint
                    .data
                    .set_motor_velocity(JointAxis::AngX, rate, gains.rate_stiffness);
            }
            self.world.step();
            self.enforce_limits();
        }
    }

    /// Saturates every joint rate at its limit and stops every joint that passed a
    /// position limit on it. The servo commands at most the rate limit, but the
    /// solver's single iteration and the torque-limited wrist motors let coupling
    /// forces and the soft limit constraints push joints past both (measured: 2.1
    /// times the rate limit, 7.8 mrad beyond a position limit); the Panda's drives
    /// never exceed them, so the simulation saturates as the drives do.
    fn enforce_limits(&mut self) {
        let (bodies, multibody) = self.bodies_and_multibody();
        let mut moved = false;
        for i in 0..JOINTS {
            let link = multibody.link_mut(i + 1).expect("seven links");
            let q = link.joint.coords()[3];
            let stop = q.clamp(panda::Q_MIN[i] as f32, panda::Q_MAX[i] as f32);
            if stop != q {
                link.joint.apply_displacement(&[stop - q]);
                moved = true;
            }
        }
        if moved {
            multibody.forward_kinematics(bodies, true);
            multibody.update_rigid_bodies(bodies, true);
        }
        let positions: [f32; JOINTS] = std::array::from_fn(|i| {
            multibody.link(i + 1).expect("seven links").joint().coords()[3]
        });
        let mut velocity = multibody.generalized_velocity_mut();
        for i in 0..JOINTS {
            let limit = panda::QD_MAX[i] as f32;
            let mut rate = velocity[i].clamp(-limit, limit);
            if positions[i] <= panda::Q_MIN[i] as f32 {
                rate = rate.max(0.0);
            }
            if positions[i] >= panda::Q_MAX[i] as f32 {
                rate = rate.min(0.0);
            }
            velocity[i] = rate;
        }
    }
}

/// The hand and finger boxes on link 7 (the multibody link of `last_joint`).
fn add_hand(world: &mut PhysicsWorld, last_joint: MultibodyJointHandle) {
    let link7 = world
        .multibody_joints
        .get(last_joint)
        .expect("the arm was just built")
        .0
        .link(JOINTS)
        .expect("seven links")
        .rigid_body_handle();
    let mount = Rotation::from_rotation_z(-std::f32::consts::FRAC_PI_4);
    let flange = panda::FLANGE_D as f32;
    let fingertips = (panda::FLANGE_D + panda::TCP_OFFSET) as f32;
    let hand_centre = flange + HAND_HALF_EXTENTS[2];
    let fingers_centre = fingertips - FINGERS_HALF_EXTENTS[2];
    for (half, centre) in [
        (HAND_HALF_EXTENTS, hand_centre),
        (FINGERS_HALF_EXTENTS, fingers_centre),
    ] {
        world.colliders.insert_with_parent(
            ColliderBuilder::cuboid(half[0], half[1], half[2])
                .position(Pose::from_parts(Vector::new(0.0, 0.0, centre), mount))
                .density(0.0),
            link7,
            &mut world.bodies,
        );
    }
}

fn to_vec(v: [f64; 3]) -> Vector {
    Vector::new(v[0] as f32, v[1] as f32, v[2] as f32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn at_rest(q: [f64; JOINTS]) -> ArmState {
        ArmState {
            positions: q.map(|v| v as f32),
            velocities: [0.0; JOINTS],
        }
    }

    #[test]
    fn simulated_tool_point_matches_dh_within_a_millimetre() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for _ in 0..100 {
            let q = panda::tests::random_q(&mut rng);
            let arm = PandaArm::new(&at_rest(q), ServoGains::default());
            let sim = arm.tcp_position();
            let reference = panda::tests::reference_tcp(&q);
            let error = (0..3)
                .map(|k| (f64::from(sim[k]) - reference[k]).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!(error < 1e-3, "{q:?}: {error} m");
        }
    }

    #[test]
    fn state_round_trips_exactly() {
        let state = ArmState {
            positions: [0.1, 0.5, -0.2, -1.9, 0.3, 2.1, 0.7],
            velocities: [0.01, -0.2, 0.3, 0.0, 1.0, -1.0, 0.5],
        };
        assert_eq!(PandaArm::new(&state, ServoGains::default()).state(), state);
    }

    #[test]
    fn holds_the_neutral_pose_against_gravity() {
        let start = at_rest(panda::NEUTRAL);
        let mut arm = PandaArm::new(&start, ServoGains::default());
        let before = arm.tcp_position();
        for _ in 0..25 {
            arm.step(&start.positions);
        }
        let after = arm.tcp_position();
        let drift = (0..3)
            .map(|k| (after[k] - before[k]).powi(2))
            .sum::<f32>()
            .sqrt();
        assert!(drift < 1e-3, "drifted {drift} m in one second");
    }
}
