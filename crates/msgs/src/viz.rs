//! Standard ROS 2 message types that Foxglove's 3D panel understands, for the derived
//! visualization channels the logger writes next to the pipeline topics.
//!
//! These are not pipeline [`Message`](crate::Message)s: they carry no [`SeqStamp`](crate::SeqStamp),
//! contain strings and sequences, and never travel on the bus. They encode with
//! [`encode`](crate::encode) like any serde value; [`RosMessage`] gives each its ROS 2 type name
//! and its `ros2msg` schema (the real ROS 2 definitions, comments dropped, every type name
//! package-qualified).

use crate::TrueState;
use serde::{de::DeserializeOwned, Deserialize, Serialize};

/// Topic of the world -> base_link transforms (`tf2_msgs/msg/TFMessage`).
pub const TF_TOPIC: &str = "/tf";
/// Topic of the raw minimum-snap reference path (`nav_msgs/msg/Path`).
pub const DESIRED_PATH_TOPIC: &str = "/viz/desired_path";
/// Topic of the path the vehicle actually flew (`nav_msgs/msg/Path`).
pub const FLOWN_PATH_TOPIC: &str = "/viz/flown_path";
/// Topic of the reference path after the learned shaper (`nav_msgs/msg/Path`).
pub const SHAPED_PATH_TOPIC: &str = "/viz/shaped_path";

/// Fixed world frame.
pub const WORLD_FRAME: &str = "world";
/// Body frame of the vehicle.
pub const BASE_FRAME: &str = "base_link";

/// A ROS 2 message type that is not a pipeline message: its name and schema.
pub trait RosMessage: Serialize + DeserializeOwned {
    /// ROS 2 type name, e.g. `tf2_msgs/msg/TFMessage`.
    const TYPE_NAME: &'static str;
    /// ROS 2 `.msg` text including the definitions it depends on (MCAP `ros2msg` encoding).
    const SCHEMA: &'static str;
}

/// Definitions of the types, without dependencies (ROS 2 Humble, comments dropped).
macro_rules! def {
    (Time) => {
        "int32 sec\nuint32 nanosec\n"
    };
    (Header) => {
        "builtin_interfaces/Time stamp\nstring frame_id\n"
    };
    (Vector3) => {
        "float64 x\nfloat64 y\nfloat64 z\n"
    };
    (Quaternion) => {
        "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
    };
    (Point) => {
        "float64 x\nfloat64 y\nfloat64 z\n"
    };
    (Transform) => {
        "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n"
    };
    (TransformStamped) => {
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n"
    };
    (Pose) => {
        "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n"
    };
    (PoseStamped) => {
        "std_msgs/Header header\ngeometry_msgs/Pose pose\n"
    };
    (TFMessage) => {
        "geometry_msgs/TransformStamped[] transforms\n"
    };
    (Path) => {
        "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n"
    };
    (Float64) => {
        "float64 data\n"
    };
}

/// A full `ros2msg` schema: the main definition, then each dependency after a separator line.
macro_rules! schema {
    ($main:ident $(, $pkg:literal $dep:ident)*) => {
        concat!(def!($main), $(
            "================================================================================\n",
            "MSG: ", $pkg, "/", stringify!($dep), "\n",
            def!($dep),
        )*)
    };
}

macro_rules! ros_message {
    ($ty:ident, $pkg:literal, $schema:expr) => {
        impl RosMessage for $ty {
            const TYPE_NAME: &'static str = concat!($pkg, "/msg/", stringify!($ty));
            const SCHEMA: &'static str = $schema;
        }
    };
}

/// `builtin_interfaces/Time`: seconds and nanoseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds within the second, below 1e9.
    pub nanosec: u32,
}
ros_message!(Time, "builtin_interfaces", schema!(Time));

impl Time {
    /// The time `ns` nanoseconds after zero (seconds saturate at `i32::MAX`).
    pub fn from_ns(ns: u64) -> Self {
        let sec = i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX);
        // The remainder is below 1e9, so it fits a u32.
        let nanosec = (ns % 1_000_000_000) as u32;
        Self { sec, nanosec }
    }

    /// Nanoseconds since zero (negative seconds count as zero).
    pub fn as_ns(&self) -> u64 {
        u64::try_from(self.sec).unwrap_or(0) * 1_000_000_000 + u64::from(self.nanosec)
    }
}

/// `std_msgs/Header`: stamp and frame.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Time of the data.
    pub stamp: Time,
    /// Frame the data is expressed in.
    pub frame_id: String,
}
ros_message!(
    Header,
    "std_msgs",
    schema!(Header, "builtin_interfaces" Time)
);

impl Header {
    /// A header at `stamp_ns` in `frame`.
    pub fn new(frame: &str, stamp_ns: u64) -> Self {
        Self {
            stamp: Time::from_ns(stamp_ns),
            frame_id: frame.to_owned(),
        }
    }
}

/// `geometry_msgs/Vector3`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}
ros_message!(Vector3, "geometry_msgs", schema!(Vector3));

impl From<[f64; 3]> for Vector3 {
    fn from([x, y, z]: [f64; 3]) -> Self {
        Self { x, y, z }
    }
}

/// `geometry_msgs/Quaternion`; the default is the identity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w (scalar part).
    pub w: f64,
}
ros_message!(Quaternion, "geometry_msgs", schema!(Quaternion));

impl Default for Quaternion {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Quaternion {
    /// No rotation.
    pub const IDENTITY: Self = Self {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };

    /// The rotation `Rz(yaw) * Ry(pitch) * Rx(roll)` (ZYX Euler angles, radians).
    pub fn from_rpy(roll: f64, pitch: f64, yaw: f64) -> Self {
        let (sr, cr) = (roll * 0.5).sin_cos();
        let (sp, cp) = (pitch * 0.5).sin_cos();
        let (sy, cy) = (yaw * 0.5).sin_cos();
        Self {
            x: sr * cp * cy - cr * sp * sy,
            y: cr * sp * cy + sr * cp * sy,
            z: cr * cp * sy - sr * sp * cy,
            w: cr * cp * cy + sr * sp * sy,
        }
    }
}

/// `geometry_msgs/Transform`: translation then rotation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// Translation.
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}
ros_message!(
    Transform,
    "geometry_msgs",
    schema!(Transform, "geometry_msgs" Vector3, "geometry_msgs" Quaternion)
);

/// `geometry_msgs/TransformStamped`: the pose of `child_frame_id` in `header.frame_id`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// Child frame.
    pub child_frame_id: String,
    /// Child frame in the parent frame.
    pub transform: Transform,
}
ros_message!(
    TransformStamped,
    "geometry_msgs",
    schema!(
        TransformStamped,
        "std_msgs" Header,
        "builtin_interfaces" Time,
        "geometry_msgs" Transform,
        "geometry_msgs" Vector3,
        "geometry_msgs" Quaternion
    )
);

/// `geometry_msgs/Point`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}
ros_message!(Point, "geometry_msgs", schema!(Point));

impl From<[f64; 3]> for Point {
    fn from([x, y, z]: [f64; 3]) -> Self {
        Self { x, y, z }
    }
}

/// `geometry_msgs/Pose`: position and orientation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}
ros_message!(
    Pose,
    "geometry_msgs",
    schema!(Pose, "geometry_msgs" Point, "geometry_msgs" Quaternion)
);

/// `geometry_msgs/PoseStamped`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The pose.
    pub pose: Pose,
}
ros_message!(
    PoseStamped,
    "geometry_msgs",
    schema!(
        PoseStamped,
        "std_msgs" Header,
        "builtin_interfaces" Time,
        "geometry_msgs" Pose,
        "geometry_msgs" Point,
        "geometry_msgs" Quaternion
    )
);

/// `tf2_msgs/TFMessage`: a batch of transforms.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TFMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}
ros_message!(
    TFMessage,
    "tf2_msgs",
    schema!(
        TFMessage,
        "geometry_msgs" TransformStamped,
        "std_msgs" Header,
        "builtin_interfaces" Time,
        "geometry_msgs" Transform,
        "geometry_msgs" Vector3,
        "geometry_msgs" Quaternion
    )
);

/// `nav_msgs/Path`: a sequence of stamped poses.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Path {
    /// Stamp and frame of the path.
    pub header: Header,
    /// The poses, in order.
    pub poses: Vec<PoseStamped>,
}
ros_message!(
    Path,
    "nav_msgs",
    schema!(
        Path,
        "std_msgs" Header,
        "builtin_interfaces" Time,
        "geometry_msgs" PoseStamped,
        "geometry_msgs" Pose,
        "geometry_msgs" Point,
        "geometry_msgs" Quaternion
    )
);

/// `std_msgs/Float64`: one number (a plot over log time: the review's error channels).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64 {
    /// The number.
    pub data: f64,
}
ros_message!(Float64, "std_msgs", schema!(Float64));

/// The transform `world` -> `base_link` of a true state, stamped with its header's stamp.
pub fn tf_from_true_state(state: &TrueState) -> TFMessage {
    let [roll, pitch, yaw] = state.att_rad;
    TFMessage {
        transforms: vec![TransformStamped {
            header: Header::new(WORLD_FRAME, state.header.stamp_ns),
            child_frame_id: BASE_FRAME.to_owned(),
            transform: Transform {
                translation: state.pos_m.into(),
                rotation: Quaternion::from_rpy(roll, pitch, yaw),
            },
        }],
    }
}

/// A path in `frame` stamped `stamp_ns`, through `points` (each a stamp and a position);
/// orientations are the identity.
pub fn path(frame: &str, stamp_ns: u64, points: &[(u64, [f64; 3])]) -> Path {
    let poses = points
        .iter()
        .map(|&(t_ns, pos)| PoseStamped {
            header: Header::new(frame, t_ns),
            pose: Pose {
                position: pos.into(),
                orientation: Quaternion::IDENTITY,
            },
        })
        .collect();
    Path {
        header: Header::new(frame, stamp_ns),
        poses,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_splits_nanoseconds() {
        let t = Time::from_ns(12_345_678_901);
        assert_eq!(
            t,
            Time {
                sec: 12,
                nanosec: 345_678_901
            }
        );
        assert_eq!(t.as_ns(), 12_345_678_901);
        assert_eq!(Time::from_ns(u64::MAX).sec, i32::MAX);
    }

    /// Rotates v by q (q v q*), the naive way.
    fn rotate(q: Quaternion, v: [f64; 3]) -> [f64; 3] {
        let mul = |a: [f64; 4], b: [f64; 4]| {
            [
                a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1],
                a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0],
                a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3],
                a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2],
            ]
        };
        let qv = [q.x, q.y, q.z, q.w];
        let r = mul(mul(qv, [v[0], v[1], v[2], 0.0]), [-q.x, -q.y, -q.z, q.w]);
        [r[0], r[1], r[2]]
    }

    /// Rz(yaw) Ry(pitch) Rx(roll) v, with the matrices written out.
    fn rotate_zyx(roll: f64, pitch: f64, yaw: f64, v: [f64; 3]) -> [f64; 3] {
        let (sr, cr) = roll.sin_cos();
        let (sp, cp) = pitch.sin_cos();
        let (sy, cy) = yaw.sin_cos();
        let x = [v[0], cr * v[1] - sr * v[2], sr * v[1] + cr * v[2]];
        let y = [cp * x[0] + sp * x[2], x[1], -sp * x[0] + cp * x[2]];
        [cy * y[0] - sy * y[1], sy * y[0] + cy * y[1], y[2]]
    }

    #[test]
    fn quaternion_is_zyx_euler() {
        for &(r, p, y) in &[(0.1, -0.2, 0.3), (-0.3, 0.25, 2.5), (0.0, 0.0, -3.0)] {
            let q = Quaternion::from_rpy(r, p, y);
            let norm = q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w;
            assert!((norm - 1.0).abs() < 1e-12);
            for v in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
                let (a, b) = (rotate(q, v), rotate_zyx(r, p, y, v));
                for i in 0..3 {
                    assert!((a[i] - b[i]).abs() < 1e-12, "rpy ({r}, {p}, {y}) v {v:?}");
                }
            }
        }
    }

    #[test]
    fn tf_links_world_to_base_link() {
        let mut state = TrueState::default();
        state.header.stamp_ns = 1_500_000_000;
        state.pos_m = [1.0, 2.0, 3.0];
        let tf = tf_from_true_state(&state);
        let t = &tf.transforms[0];
        assert_eq!(t.header.frame_id, "world");
        assert_eq!(t.child_frame_id, "base_link");
        assert_eq!(
            t.header.stamp,
            Time {
                sec: 1,
                nanosec: 500_000_000
            }
        );
        assert_eq!(
            t.transform.translation,
            Vector3 {
                x: 1.0,
                y: 2.0,
                z: 3.0
            }
        );
        assert_eq!(t.transform.rotation, Quaternion::IDENTITY);
    }

    #[test]
    fn path_keeps_points_in_order() {
        let p = path("world", 7, &[(1, [1.0, 0.0, 0.0]), (2, [2.0, 0.0, 0.0])]);
        assert_eq!(p.header.stamp, Time::from_ns(7));
        assert_eq!(p.poses.len(), 2);
        assert_eq!(p.poses[1].header.stamp, Time::from_ns(2));
        assert_eq!(p.poses[1].pose.position.x, 2.0);
    }
}
