//! RIHS01 type hashes computed here against the values ROS 2 itself publishes.
//!
//! Every expected value is a literal copied from ROS 2's own output, rosidl_generator_c's
//! `*__description.c` (the `get_type_hash` of a type, or the `<type>__EXPECTED_HASH` of a type
//! it refers to), unless a comment says otherwise:
//! - [hpm] github.com/hpmicro/hpm_sdk, `middleware/microros/kilted/include/<pkg>/<pkg>/msg/
//!   detail/<type>__description.c` at a52d08d1e9d28026c61f497eceb81f53a6786c35 (micro-ROS
//!   libraries built for ROS 2 Kilted; these types are unchanged since Jazzy).
//! - [tutorial] github.com/abolfazlmohammadpour/ROS2_Basic_Tutorial,
//!   `install/custom_interfaces/include/custom_interfaces/custom_interfaces/msg/detail/
//!   string__description.c`.
//! - [dependents] the `<type>__EXPECTED_HASH` that rosidl writes into the generated
//!   description of every package using the type (seen in many public Jazzy workspaces, e.g.
//!   `nav_msgs__msg__Path__EXPECTED_HASH` in opennav_coverage_msgs' `path_components__description.c`,
//!   `tf2_msgs__msg__TFMessage__EXPECTED_HASH` in object_search_msgs' `object_mask_with_tf__description.c`).
//!
//! For PoseStamped, TFMessage, TransformStamped, Path and their parts the definitions are the
//! schemas our viz types embed, so this also checks what our bags declare.

use flatflow_msgs::viz::{self, RosMessage};
use flatflow_ros2::msg::SEPARATOR;
use flatflow_ros2::type_hash;

fn hash_of<M: RosMessage>() -> String {
    type_hash(M::TYPE_NAME, M::SCHEMA).expect("our schema hashes")
}

/// A schema from (type name, definition) pairs, the root's first.
fn schema(parts: &[(&str, &str)]) -> String {
    let mut text = parts[0].1.to_owned();
    for (name, def) in &parts[1..] {
        text += &format!("\n{SEPARATOR}\nMSG: {name}\n{def}");
    }
    text
}

#[test]
fn std_msgs_string() {
    // The example key expression of /chatter in ros2/rmw_zenoh's docs/design.md,
    // `0/chatter/std_msgs::msg::dds_::String_/RIHS01_df66…` (quoted whole by rmw_zenoh-compatible
    // projects), and [dependents] `std_msgs__msg__String__EXPECTED_HASH`.
    let published = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";
    // std_msgs/msg/String.msg, with its comments.
    let text = "# This was originally provided as an example message.\n# It is deprecated as of Foxy\n\
                # It is recommended to create your own semantically meaningful message.\n\
                # However if you would like to continue using this please use the equivalent in example_msgs.\n\n\
                string data\n";
    assert_eq!(
        type_hash("std_msgs/msg/String", text).expect("hashes"),
        published
    );
}

#[test]
fn same_fields_other_names() {
    // The type name is part of the description: [hpm] example_interfaces string__description.c,
    // w_string__description.c; [tutorial] custom_interfaces String.
    let cases = [
        (
            "example_interfaces/msg/String",
            "string data",
            "RIHS01_5509d866a579951f2fc6c19577c32605ba16f308cae7b498341d79536d4eb06b",
        ),
        (
            "example_interfaces/msg/WString",
            "wstring data",
            "RIHS01_32033e06d9dfe5468c5d6e1dc8b7a23c8910bad071cfd4e151a951d580e68dd8",
        ),
        (
            "custom_interfaces/msg/String",
            "string data",
            "RIHS01_5e7bf23ae4d3c37570d023b1871af9c2edb6e629eab8c81ecacbfaee31782210",
        ),
    ];
    for (name, text, published) in cases {
        assert_eq!(type_hash(name, text).expect("hashes"), published, "{name}");
    }
}

#[test]
fn geometry_msgs_pose_stamped() {
    // [hpm] geometry_msgs/pose_stamped__description.c.
    let published = "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8";
    assert_eq!(hash_of::<viz::PoseStamped>(), published);
    // The same with ROS 1 style bare names (`Header`, `Pose`) as MCAP files often carry them.
    let bare = schema(&[
        ("", "Header header\nPose pose\n"),
        (
            "std_msgs/Header",
            "builtin_interfaces/Time stamp\nstring frame_id\n",
        ),
        ("builtin_interfaces/Time", "int32 sec\nuint32 nanosec\n"),
        (
            "geometry_msgs/Pose",
            "Point position\nQuaternion orientation\n",
        ),
        ("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z\n"),
        (
            "geometry_msgs/Quaternion",
            "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
        ),
    ]);
    assert_eq!(
        type_hash("geometry_msgs/msg/PoseStamped", &bare).expect("hashes"),
        published
    );
}

#[test]
fn tf2_msgs_tf_message() {
    // [dependents] tf2_msgs__msg__TFMessage__EXPECTED_HASH; also the type hash in rmw_zenoh
    // liveliness tokens of /tf that public rmw_zenoh-compatible projects publish.
    let published = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087";
    assert_eq!(hash_of::<viz::TFMessage>(), published);
}

#[test]
fn the_parts_of_our_viz_types() {
    // [hpm] transform_stamped__description.c (its own hash and its EXPECTED_HASHes) and
    // pose_stamped__description.c; Path: [dependents] nav_msgs__msg__Path__EXPECTED_HASH.
    let cases = [
        (
            hash_of::<viz::TransformStamped>(),
            "RIHS01_0a241f87d04668d94099cbb5ba11691d5ad32c2f29682e4eb5653424bd275206",
        ),
        (
            hash_of::<viz::Transform>(),
            "RIHS01_beb83fbe698636351461f6f35d1abb20010c43d55374d81bd041f1ba2581fddc",
        ),
        (
            hash_of::<viz::Vector3>(),
            "RIHS01_cc12fe83e4c02719f1ce8070bfd14aecd40f75a96696a67a2a1f37f7dbb0765d",
        ),
        (
            hash_of::<viz::Quaternion>(),
            "RIHS01_8a765f66778c8ff7c8ab94afcc590a2ed5325a1d9a076ffff38fbce36f458684",
        ),
        (
            hash_of::<viz::Header>(),
            "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01",
        ),
        (
            hash_of::<viz::Time>(),
            "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197",
        ),
        (
            hash_of::<viz::Pose>(),
            "RIHS01_d501954e9476cea2996984e812054b68026ae0bfae789d9a10b23daf35cc90fa",
        ),
        (
            hash_of::<viz::Point>(),
            "RIHS01_6963084842a9b04494d6b2941d11444708d892da2f4b09843b9c43f42a7f6881",
        ),
        (
            hash_of::<viz::Path>(),
            "RIHS01_1957a5bb3cee5da65c4e52e52b65a93df227efce4c20f8458b36e73066ca334b",
        ),
    ];
    for (computed, published) in cases {
        assert_eq!(computed, published);
    }
}

#[test]
fn fixed_arrays_and_sequences_of_nested_types() {
    // [hpm] pose_with_covariance_stamped__description.c (float64[36] covariance).
    let pose = schema(&[
        ("", "Pose pose\nfloat64[36] covariance\n"),
        (
            "geometry_msgs/Pose",
            "Point position\nQuaternion orientation\n",
        ),
        ("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z\n"),
        (
            "geometry_msgs/Quaternion",
            "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
        ),
    ]);
    let with_covariance = type_hash("geometry_msgs/msg/PoseWithCovariance", &pose).expect("hashes");
    assert_eq!(
        with_covariance,
        "RIHS01_9a7c0fd234b7f45c6098745ecccd773ca1085670e64107135397aee31c02e1bb"
    );
    let stamped =
        pose.replacen(
            "Pose pose\nfloat64[36] covariance\n",
            "std_msgs/Header header\nPoseWithCovariance pose\n",
            1,
        ) + &format!(
        "\n{SEPARATOR}\nMSG: geometry_msgs/PoseWithCovariance\nPose pose\nfloat64[36] covariance\n"
    ) + &format!(
            "{SEPARATOR}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
        ) + &format!("{SEPARATOR}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n");
    assert_eq!(
        type_hash("geometry_msgs/msg/PoseWithCovarianceStamped", &stamped).expect("hashes"),
        "RIHS01_26432f9803e43727d3c8f668d1fdb3c630f548af631e2f4e31382371bfea3b6e"
    );
    // [hpm] std_msgs float64_multi_array__description.c: unbounded sequences, bare names
    // resolved within std_msgs.
    let multi = schema(&[
        ("", "MultiArrayLayout  layout        # specification of data layout\nfloat64[]         data          # array of data\n"),
        ("std_msgs/MultiArrayLayout", "MultiArrayDimension[] dim # Array of dimension properties\nuint32 data_offset        # padding elements at front of data\n"),
        ("std_msgs/MultiArrayDimension", "string label   # label of given dimension\nuint32 size    # size of given dimension (in type units)\nuint32 stride  # stride of given dimension\n"),
    ]);
    assert_eq!(
        type_hash("std_msgs/msg/Float64MultiArray", &multi).expect("hashes"),
        "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f"
    );
}
