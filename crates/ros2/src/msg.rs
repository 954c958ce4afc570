//! ROS 2 `.msg` definitions and `ros2msg` schemas, parsed as rosidl_adapter parses them.
//!
//! A line is a field (`type name [default]`), a constant (`type NAME=value`), a comment (from
//! `#` to the end of the line) or blank. Types are the primitives, `string`/`wstring` with an
//! optional `<=N` bound, and nested types (`pkg/Name`, `pkg/msg/Name`, or a bare `Name`),
//! each optionally an array: `[N]` fixed, `[<=N]` bounded, `[]` unbounded. A bare name means
//! the type of that name in the same package if the schema defines one there, else
//! `std_msgs/Header` for `Header` (as ROS 1 and the MCAP tools read it), else the same package.

use crate::Ros2Error;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt;

/// A message type's name: package and message (`pkg/msg/Name` in full).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct TypeName {
    /// The package, e.g. `geometry_msgs`.
    pub package: String,
    /// The message, e.g. `PoseStamped`.
    pub name: String,
}

impl TypeName {
    /// `package/name`, both checked against rosidl's naming rules.
    pub fn new(package: &str, name: &str) -> Result<Self, Ros2Error> {
        let full = format!("{package}/{name}");
        let bad = |reason: &str| Ros2Error::TypeName {
            name: full.clone(),
            reason: reason.to_owned(),
        };
        if !is_package_name(package) {
            return Err(bad(
                "the package must be lower case, digits and single underscores",
            ));
        }
        if !is_message_name(name) {
            return Err(bad("the message must be CamelCase letters and digits"));
        }
        Ok(Self {
            package: package.to_owned(),
            name: name.to_owned(),
        })
    }

    /// Parses `pkg/Name` or `pkg/msg/Name`.
    pub fn parse(text: &str) -> Result<Self, Ros2Error> {
        match text.split('/').collect::<Vec<_>>()[..] {
            [package, name] | [package, "msg", name] => Self::new(package, name),
            _ => Err(Ros2Error::TypeName {
                name: text.to_owned(),
                reason: "expected pkg/Name or pkg/msg/Name".to_owned(),
            }),
        }
    }
}

impl fmt::Display for TypeName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/msg/{}", self.package, self.name)
    }
}

/// A primitive type of `.msg`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[allow(missing_docs)]
pub enum Primitive {
    Bool,
    Byte,
    Char,
    Float32,
    Float64,
    Int8,
    Uint8,
    Int16,
    Uint16,
    Int32,
    Uint32,
    Int64,
    Uint64,
}

impl Primitive {
    /// The primitive called `name` in `.msg`.
    pub fn from_name(name: &str) -> Option<Self> {
        use Primitive::*;
        Some(match name {
            "bool" => Bool,
            "byte" => Byte,
            "char" => Char,
            "float32" => Float32,
            "float64" => Float64,
            "int8" => Int8,
            "uint8" => Uint8,
            "int16" => Int16,
            "uint16" => Uint16,
            "int32" => Int32,
            "uint32" => Uint32,
            "int64" => Int64,
            "uint64" => Uint64,
            _ => return None,
        })
    }
}

/// A field's type without its array part.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BaseType {
    /// A number, `bool`, `byte` or `char`.
    Primitive(Primitive),
    /// `string`, or `string<=N` with its bound.
    String(Option<u64>),
    /// `wstring`, or `wstring<=N` with its bound.
    WString(Option<u64>),
    /// Another message type.
    Nested(TypeName),
}

/// Whether and how a field is an array.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArrayKind {
    /// One value.
    Single,
    /// `[N]`: exactly N values.
    Fixed(u64),
    /// `[<=N]`: up to N values.
    Bounded(u64),
    /// `[]`: any number of values.
    Unbounded,
}

/// A field's type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldType {
    /// The element type.
    pub base: BaseType,
    /// Whether it is an array, and of which kind.
    pub array: ArrayKind,
}

/// One field of a message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    /// Its name.
    pub name: String,
    /// Its type.
    pub ty: FieldType,
    /// Its default value as written, if any.
    pub default: Option<String>,
}

/// A constant of a message (`type NAME=value`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Constant {
    /// Its name.
    pub name: String,
    /// Its type: a primitive or a string.
    pub ty: BaseType,
    /// Its value as written.
    pub value: String,
}

/// One message definition.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MessageSpec {
    /// The type it defines.
    pub type_name: TypeName,
    /// Its fields, in order.
    pub fields: Vec<Field>,
    /// Its constants, in order.
    pub constants: Vec<Constant>,
}

impl MessageSpec {
    /// The nested types its fields refer to, with the field of each.
    pub fn references(&self) -> impl Iterator<Item = (&Field, &TypeName)> {
        self.fields.iter().filter_map(|f| match &f.ty.base {
            BaseType::Nested(t) => Some((f, t)),
            _ => None,
        })
    }
}

/// A type and every definition it depends on: a parsed `ros2msg` schema, built by
/// [`parse_schema`] (so it holds its root and every type its fields refer to).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Schema {
    root: TypeName,
    types: BTreeMap<TypeName, MessageSpec>,
}

impl Schema {
    /// The type the schema is for.
    pub fn root(&self) -> &TypeName {
        &self.root
    }

    /// The root type's definition.
    pub fn root_spec(&self) -> &MessageSpec {
        // `parse_schema` only builds schemas holding their root.
        &self.types[&self.root]
    }

    /// Every definition in it (the root's too), by type.
    pub fn types(&self) -> &BTreeMap<TypeName, MessageSpec> {
        &self.types
    }
}

/// Parses the `.msg` text of `type_name` on its own: bare names resolve to the same package
/// (`Header` to `std_msgs/Header`), and the types it refers to are not checked.
pub fn parse_msg(type_name: &TypeName, text: &str) -> Result<MessageSpec, Ros2Error> {
    parse_definition(type_name, text, &BTreeSet::new())
}

/// The line of 80 `=` that separates the definitions of a `ros2msg` schema.
pub const SEPARATOR: &str =
    "================================================================================";

/// Parses a `ros2msg` schema: the definition of `type_name` (`pkg/msg/Name` or `pkg/Name`),
/// then each dependency after a line of `=` and `MSG: pkg/Type`. Every type a field refers to
/// must be defined in it.
pub fn parse_schema(type_name: &str, text: &str) -> Result<Schema, Ros2Error> {
    let root = TypeName::parse(type_name)?;
    let sections = schema_sections(&root, text)?;
    let known: BTreeSet<TypeName> = sections.iter().map(|(t, _)| t.clone()).collect();
    if known.len() != sections.len() {
        let mut seen = BTreeSet::new();
        let twice = sections.iter().find(|(t, _)| !seen.insert(t));
        return Err(Ros2Error::DuplicateType(
            twice.map_or(String::new(), |(t, _)| t.to_string()),
        ));
    }
    let mut types = BTreeMap::new();
    for (name, body) in &sections {
        types.insert(name.clone(), parse_definition(name, body, &known)?);
    }
    Schema::new(root, types)
}

impl Schema {
    /// A schema of `root` from definitions: fails if the root or a type a field refers to is
    /// not among them.
    pub fn new(root: TypeName, types: BTreeMap<TypeName, MessageSpec>) -> Result<Self, Ros2Error> {
        let bad = |reason: String| Ros2Error::Schema {
            type_name: root.to_string(),
            reason,
        };
        if !types.contains_key(&root) {
            return Err(bad("it does not define the type itself".to_owned()));
        }
        if let Some((key, spec)) = types.iter().find(|(k, s)| **k != s.type_name) {
            return Err(bad(format!(
                "{key} is filed under the definition of {}",
                spec.type_name
            )));
        }
        let schema = Schema { root, types };
        check_references(&schema)?;
        Ok(schema)
    }
}

/// Splits a `ros2msg` schema of `root` into its definitions: (type, text) for each, the root's
/// first, without the newline that joins a definition to the next separator line.
pub fn schema_sections<'a>(
    root: &TypeName,
    text: &'a str,
) -> Result<Vec<(TypeName, &'a str)>, Ros2Error> {
    let mut sections = Vec::new();
    let mut name = root.clone();
    let mut rest = text;
    loop {
        let Some((body, after)) = split_at_separator(rest) else {
            sections.push((name, rest));
            return Ok(sections);
        };
        sections.push((name, body.strip_suffix('\n').unwrap_or(body)));
        let (header, next) = after.split_once('\n').unwrap_or((after, ""));
        name = section_type(root, header)?;
        rest = next;
    }
}

/// The text before the first separator line and the text after it.
fn split_at_separator(text: &str) -> Option<(&str, &str)> {
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        let bare = line.trim_end();
        if !bare.is_empty() && bare.bytes().all(|b| b == b'=') {
            return Some((&text[..offset], &text[offset + line.len()..]));
        }
        offset += line.len();
    }
    None
}

/// The type named by a section's `MSG: pkg/Type` line.
fn section_type(root: &TypeName, header: &str) -> Result<TypeName, Ros2Error> {
    let name = header.trim().strip_prefix("MSG:").map(str::trim);
    let name = name.ok_or_else(|| Ros2Error::Schema {
        type_name: root.to_string(),
        reason: format!("expected `MSG: pkg/Type` after a separator line, found {header:?}"),
    })?;
    TypeName::parse(name)
}

/// Checks that every nested type of every definition is in the schema.
fn check_references(schema: &Schema) -> Result<(), Ros2Error> {
    for spec in schema.types.values() {
        if let Some((field, missing)) = spec
            .references()
            .find(|(_, t)| !schema.types.contains_key(t))
        {
            return Err(Ros2Error::UnknownType {
                type_name: spec.type_name.to_string(),
                field: field.name.clone(),
                missing: missing.to_string(),
            });
        }
    }
    Ok(())
}

/// What one line of a definition holds.
enum Line {
    Field(Field),
    Constant(Constant),
}

/// Parses one definition; `known` is every type defined with it, for bare names.
pub fn parse_definition(
    type_name: &TypeName,
    text: &str,
    known: &BTreeSet<TypeName>,
) -> Result<MessageSpec, Ros2Error> {
    let mut spec = MessageSpec {
        type_name: type_name.clone(),
        fields: Vec::new(),
        constants: Vec::new(),
    };
    for (index, raw) in text.lines().enumerate() {
        let error = |reason: String| Ros2Error::Parse {
            type_name: type_name.to_string(),
            line: index + 1,
            reason,
        };
        match parse_line(&type_name.package, raw, known).map_err(error)? {
            Some(Line::Field(f)) => spec.fields.push(f),
            Some(Line::Constant(c)) => spec.constants.push(c),
            None => {}
        }
    }
    check_unique(&spec).map_err(|reason| Ros2Error::Schema {
        type_name: type_name.to_string(),
        reason,
    })?;
    Ok(spec)
}

/// Fails if two fields or two constants share a name.
fn check_unique(spec: &MessageSpec) -> Result<(), String> {
    let mut fields = BTreeSet::new();
    if let Some(f) = spec.fields.iter().find(|f| !fields.insert(&f.name)) {
        return Err(format!("two fields are called `{}`", f.name));
    }
    let mut constants = BTreeSet::new();
    match spec.constants.iter().find(|c| !constants.insert(&c.name)) {
        Some(c) => Err(format!("two constants are called `{}`", c.name)),
        None => Ok(()),
    }
}

/// Parses one line: `None` for a blank or comment line.
fn parse_line(
    package: &str,
    raw: &str,
    known: &BTreeSet<TypeName>,
) -> Result<Option<Line>, String> {
    // As rosidl: tabs are spaces, and a comment runs from the first `#` to the end.
    let line = raw.replace('\t', " ");
    let line = line.split('#').next().unwrap_or("").trim();
    if line.is_empty() {
        return Ok(None);
    }
    if line.starts_with('@') {
        return Err(format!("annotations are not supported: {line:?}"));
    }
    let (type_text, rest) = line.split_once(' ').unwrap_or((line, ""));
    let rest = rest.trim_start();
    if rest.is_empty() {
        return Err(format!("expected `type name`, found {line:?}"));
    }
    let ty = parse_type(package, type_text, known)?;
    match rest.split_once('=') {
        Some((name, value)) => {
            parse_constant(ty, name.trim_end(), value.trim_start()).map(|c| Some(Line::Constant(c)))
        }
        None => parse_field(ty, rest).map(|f| Some(Line::Field(f))),
    }
}

/// A field from its type and the text after the type (`name [default]`).
fn parse_field(ty: FieldType, rest: &str) -> Result<Field, String> {
    let (name, default) = rest.split_once(' ').unwrap_or((rest, ""));
    if !is_field_name(name) {
        return Err(format!(
            "`{name}` is not a valid field name (lower case, digits, single underscores)"
        ));
    }
    let default = Some(default.trim())
        .filter(|d| !d.is_empty())
        .map(str::to_owned);
    Ok(Field {
        name: name.to_owned(),
        ty,
        default,
    })
}

/// A constant from its type, name and value.
fn parse_constant(ty: FieldType, name: &str, value: &str) -> Result<Constant, String> {
    // As rosidl: no arrays, nested types or bounded strings.
    let scalar = matches!(
        ty.base,
        BaseType::Primitive(_) | BaseType::String(None) | BaseType::WString(None)
    );
    if ty.array != ArrayKind::Single || !scalar {
        return Err(format!(
            "constant `{name}` must have a primitive or string type"
        ));
    }
    if !is_constant_name(name) {
        return Err(format!(
            "`{name}` is not a valid constant name (upper case, digits, underscores)"
        ));
    }
    if value.is_empty() {
        return Err(format!("constant `{name}` has no value"));
    }
    Ok(Constant {
        name: name.to_owned(),
        ty: ty.base,
        value: value.to_owned(),
    })
}

/// Parses a type: a base type and an optional array suffix.
fn parse_type(package: &str, text: &str, known: &BTreeSet<TypeName>) -> Result<FieldType, String> {
    let (base, array) = match text.strip_suffix(']') {
        Some(open) => {
            let at = open
                .rfind('[')
                .ok_or_else(|| format!("`{text}` ends with ']' but has no '['"))?;
            (&open[..at], parse_array(&open[at + 1..], text)?)
        }
        None => (text, ArrayKind::Single),
    };
    Ok(FieldType {
        base: parse_base(package, base, known)?,
        array,
    })
}

/// The array kind of what is between the brackets.
fn parse_array(inner: &str, text: &str) -> Result<ArrayKind, String> {
    if inner.is_empty() {
        return Ok(ArrayKind::Unbounded);
    }
    let (bounded, digits) = match inner.strip_prefix("<=") {
        Some(digits) => (true, digits),
        None => (false, inner),
    };
    let size = parse_positive(digits)
        .ok_or_else(|| format!("the size of `{text}` must be an integer > 0"))?;
    Ok(if bounded {
        ArrayKind::Bounded(size)
    } else {
        ArrayKind::Fixed(size)
    })
}

/// A base type: a primitive, a (bounded) string or a nested type.
fn parse_base(package: &str, text: &str, known: &BTreeSet<TypeName>) -> Result<BaseType, String> {
    if let Some(p) = Primitive::from_name(text) {
        return Ok(BaseType::Primitive(p));
    }
    for (prefix, wide) in [("string", false), ("wstring", true)] {
        let bound = match text.strip_prefix(prefix) {
            Some("") => None,
            Some(rest) => match rest.strip_prefix("<=").and_then(parse_positive) {
                Some(n) => Some(n),
                None => continue,
            },
            None => continue,
        };
        return Ok(if wide {
            BaseType::WString(bound)
        } else {
            BaseType::String(bound)
        });
    }
    if matches!(text, "time" | "duration") {
        return Err(format!(
            "`{text}` is ROS 1 only: use builtin_interfaces/Time or Duration"
        ));
    }
    let nested = match text.contains('/') {
        true => TypeName::parse(text),
        false => resolve_bare(package, text, known),
    };
    nested.map(BaseType::Nested).map_err(|e| e.to_string())
}

/// What a bare type name means in `package`: see the module's documentation.
fn resolve_bare(
    package: &str,
    name: &str,
    known: &BTreeSet<TypeName>,
) -> Result<TypeName, Ros2Error> {
    let local = TypeName::new(package, name)?;
    if name == "Header" && package != "std_msgs" && !known.contains(&local) {
        return TypeName::new("std_msgs", "Header");
    }
    Ok(local)
}

/// A decimal integer above 0.
fn parse_positive(digits: &str) -> Option<u64> {
    let all_digits = !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit());
    all_digits
        .then(|| digits.parse().ok())
        .flatten()
        .filter(|&n| n > 0)
}

/// rosidl's package (and field) name rule: `[a-z][a-z0-9_]*`, no `__`, no trailing `_`.
fn is_package_name(name: &str) -> bool {
    let mut bytes = name.bytes();
    let first_ok = bytes.next().is_some_and(|b| b.is_ascii_lowercase());
    let rest_ok = bytes.all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_');
    first_ok && rest_ok && !name.contains("__") && !name.ends_with('_')
}

/// rosidl's field name rule (the package rule).
fn is_field_name(name: &str) -> bool {
    is_package_name(name)
}

/// rosidl's message name rule: `[A-Z][A-Za-z0-9]*`.
fn is_message_name(name: &str) -> bool {
    let mut bytes = name.bytes();
    bytes.next().is_some_and(|b| b.is_ascii_uppercase()) && bytes.all(|b| b.is_ascii_alphanumeric())
}

/// rosidl's constant name rule: `[A-Z]([A-Z0-9_]?[A-Z0-9]+)*`, i.e. upper case and digits
/// with single underscores, starting with a letter and not ending with `_`.
fn is_constant_name(name: &str) -> bool {
    let mut bytes = name.bytes();
    let first_ok = bytes.next().is_some_and(|b| b.is_ascii_uppercase());
    let rest_ok = bytes.all(|b| b.is_ascii_uppercase() || b.is_ascii_digit() || b == b'_');
    first_ok && rest_ok && !name.contains("__") && !name.ends_with('_')
}

#[cfg(test)]
mod tests {
    use super::*;

    fn name(text: &str) -> TypeName {
        TypeName::parse(text).expect("valid name")
    }

    fn field_types(spec: &MessageSpec) -> Vec<(&str, &FieldType)> {
        spec.fields
            .iter()
            .map(|f| (f.name.as_str(), &f.ty))
            .collect()
    }

    #[test]
    fn fields_constants_and_comments() {
        let text = "# file comment\n\nint32 A_B=-3 # the constant\nstring NAME = 'x'\n\
                    float64 x 0.5 # with default\n\tuint8[4] quad\n  # indented comment\n\
                    string<=8 short\nwstring[<=2] wide\nbool[] flags\n";
        let spec = parse_msg(&name("p/M"), text).expect("parses");
        assert_eq!(spec.constants.len(), 2);
        assert_eq!(spec.constants[0].value, "-3");
        assert_eq!(spec.constants[1].name, "NAME");
        let single = |base| FieldType {
            base,
            array: ArrayKind::Single,
        };
        let expected = [
            ("x", single(BaseType::Primitive(Primitive::Float64))),
            (
                "quad",
                FieldType {
                    base: BaseType::Primitive(Primitive::Uint8),
                    array: ArrayKind::Fixed(4),
                },
            ),
            ("short", single(BaseType::String(Some(8)))),
            (
                "wide",
                FieldType {
                    base: BaseType::WString(None),
                    array: ArrayKind::Bounded(2),
                },
            ),
            (
                "flags",
                FieldType {
                    base: BaseType::Primitive(Primitive::Bool),
                    array: ArrayKind::Unbounded,
                },
            ),
        ];
        let got = field_types(&spec);
        assert_eq!(
            got,
            expected.iter().map(|(n, t)| (*n, t)).collect::<Vec<_>>()
        );
        assert_eq!(spec.fields[0].default.as_deref(), Some("0.5"));
    }

    #[test]
    fn bare_names_resolve_in_the_package_then_header_to_std_msgs() {
        let spec = parse_msg(
            &name("geometry_msgs/PoseStamped"),
            "Header header\nPose pose\n",
        )
        .expect("parses");
        let refs: Vec<String> = spec.references().map(|(_, t)| t.to_string()).collect();
        assert_eq!(refs, ["std_msgs/msg/Header", "geometry_msgs/msg/Pose"]);
        let local = "Header h\n".to_owned() + "\n" + SEPARATOR + "\nMSG: p/Header\nint8 x\n";
        let schema = parse_schema("p/msg/M", &local).expect("parses");
        let refs: Vec<String> = schema
            .root_spec()
            .references()
            .map(|(_, t)| t.to_string())
            .collect();
        assert_eq!(refs, ["p/msg/Header"]);
    }

    #[test]
    fn a_schema_holds_its_dependencies() {
        let text = format!("q/Inner inner\n{SEPARATOR}\nMSG: q/Inner\nInner2 next\n{SEPARATOR}\nMSG: q/msg/Inner2\nint8 v\n");
        let schema = parse_schema("q/Outer", &text).expect("parses");
        assert_eq!(schema.root(), &name("q/Outer"));
        let names: Vec<String> = schema.types().keys().map(ToString::to_string).collect();
        assert_eq!(names, ["q/msg/Inner", "q/msg/Inner2", "q/msg/Outer"]);
    }

    #[test]
    fn bad_input_is_an_error_naming_the_line() {
        let cases = [
            ("int32\n", "line 1"),
            ("int32 x\nfoo_bar y\n", "line 2"),
            ("int32 Bad\n", "field name"),
            ("int32[0] x\n", "integer > 0"),
            ("int32[<=x] x\n", "integer > 0"),
            ("int32] x\n", "no '['"),
            ("int32[] LIST=1\n", "primitive or string"),
            ("int32 lower=1\n", "constant name"),
            ("time t\n", "ROS 1"),
            ("int32 x\nint32 x\n", "two fields"),
            ("@optional int32 x\n", "annotations"),
            ("a/b/c/D x\n", "pkg/Name"),
            ("stringy x\n", "CamelCase"),
            ("string<=4 S='a'\n", "primitive or string"),
        ];
        for (text, needle) in cases {
            let err = parse_msg(&name("p/M"), text).expect_err(text).to_string();
            assert!(err.contains(needle), "{text:?}: {err}");
        }
    }

    #[test]
    fn bad_schemas_are_errors() {
        let missing = parse_schema("p/M", "p/Other o\n").expect_err("undefined type");
        assert!(
            matches!(missing, Ros2Error::UnknownType { .. }),
            "{missing}"
        );
        let twice =
            format!("int8 a\n{SEPARATOR}\nMSG: p/N\nint8 b\n{SEPARATOR}\nMSG: p/N\nint8 c\n");
        assert!(matches!(
            parse_schema("p/M", &twice),
            Err(Ros2Error::DuplicateType(_))
        ));
        let no_header = format!("int8 a\n{SEPARATOR}\nint8 b\n");
        assert!(matches!(
            parse_schema("p/M", &no_header),
            Err(Ros2Error::Schema { .. })
        ));
        assert!(matches!(
            parse_schema("NotAType", "int8 a\n"),
            Err(Ros2Error::TypeName { .. })
        ));
    }

    #[test]
    fn names_follow_rosidl() {
        assert!(TypeName::parse("std_msgs/msg/String").is_ok());
        for bad in [
            "Std/String",
            "std__msgs/String",
            "std_/String",
            "std/string",
            "std/Str_ing",
            "/S",
        ] {
            assert!(TypeName::parse(bad).is_err(), "{bad}");
        }
        assert!(is_constant_name("A1_B2") && !is_constant_name("A__B") && !is_constant_name("A_"));
    }
}
