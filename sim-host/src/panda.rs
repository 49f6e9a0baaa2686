//! The Franka Emika Panda: modified-DH kinematics, limits, and joint-limit-aware
//! inverse kinematics (`docs/method.md`).
//!
//! Everything here is plain f64 math on the DH model, independent of rapier;
//! [`crate::arm`] builds the physical arm from the same table.
use glam::{DMat3, DMat4, DQuat, DVec3};

/// Number of revolute joints.
pub const JOINTS: usize = 7;

/// Modified-DH (Craig) link lengths a_{i-1}, metres.
pub const DH_A: [f64; JOINTS] = [0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088];
/// Modified-DH link offsets d_i, metres.
pub const DH_D: [f64; JOINTS] = [0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0];
/// Modified-DH link twists alpha_{i-1}, radians.
pub const DH_ALPHA: [f64; JOINTS] = [
    0.0,
    -std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_2,
    -std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_2,
];
/// Flange offset along the last joint's z axis, metres.
pub const FLANGE_D: f64 = 0.107;
/// Tool point (between the fingertips) beyond the flange along its z axis, metres.
pub const TCP_OFFSET: f64 = 0.105;

/// Lower joint limits, radians.
pub const Q_MIN: [f64; JOINTS] = [
    -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973,
];
/// Upper joint limits, radians.
pub const Q_MAX: [f64; JOINTS] = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973];
/// Joint velocity limits, rad/s.
pub const QD_MAX: [f64; JOINTS] = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61];
/// Joint torque limits of the position motors, N m.
pub const TORQUE_MAX: [f64; JOINTS] = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];
/// The neutral pose every reach episode starts from.
pub const NEUTRAL: [f64; JOINTS] = [0.00, 0.41, 0.00, -1.85, 0.00, 2.26, 0.79];
/// World position of the robot base.
pub const BASE: DVec3 = DVec3::new(-0.6, 0.0, 0.0);

/// The transform of one modified-DH link: RotX(alpha) TransX(a) RotZ(theta) TransZ(d).
pub fn dh_link(a: f64, d: f64, alpha: f64, theta: f64) -> DMat4 {
    DMat4::from_rotation_x(alpha)
        * DMat4::from_translation(DVec3::new(a, 0.0, 0.0))
        * DMat4::from_rotation_z(theta)
        * DMat4::from_translation(DVec3::new(0.0, 0.0, d))
}

/// World frames of links 1..=7 (joint i rotates about the z axis of frame i) and,
/// last, of the tool point.
pub fn link_frames(q: &[f64; JOINTS]) -> [DMat4; JOINTS + 1] {
    let mut frames = [DMat4::IDENTITY; JOINTS + 1];
    let mut frame = DMat4::from_translation(BASE);
    for i in 0..JOINTS {
        frame *= dh_link(DH_A[i], DH_D[i], DH_ALPHA[i], q[i]);
        frames[i] = frame;
    }
    frames[JOINTS] = frame * DMat4::from_translation(DVec3::new(0.0, 0.0, FLANGE_D + TCP_OFFSET));
    frames
}

/// The tool point's world pose for joint angles `q`.
pub fn tcp_pose(q: &[f64; JOINTS]) -> DMat4 {
    link_frames(q)[JOINTS]
}

/// The tool point's world position for joint angles `q`.
pub fn tcp_position(q: &[f64; JOINTS]) -> DVec3 {
    tcp_pose(q).w_axis.truncate()
}

/// The geometric Jacobian of the tool point: rows 0..3 linear, 3..6 angular velocity.
pub fn jacobian(q: &[f64; JOINTS]) -> [[f64; JOINTS]; 6] {
    jacobian_from_frames(&link_frames(q))
}

fn jacobian_from_frames(frames: &[DMat4; JOINTS + 1]) -> [[f64; JOINTS]; 6] {
    let tcp = frames[JOINTS].w_axis.truncate();
    let mut j = [[0.0; JOINTS]; 6];
    for (i, frame) in frames[..JOINTS].iter().enumerate() {
        let axis = frame.z_axis.truncate();
        let linear = axis.cross(tcp - frame.w_axis.truncate());
        for r in 0..3 {
            j[r][i] = linear[r];
            j[r + 3][i] = axis[r];
        }
    }
    j
}

/// Tool-point linear velocity for joint angles `q` and rates `qd`.
pub fn tcp_velocity(q: &[f64; JOINTS], qd: &[f64; JOINTS]) -> DVec3 {
    let j = jacobian(q);
    DVec3::from_array(std::array::from_fn(|r| {
        (0..JOINTS).map(|c| j[r][c] * qd[c]).sum()
    }))
}

/// The tool orientation every target uses: the neutral pose's (gripper pointing down).
pub fn tool_down() -> DQuat {
    DQuat::from_mat3(&DMat3::from_mat4(tcp_pose(&NEUTRAL)))
}

/// Settings of the damped-least-squares inverse kinematics.
#[derive(Clone, Copy, Debug)]
pub struct IkSettings {
    /// Most iterations.
    pub max_iterations: usize,
    /// Damping lambda of (J J^T + lambda^2 I).
    pub damping: f64,
    /// Weight of the orientation error (rad) against the position error (m).
    pub orientation_weight: f64,
    /// Largest joint change per iteration, radians.
    pub max_step: f64,
    /// Stop when the position error is below this, metres.
    pub tolerance: f64,
    /// Distance kept from each joint limit, radians.
    pub limit_margin: f64,
}

impl Default for IkSettings {
    fn default() -> Self {
        Self {
            max_iterations: 20,
            damping: 0.05,
            orientation_weight: 0.3,
            max_step: 0.3,
            tolerance: 1e-4,
            limit_margin: 1e-3,
        }
    }
}

/// Joint angles that put the tool point at `target` with orientation `rotation`,
/// starting the search from `q_start`. Never leaves the joint limits: a joint that
/// reaches its limit is frozen there and the others take over its share. When the
/// target is out of reach it returns the closest configuration found.
pub fn inverse_kinematics(
    q_start: &[f64; JOINTS],
    target: DVec3,
    rotation: DQuat,
    settings: &IkSettings,
) -> [f64; JOINTS] {
    let lo: [f64; JOINTS] = std::array::from_fn(|i| Q_MIN[i] + settings.limit_margin);
    let hi: [f64; JOINTS] = std::array::from_fn(|i| Q_MAX[i] - settings.limit_margin);
    let mut q: [f64; JOINTS] = std::array::from_fn(|i| q_start[i].clamp(lo[i], hi[i]));
    for _ in 0..settings.max_iterations {
        let frames = link_frames(&q);
        let tcp = frames[JOINTS];
        let position_error = target - tcp.w_axis.truncate();
        let current = DQuat::from_mat3(&DMat3::from_mat4(tcp));
        let orientation_error = (rotation * current.inverse()).to_scaled_axis();
        if position_error.length() < settings.tolerance
            && orientation_error.length() < settings.tolerance * 10.0
        {
            break;
        }
        let w = settings.orientation_weight;
        let error = [
            position_error.x,
            position_error.y,
            position_error.z,
            w * orientation_error.x,
            w * orientation_error.y,
            w * orientation_error.z,
        ];
        let mut jac = jacobian_from_frames(&frames);
        for row in &mut jac[3..] {
            row.iter_mut().for_each(|v| *v *= w);
        }
        // Joints pinned at a limit and pushed further are taken out of the solve.
        let mut free = [true; JOINTS];
        let mut dq = [0.0; JOINTS];
        for _ in 0..JOINTS {
            dq = damped_step(&jac, &error, &free, settings.damping);
            let mut changed = false;
            for i in 0..JOINTS {
                let blocked = (q[i] <= lo[i] && dq[i] < 0.0) || (q[i] >= hi[i] && dq[i] > 0.0);
                if free[i] && blocked {
                    free[i] = false;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        let largest = dq.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let scale = if largest > settings.max_step {
            settings.max_step / largest
        } else {
            1.0
        };
        for i in 0..JOINTS {
            q[i] = (q[i] + scale * dq[i]).clamp(lo[i], hi[i]);
        }
    }
    q
}

/// dq = J^T (J J^T + lambda^2 I)^-1 e over the free joints (columns of frozen joints zeroed).
fn damped_step(
    jac: &[[f64; JOINTS]; 6],
    error: &[f64; 6],
    free: &[bool; JOINTS],
    damping: f64,
) -> [f64; JOINTS] {
    let mut a = [[0.0; 6]; 6];
    for (r, row) in a.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = (0..JOINTS)
                .filter(|&k| free[k])
                .map(|k| jac[r][k] * jac[c][k])
                .sum();
        }
        row[r] += damping * damping;
    }
    let y = solve_spd6(a, *error);
    std::array::from_fn(|k| {
        if free[k] {
            (0..6).map(|r| jac[r][k] * y[r]).sum()
        } else {
            0.0
        }
    })
}

/// Solves A x = b for a symmetric positive definite 6x6 A (Cholesky).
fn solve_spd6(mut a: [[f64; 6]; 6], mut b: [f64; 6]) -> [f64; 6] {
    for j in 0..6 {
        let d = (a[j][j] - (0..j).map(|k| a[j][k] * a[j][k]).sum::<f64>()).sqrt();
        a[j][j] = d;
        for i in j + 1..6 {
            a[i][j] = (a[i][j] - (0..j).map(|k| a[i][k] * a[j][k]).sum::<f64>()) / d;
        }
    }
    for i in 0..6 {
        b[i] = (b[i] - (0..i).map(|k| a[i][k] * b[k]).sum::<f64>()) / a[i][i];
    }
    for i in (0..6).rev() {
        b[i] = (b[i] - (i + 1..6).map(|k| a[k][i] * b[k]).sum::<f64>()) / a[i][i];
    }
    b
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Craig's modified-DH matrix written out element by element: the independent reference.
    fn craig(a: f64, d: f64, alpha: f64, theta: f64) -> [[f64; 4]; 4] {
        let (st, ct) = theta.sin_cos();
        let (sa, ca) = alpha.sin_cos();
        [
            [ct, -st, 0.0, a],
            [st * ca, ct * ca, -sa, -d * sa],
            [st * sa, ct * sa, ca, d * ca],
            [0.0, 0.0, 0.0, 1.0],
        ]
    }

    fn matmul(x: &[[f64; 4]; 4], y: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
        std::array::from_fn(|i| std::array::from_fn(|j| (0..4).map(|k| x[i][k] * y[k][j]).sum()))
    }

    /// Tool point by the reference: base, seven links, flange and tool offset.
    pub(crate) fn reference_tcp(q: &[f64; JOINTS]) -> [f64; 3] {
        let mut t = [
            [1.0, 0.0, 0.0, -0.6],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ];
        for i in 0..JOINTS {
            t = matmul(&t, &craig(DH_A[i], DH_D[i], DH_ALPHA[i], q[i]));
        }
        t = matmul(&t, &craig(0.0, 0.107 + 0.105, 0.0, 0.0));
        [t[0][3], t[1][3], t[2][3]]
    }

    pub(crate) fn random_q(rng: &mut impl Rng) -> [f64; JOINTS] {
        std::array::from_fn(|i| rng.random_range(Q_MIN[i]..Q_MAX[i]))
    }

    #[test]
    fn forward_kinematics_matches_reference_dh() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for _ in 0..1000 {
            let q = random_q(&mut rng);
            let ours = tcp_position(&q);
            let reference = DVec3::from_array(reference_tcp(&q));
            assert!((ours - reference).length() < 1e-9, "{q:?}");
        }
    }

    #[test]
    fn neutral_pose_points_down_above_the_table() {
        let pose = tcp_pose(&NEUTRAL);
        assert!(pose.z_axis.truncate().dot(DVec3::NEG_Z) > 0.999);
        let p = pose.w_axis.truncate();
        assert!((p - DVec3::new(0.0384, 0.0, 0.1974)).length() < 1e-3, "{p}");
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let q = random_q(&mut rng);
        let j = jacobian(&q);
        let h = 1e-6;
        for c in 0..JOINTS {
            let mut qp = q;
            qp[c] += h;
            let fd = (tcp_position(&qp) - tcp_position(&q)) / h;
            for r in 0..3 {
                assert!((fd[r] - j[r][c]).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn ik_reaches_goal_range_within_limits() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let down = tool_down();
        let settings = IkSettings {
            max_iterations: 100,
            ..IkSettings::default()
        };
        for _ in 0..200 {
            let target = DVec3::new(
                rng.random_range(-0.15..0.15),
                rng.random_range(-0.15..0.15),
                rng.random_range(0.0..0.3),
            );
            let q = inverse_kinematics(&NEUTRAL, target, down, &settings);
            assert!((tcp_position(&q) - target).length() < 1e-3, "{target}");
            for i in 0..JOINTS {
                assert!(q[i] >= Q_MIN[i] && q[i] <= Q_MAX[i]);
            }
        }
    }

    #[test]
    fn ik_out_of_reach_stays_within_limits() {
        let down = tool_down();
        for target in [DVec3::new(2.0, 0.0, 0.2), DVec3::new(-0.6, 0.0, -1.0)] {
            let q = inverse_kinematics(&NEUTRAL, target, down, &IkSettings::default());
            for i in 0..JOINTS {
                assert!(q[i] >= Q_MIN[i] && q[i] <= Q_MAX[i] && q[i].is_finite());
            }
        }
    }
}
