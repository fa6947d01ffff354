//! The 15-variable state of robot_localization's omnidirectional model, with
//! its orientation on the manifold.

use estim_core::{Real, State};
use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A rigid body moving in 3-D: robot_localization's state (x, y, z, roll,
/// pitch, yaw, their rates, linear accelerations), with the orientation a
/// unit quaternion instead of three wrapped Euler angles. 15 DOF, in
/// robot_localization's order: the tangent's `3..6` is the orientation's
/// body-frame rotation vector (`q ⊞ δ = q ⊗ Exp(δ)`).
///
/// Velocity, angular velocity and acceleration are in the body frame
/// (`base_link`), position and orientation in the world frame (`odom` or
/// `map`), as in robot_localization.
#[derive(State, Clone, Copy, Debug, Serialize, Deserialize)]
#[serde(bound(serialize = "T: nalgebra::Scalar + Serialize", deserialize = "T: nalgebra::Scalar + Deserialize<'de>"))]
pub struct Body<T> {
    /// Position of the body's origin in the world frame, metres.
    pub position: Vector3<T>,
    /// Orientation: body to world.
    pub orientation: UnitQuaternion<T>,
    /// Linear velocity in the body frame, m/s.
    pub velocity: Vector3<T>,
    /// Angular velocity in the body frame, rad/s.
    pub rate: Vector3<T>,
    /// Linear acceleration in the body frame, m/s² (not specific force:
    /// gravity is not in it).
    pub accel: Vector3<T>,
}

impl Body<f64> {
    /// At rest at the origin, level, facing the world's x axis.
    pub fn at_rest() -> Self {
        Body {
            position: Vector3::zeros(),
            orientation: UnitQuaternion::identity(),
            velocity: Vector3::zeros(),
            rate: Vector3::zeros(),
            accel: Vector3::zeros(),
        }
    }

    /// The 15 variables in robot_localization's order, the orientation as
    /// roll, pitch and yaw ([`euler`]).
    pub fn variables(&self) -> [f64; 15] {
        let mut out = [0.0; 15];
        for (i, v) in Var::ALL.iter().enumerate() {
            out[i] = v.of(self);
        }
        out
    }
}

/// One of robot_localization's 15 state variables, in the order of its
/// configuration vectors: `x y z roll pitch yaw vx vy vz vroll vpitch vyaw
/// ax ay az`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[allow(missing_docs)]
pub enum Var {
    X,
    Y,
    Z,
    Roll,
    Pitch,
    Yaw,
    Vx,
    Vy,
    Vz,
    Vroll,
    Vpitch,
    Vyaw,
    Ax,
    Ay,
    Az,
}

impl Var {
    /// All 15, in robot_localization's order.
    pub const ALL: [Var; 15] = [
        Var::X,
        Var::Y,
        Var::Z,
        Var::Roll,
        Var::Pitch,
        Var::Yaw,
        Var::Vx,
        Var::Vy,
        Var::Vz,
        Var::Vroll,
        Var::Vpitch,
        Var::Vyaw,
        Var::Ax,
        Var::Ay,
        Var::Az,
    ];

    /// The variables `two_d_mode` holds at zero: z, roll, pitch and their
    /// rates, and the vertical acceleration.
    pub const OUT_OF_PLANE: [Var; 7] = [Var::Z, Var::Roll, Var::Pitch, Var::Vz, Var::Vroll, Var::Vpitch, Var::Az];

    /// The position in robot_localization's order (0 to 14).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The variable at position `i` of robot_localization's order.
    pub fn from_index(i: usize) -> Option<Var> {
        Var::ALL.get(i).copied()
    }

    /// robot_localization's name (`"x"`, `"vyaw"`, …).
    pub fn name(self) -> &'static str {
        ["x", "y", "z", "roll", "pitch", "yaw", "vx", "vy", "vz", "vroll", "vpitch", "vyaw", "ax", "ay", "az"]
            [self as usize]
    }

    /// Whether the variable is an angle (roll, pitch, yaw), whose residual
    /// wraps.
    pub fn is_angle(self) -> bool {
        matches!(self, Var::Roll | Var::Pitch | Var::Yaw)
    }

    /// The variable's value in state `x` (Euler angles from the quaternion).
    pub fn of<T: Real>(self, x: &Body<T>) -> T {
        let i = self as usize;
        match i {
            0..3 => x.position[i],
            3..6 => euler(&x.orientation)[i - 3],
            6..9 => x.velocity[i - 6],
            9..12 => x.rate[i - 9],
            _ => x.accel[i - 12],
        }
    }
}

/// Roll, pitch and yaw of `q` (body to world): the intrinsic z-y'-x''
/// angles of ROS's `tf2::Matrix3x3::getRPY`, `q = Rz(yaw) Ry(pitch)
/// Rx(roll)`. Pitch is in [-π/2, π/2]; at ±π/2 (gimbal lock) roll and yaw
/// are not separable and their derivatives are unbounded, as for any Euler
/// angles. Written over [`Real`] so that a derived Jacobian differentiates
/// it.
pub fn euler<T: Real>(q: &UnitQuaternion<T>) -> [T; 3] {
    let q = q.as_ref();
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    let roll = ((w * x + y * z) * 2.0).atan2(-(x * x + y * y) * 2.0 + 1.0);
    let s = (w * y - z * x) * 2.0;
    // |s| can round past 1 by an ulp: asin there would be NaN
    let s = if s.re() > 1.0 {
        T::one()
    } else if s.re() < -1.0 {
        -T::one()
    } else {
        s
    };
    let pitch = s.asin();
    let yaw = ((w * z + x * y) * 2.0).atan2(-(y * y + z * z) * 2.0 + 1.0);
    [roll, pitch, yaw]
}

/// The orientation of roll, pitch and yaw ([`euler`]'s inverse).
pub fn from_euler(roll: f64, pitch: f64, yaw: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(roll, pitch, yaw)
}
