//! Every schema parses as an MCAP `ros2msg` definition and describes its struct exactly.
//!
//! The check: a small serde serializer records the shape of a sample value (for each struct,
//! its fields in order with the ROS type each serializes as), and every section of the schema
//! (main definition and each `MSG:` dependency) must list exactly those fields, in that order,
//! with those types. Since CDR is positional, this is what keeps the bytes and the schema in
//! agreement.

use flatflow_msgs::viz::{self, RosMessage};
use flatflow_msgs::*;
use serde::ser::{self, Impossible};
use serde::Serialize;
use std::cell::RefCell;
use std::collections::BTreeMap;

const SEPARATOR: &str =
    "================================================================================";

/// One section of a `ros2msg` schema.
#[derive(Debug)]
struct Section {
    /// `pkg/Type`, or `None` for the main definition.
    name: Option<String>,
    fields: Vec<Field>,
}

const PRIMITIVES: [&str; 17] = [
    "bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
    "uint64", "float32", "float64", "string", "wstring", "duration", "time",
];

/// Splits a schema into its sections, checking the separator and `MSG:` lines.
fn sections(schema: &str) -> Vec<Section> {
    let mut out = vec![Section {
        name: None,
        fields: Vec::new(),
    }];
    let mut lines = schema.lines();
    while let Some(line) = lines.next() {
        if line.starts_with("===") {
            assert_eq!(line, SEPARATOR, "separator must be exactly 80 '='");
            let msg = lines.next().expect("a MSG: line after the separator");
            let name = msg.strip_prefix("MSG: ").expect("MSG: pkg/Type");
            assert_eq!(name.split('/').count(), 2, "MSG: {name} is not pkg/Type");
            out.push(Section {
                name: Some(name.to_owned()),
                fields: Vec::new(),
            });
            continue;
        }
        if let Some(field) = parse_field(line) {
            out.last_mut()
                .expect("at least the main section")
                .fields
                .push(field);
        }
    }
    out
}

/// A field line `type name [default]`; `None` for comments, blank lines and constants.
fn parse_field(line: &str) -> Option<Field> {
    let line = line.split('#').next().unwrap_or("").trim();
    if line.is_empty() {
        return None;
    }
    let mut words = line.split_whitespace();
    let ty = words.next().expect("a type");
    let name = words
        .next()
        .unwrap_or_else(|| panic!("`{line}` has no field name"));
    if name.contains('=') || words.clone().next().is_some_and(|w| w.starts_with('=')) {
        return None; // a constant
    }
    assert!(words.count() <= 1, "`{line}`: too many words");
    let lower = |c: char| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_';
    assert!(
        name.chars().all(lower),
        "`{name}` is not a snake_case field name"
    );
    check_type(ty);
    Some(Field {
        ty: ty.to_owned(),
        name: name.to_owned(),
    })
}

/// A type is a primitive or `pkg/Type`, optionally followed by `[]`, `[N]` or `[<=N]`.
fn check_type(ty: &str) {
    let base = ty.split('[').next().unwrap_or(ty);
    if let Some(array) = ty.strip_prefix(base) {
        let inner = array.strip_prefix('[').and_then(|a| a.strip_suffix(']'));
        let ok = array.is_empty()
            || inner.is_some_and(|n| {
                n.trim_start_matches("<=")
                    .chars()
                    .all(|c| c.is_ascii_digit())
            });
        assert!(ok, "bad array suffix in `{ty}`");
    }
    let is_complex = base.split('/').count() == 2 && !base.starts_with('/') && !base.ends_with('/');
    assert!(
        PRIMITIVES.contains(&base) || is_complex,
        "unknown type `{ty}`"
    );
}

/// The element type name of a field type: `pkg/Type[3]` -> `Type`, `float64` -> `float64`.
fn strip_package(ty: &str) -> String {
    ty.rsplit_once('/').map_or(ty, |(_, t)| t).to_owned()
}

/// Checks `schema` against the shape of `sample`, whose type is named `type_name`.
fn check_schema<T: Serialize>(type_name: &str, schema: &str, sample: &T) {
    let (root, shapes) = shape_of(sample);
    let parsed = sections(schema);
    assert_eq!(root, type_name.rsplit('/').next().unwrap_or(type_name));
    let mut defined = BTreeMap::new();
    for section in &parsed {
        let short = section.name.as_deref().map_or(root.clone(), strip_package);
        let expected = shapes
            .get(&short)
            .unwrap_or_else(|| panic!("{type_name}: {short} unused"));
        let found: Vec<Field> = section
            .fields
            .iter()
            .map(|f| Field {
                ty: strip_package(&f.ty),
                name: f.name.clone(),
            })
            .collect();
        assert_eq!(&found, expected, "{type_name}: fields of section {short}");
        assert!(
            defined.insert(short, section).is_none(),
            "{type_name}: duplicate section"
        );
    }
    check_references(type_name, &parsed, &shapes);
}

/// Every complex type used is defined by a `MSG:` section with that exact name.
fn check_references(type_name: &str, parsed: &[Section], shapes: &Shapes) {
    let names: Vec<&str> = parsed.iter().filter_map(|s| s.name.as_deref()).collect();
    for field in parsed.iter().flat_map(|s| &s.fields) {
        let base = field.ty.split('[').next().unwrap_or(&field.ty);
        if base.contains('/') {
            assert!(
                names.contains(&base),
                "{type_name}: `{base}` has no MSG: section"
            );
        }
    }
    assert_eq!(
        names.len() + 1,
        shapes.len(),
        "{type_name}: sections vs structs"
    );
}

fn check_message<M: Message>(sample: M) {
    assert!(M::TYPE_NAME.starts_with("flatflow_msgs/msg/"));
    check_schema(M::TYPE_NAME, M::SCHEMA, &sample);
}

fn check_ros<M: RosMessage>(sample: M) {
    let (pkg, rest) = M::TYPE_NAME.split_once("/msg/").expect("pkg/msg/Type");
    assert!(!pkg.is_empty() && !rest.contains('/'), "{}", M::TYPE_NAME);
    check_schema(M::TYPE_NAME, M::SCHEMA, &sample);
}

#[test]
fn pipeline_schemas_match_their_structs() {
    check_message(Measurement::default());
    check_message(TrueState::default());
    check_message(FlatState::default());
    check_message(ReferenceWindow::default());
    check_message(Command::default());
    check_message(ControllerDiag::default());
    check_message(Timing::default());
    check_message(Clock::default());
}

#[test]
fn every_topic_has_a_checked_schema() {
    for info in topics::ALL {
        assert!(
            info.schema
                .lines()
                .any(|l| l == "flatflow_msgs/SeqStamp header"),
            "{}",
            info.name
        );
        assert_eq!(
            sections(info.schema)[1].name.as_deref(),
            Some("flatflow_msgs/SeqStamp")
        );
        assert!(topics::info(info.name).is_some());
    }
}

fn sample_path() -> viz::Path {
    viz::path("world", 5, &[(1, [0.0, 1.0, 2.0])])
}

fn sample_tf() -> viz::TFMessage {
    viz::tf_from_true_state(&TrueState::default())
}

#[test]
fn viz_schemas_match_their_structs() {
    check_ros(viz::Time::from_ns(3));
    check_ros(viz::Header::new("world", 3));
    check_ros(viz::Vector3::default());
    check_ros(viz::Quaternion::IDENTITY);
    check_ros(viz::Transform::default());
    check_ros(sample_tf().transforms[0].clone());
    check_ros(viz::Point::default());
    check_ros(viz::Pose::default());
    check_ros(sample_path().poses[0].clone());
    check_ros(sample_tf());
    check_ros(sample_path());
}

#[test]
fn viz_type_names_are_the_ros_ones() {
    assert_eq!(viz::TFMessage::TYPE_NAME, "tf2_msgs/msg/TFMessage");
    assert_eq!(viz::Path::TYPE_NAME, "nav_msgs/msg/Path");
    assert_eq!(viz::Time::TYPE_NAME, "builtin_interfaces/msg/Time");
    assert_eq!(viz::Header::TYPE_NAME, "std_msgs/msg/Header");
    assert_eq!(
        viz::TransformStamped::TYPE_NAME,
        "geometry_msgs/msg/TransformStamped"
    );
    assert!(viz::Quaternion::SCHEMA.contains("float64 w 1"));
}

#[test]
fn viz_messages_round_trip_through_cdr() {
    let tf = sample_tf();
    let back: viz::TFMessage = decode_any(&encode(&tf), viz::TFMessage::TYPE_NAME).expect("tf");
    assert_eq!(back, tf);
    let path = sample_path();
    let back: viz::Path = decode_any(&encode(&path), viz::Path::TYPE_NAME).expect("path");
    assert_eq!(back, path);
}

#[test]
fn tf_message_matches_golden_bytes() {
    let mut tf = sample_tf();
    tf.transforms[0].header = viz::Header::new("w", 1_000_000_002);
    tf.transforms[0].child_frame_id = "b".into();
    let mut expected = vec![0x00, 0x01, 0x00, 0x00]; // CDR_LE
    expected.extend([1, 0, 0, 0]); // transforms: sequence of 1                     @0
    expected.extend([1, 0, 0, 0, 2, 0, 0, 0]); // header.stamp: sec 1, nanosec 2    @4
    expected.extend([2, 0, 0, 0, b'w', 0]); // frame_id "w": length 2 with NUL      @12
    expected.extend([0, 0, 2, 0, 0, 0, b'b', 0]); // pad to 20, child_frame_id "b"  @18
    expected.extend([0; 6]); // pad to 32 for the float64s                          @26
    expected.extend([0; 48]); // translation 0, rotation x y z 0                    @32
    expected.extend([0, 0, 0, 0, 0, 0, 0xf0, 0x3f]); // rotation.w = 1.0            @80
    assert_eq!(encode(&tf), expected);
}

#[test]
fn schema_parser_rejects_what_it_should() {
    assert!(std::panic::catch_unwind(|| sections("float64 x\n=====\nMSG: a/B\n")).is_err());
    assert!(std::panic::catch_unwind(|| sections(&format!("a/B b\n{SEPARATOR}\nB\n"))).is_err());
    assert!(std::panic::catch_unwind(|| parse_field("floaty x")).is_err());
    assert!(std::panic::catch_unwind(|| parse_field("float64 X")).is_err());
    assert!(parse_field("uint8 MODE_HOVER=2").is_none());
    assert!(parse_field("  # comment").is_none());
    let f = parse_field("float64 w 1 # default").expect("a field");
    assert_eq!((f.ty.as_str(), f.name.as_str()), ("float64", "w"));
}

/// A field of a struct or a schema section: ROS type and name.
#[derive(Debug, Clone, PartialEq)]
struct Field {
    ty: String,
    name: String,
}

/// The fields of every struct met while serializing a value, by struct name.
type Shapes = BTreeMap<String, Vec<Field>>;

/// Serializes `value` with [`ShapeRecorder`]: the ROS type of the value and every struct's shape.
fn shape_of<T: Serialize>(value: &T) -> (String, Shapes) {
    let shapes = RefCell::new(Shapes::new());
    let root = value
        .serialize(ShapeRecorder(&shapes))
        .expect("a value made of structs, arrays and primitives");
    (root, shapes.into_inner())
}

#[derive(Debug)]
struct ShapeError(String);

impl std::fmt::Display for ShapeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ShapeError {}

impl ser::Error for ShapeError {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        Self(msg.to_string())
    }
}

/// A serde serializer that returns the ROS type a value serializes as (`float64`, `uint8[3]`,
/// `Time`, `PoseStamped[]`) and records the fields of each struct it meets.
#[derive(Clone, Copy)]
struct ShapeRecorder<'a>(&'a RefCell<Shapes>);

type Unsupported = Impossible<String, ShapeError>;

fn unsupported<T>(what: &str) -> Result<T, ShapeError> {
    Err(ShapeError(format!(
        "{what} has no ROS 2 msg equivalent here"
    )))
}

macro_rules! primitives {
    ($($method:ident: $ty:ty => $ros:literal),* $(,)?) => {
        $(fn $method(self, _: $ty) -> Result<String, ShapeError> {
            Ok($ros.to_owned())
        })*
    };
}

impl<'a> ser::Serializer for ShapeRecorder<'a> {
    type Ok = String;
    type Error = ShapeError;
    type SerializeSeq = Elements<'a>;
    type SerializeTuple = Elements<'a>;
    type SerializeTupleStruct = Unsupported;
    type SerializeTupleVariant = Unsupported;
    type SerializeMap = Unsupported;
    type SerializeStruct = StructFields<'a>;
    type SerializeStructVariant = Unsupported;

    primitives! {
        serialize_bool: bool => "bool",
        serialize_i8: i8 => "int8",
        serialize_i16: i16 => "int16",
        serialize_i32: i32 => "int32",
        serialize_i64: i64 => "int64",
        serialize_u8: u8 => "uint8",
        serialize_u16: u16 => "uint16",
        serialize_u32: u32 => "uint32",
        serialize_u64: u64 => "uint64",
        serialize_f32: f32 => "float32",
        serialize_f64: f64 => "float64",
        serialize_char: char => "char",
        serialize_str: &str => "string",
        serialize_bytes: &[u8] => "uint8[]",
    }

    fn serialize_none(self) -> Result<String, ShapeError> {
        unsupported("Option")
    }
    fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<String, ShapeError> {
        unsupported("Option")
    }
    fn serialize_unit(self) -> Result<String, ShapeError> {
        unsupported("()")
    }
    fn serialize_unit_struct(self, name: &'static str) -> Result<String, ShapeError> {
        unsupported(name)
    }
    fn serialize_unit_variant(
        self,
        name: &'static str,
        _: u32,
        _: &'static str,
    ) -> Result<String, ShapeError> {
        unsupported(name)
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        value: &T,
    ) -> Result<String, ShapeError> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        name: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<String, ShapeError> {
        unsupported(name)
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Elements<'a>, ShapeError> {
        Ok(Elements {
            recorder: self,
            fixed_len: None,
            types: Vec::new(),
        })
    }
    fn serialize_tuple(self, len: usize) -> Result<Elements<'a>, ShapeError> {
        Ok(Elements {
            recorder: self,
            fixed_len: Some(len),
            types: Vec::new(),
        })
    }
    fn serialize_tuple_struct(
        self,
        name: &'static str,
        _: usize,
    ) -> Result<Unsupported, ShapeError> {
        unsupported(name)
    }
    fn serialize_tuple_variant(
        self,
        name: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Unsupported, ShapeError> {
        unsupported(name)
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Unsupported, ShapeError> {
        unsupported("map")
    }
    fn serialize_struct(
        self,
        name: &'static str,
        _: usize,
    ) -> Result<StructFields<'a>, ShapeError> {
        Ok(StructFields {
            recorder: self,
            name,
            fields: Vec::new(),
        })
    }
    fn serialize_struct_variant(
        self,
        name: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Unsupported, ShapeError> {
        unsupported(name)
    }
}

/// Elements of an array (`fixed_len`) or a sequence; all must have the same type.
struct Elements<'a> {
    recorder: ShapeRecorder<'a>,
    fixed_len: Option<usize>,
    types: Vec<String>,
}

impl Elements<'_> {
    fn push<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<(), ShapeError> {
        self.types.push(value.serialize(self.recorder)?);
        Ok(())
    }

    fn finish(self) -> Result<String, ShapeError> {
        let first = self
            .types
            .first()
            .ok_or_else(|| ShapeError("empty array: no element type".into()))?;
        if self.types.iter().any(|t| t != first) {
            return Err(ShapeError(format!("mixed element types {:?}", self.types)));
        }
        Ok(match self.fixed_len {
            Some(n) => format!("{first}[{n}]"),
            None => format!("{first}[]"),
        })
    }
}

impl ser::SerializeSeq for Elements<'_> {
    type Ok = String;
    type Error = ShapeError;
    fn serialize_element<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<(), ShapeError> {
        self.push(value)
    }
    fn end(self) -> Result<String, ShapeError> {
        self.finish()
    }
}

impl ser::SerializeTuple for Elements<'_> {
    type Ok = String;
    type Error = ShapeError;
    fn serialize_element<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<(), ShapeError> {
        self.push(value)
    }
    fn end(self) -> Result<String, ShapeError> {
        self.finish()
    }
}

/// Fields of a struct, recorded under the struct's name when it ends.
struct StructFields<'a> {
    recorder: ShapeRecorder<'a>,
    name: &'static str,
    fields: Vec<Field>,
}

impl ser::SerializeStruct for StructFields<'_> {
    type Ok = String;
    type Error = ShapeError;
    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), ShapeError> {
        let ty = value.serialize(self.recorder)?;
        self.fields.push(Field {
            ty,
            name: key.to_owned(),
        });
        Ok(())
    }
    fn end(self) -> Result<String, ShapeError> {
        let mut shapes = self.recorder.0.borrow_mut();
        if let Some(previous) = shapes.insert(self.name.to_owned(), self.fields.clone()) {
            assert_eq!(previous, self.fields, "struct {} changed shape", self.name);
        }
        Ok(self.name.to_owned())
    }
}

#[test]
fn a_mismatched_schema_is_caught() {
    let command = |schema: String| {
        std::panic::catch_unwind(|| check_schema(Command::TYPE_NAME, &schema, &Command::default()))
            .is_err()
    };
    let clock = |schema: String| {
        std::panic::catch_unwind(|| check_schema(Clock::TYPE_NAME, &schema, &Clock::default()))
            .is_err()
    };
    let swapped = Command::SCHEMA.replace(
        "float64 phi_cmd_rad\nfloat64 theta_cmd_rad",
        "float64 theta_cmd_rad\nfloat64 phi_cmd_rad",
    );
    assert_ne!(swapped, Command::SCHEMA);
    assert!(command(swapped), "swapped fields");
    assert!(command(Clock::SCHEMA.to_owned()), "another type's schema");
    assert!(
        clock(Clock::SCHEMA.replace("uint8 phase", "uint32 phase")),
        "wrong type"
    );
    let main_only = Clock::SCHEMA
        .split(SEPARATOR)
        .next()
        .unwrap_or("")
        .to_owned();
    assert!(clock(main_only), "missing dependency");
    assert!(!clock(Clock::SCHEMA.to_owned()), "the right schema passes");
}

/// `topics::visit` knows every topic of `topics::ALL`, with its type, and nothing else.
#[test]
fn visit_maps_every_topic_to_its_type() {
    struct TypeName;
    impl flatflow_msgs::topics::Visit for TypeName {
        type Out = &'static str;
        fn visit<M: flatflow_msgs::Message>(self, _: flatflow_msgs::Topic<M>) -> Self::Out {
            M::TYPE_NAME
        }
    }
    for info in flatflow_msgs::topics::ALL {
        assert_eq!(
            flatflow_msgs::topics::visit(info.name, TypeName),
            Some(info.type_name),
            "{}",
            info.name
        );
    }
    assert_eq!(
        flatflow_msgs::topics::visit("/no/such/topic", TypeName),
        None
    );
}
