//! Type hashes computed here against the ones rosidl itself computes for the same `.msg` files.
//!
//! The expected values were printed by ROS 2 Jazzy's own generator, rosidl_adapter and
//! rosidl_generator_type_description 4.6.6 (the PyPI wheels `ros-jazzy-rosidl-adapter`,
//! `ros-jazzy-rosidl-generator-type-description`): each `.msg` converted with
//! `rosidl_adapter.msg.convert_msg_to_idl`, then `generate_type_hash` run over the package,
//! reading `type_hashes[0].hash_string` of each generated JSON file.

use flatflow_ros2::msg::SEPARATOR;
use flatflow_ros2::{message_hash, type_hash};

/// edge_msgs/msg/Kinds.msg: every field kind the description distinguishes, constants and
/// defaults (which the hash leaves out).
const KINDS: &str = "# Every kind of field rosidl's type description distinguishes.
int8 A_CONST=-1
string NAME='edge' # a string constant
bool flag true
byte b
char c
float32 f 1.5
int16 i16
uint16 u16
int32 i32
uint32 u32
int64 i64
uint64 u64
string s \"with default\"
wstring ws
string<=10 bs
wstring<=3 bws
int32[4] fixed
int32[<=5] bounded
int32[] unbounded
string<=7[2] fixed_bounded_strings
string[<=3] bounded_strings
wstring[] wide_strings
Empty nested
Empty[3] nested_fixed
Empty[<=2] nested_bounded
edge_msgs/Empty[] nested_unbounded
";

/// edge_msgs/msg/Empty.msg: no fields (rosidl gives it one placeholder field).
const EMPTY: &str = "# nothing\n";

fn with_deps(root: &str, deps: &[(&str, &str)]) -> String {
    let sections = deps
        .iter()
        .map(|(name, text)| format!("\n{SEPARATOR}\nMSG: {name}\n{text}"));
    std::iter::once(root.to_owned()).chain(sections).collect()
}

#[test]
fn every_field_kind_hashes_as_rosidl_does() {
    let empty = type_hash("edge_msgs/msg/Empty", EMPTY).expect("hashes");
    assert_eq!(
        empty,
        "RIHS01_7291f515ff57ed0bad3820952647cc711761e4ba7ec2c8cbd8fed5a883847ae8"
    );
    let kinds = with_deps(KINDS, &[("edge_msgs/Empty", EMPTY)]);
    assert_eq!(
        type_hash("edge_msgs/msg/Kinds", &kinds).expect("hashes"),
        "RIHS01_4ad7e7a6d80ee3286de2a0b1d4aef9e775947166968b8c3dff2ac10de79e7e8e"
    );
    let outer = with_deps(
        "Kinds kinds\nEmpty[] empties\n",
        &[("edge_msgs/Kinds", KINDS), ("edge_msgs/Empty", EMPTY)],
    );
    assert_eq!(
        type_hash("edge_msgs/msg/Outer", &outer).expect("hashes"),
        "RIHS01_e19cfeeaa89c3167d9207fbaebe41663860027fc086f32bf9d25d65606dedea2"
    );
}

#[test]
fn our_messages_hash_as_rosidl_hashes_schemas() {
    // rosidl run over the repository's schemas/*.msg as the package flatflow_msgs.
    use flatflow_msgs::*;
    let cases = [
        (
            message_hash::<Clock>(),
            "RIHS01_4a69464759acf1bd5eb4a4ab322f9dec568735615871fe43258393cf926d4c65",
        ),
        (
            message_hash::<Command>(),
            "RIHS01_ff6045e41a2876d996ff8db7f6d2ee431b66de60a0631d2e1493b85e55f2b377",
        ),
        (
            message_hash::<ControllerDiag>(),
            "RIHS01_90e4e8633e4eb9794a5d7081be741efdaa9e1144a2e50dac58612dcfa97c7e9b",
        ),
        (
            message_hash::<FlatState>(),
            "RIHS01_e2da8508394a04fb6e4b889eca62ed4479e885ad994c02e0934f3339e4644d37",
        ),
        (
            message_hash::<Hello>(),
            "RIHS01_3969ca3080d11fc7a65988f57cf5620a28278b6596d72f86bda92eaf6541539b",
        ),
        (
            message_hash::<Measurement>(),
            "RIHS01_1655a4e8f371b2a716e0aa814d1f25e4dc4f129136c7f5b25a5e8c7b04e150c2",
        ),
        (
            message_hash::<RealtimeDiag>(),
            "RIHS01_e1a7aa45e69db6eef6a218a13641f00f5ee627e9ee7ca174420b831b1b2c02dc",
        ),
        (
            message_hash::<ReferenceWindow>(),
            "RIHS01_4eeb80b5fb4d1711815af9e21a5f08a2614870f530c3648a4dd5576b15359bac",
        ),
        (
            message_hash::<Report>(),
            "RIHS01_3149103653687a3c767d9ef861c0cfc590a38473c65c6f1963abb062e0854af5",
        ),
        (
            message_hash::<Timing>(),
            "RIHS01_935e2990ab9fd79fd0fdad3c4a78d89c0292c2f3936c187bc9eb99937d05c30f",
        ),
        (
            message_hash::<TrueState>(),
            "RIHS01_b9629c52b1762f48decc754e30b988ccd960ccb242f642b152814ba3fea9763c",
        ),
    ];
    for (computed, rosidl) in cases {
        assert_eq!(computed.expect("hashes"), rosidl);
    }
}
