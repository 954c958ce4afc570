//! REP-2011 type descriptions and their `RIHS01_` hashes, as ROS 2 Jazzy's
//! `rosidl_generator_type_description` computes them.
//!
//! The description of a type is its own fields plus the fields of every type it refers to,
//! directly or not, sorted by name (`type_description_interfaces/msg/TypeDescription`). The hash
//! is the SHA-256 of that description as JSON without default values, keys in the message's
//! order, `", "` and `": "` as separators and ASCII only (Python's `json.dumps` as rosidl calls
//! it), in hex after `RIHS01_`.

use crate::msg::{ArrayKind, BaseType, MessageSpec, Primitive, Schema};
use crate::Ros2Error;
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::fmt::Write;

/// The name rosidl gives the one field of a message that has none (IDL structs cannot be empty).
pub const EMPTY_STRUCT_FIELD: &str = "structure_needs_at_least_one_member";

/// `type_description_interfaces/msg/FieldType`: the type of one field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldTypeDescription {
    /// The `FIELD_TYPE_*` constant of FieldType.msg.
    pub type_id: u8,
    /// The size of a fixed array or the bound of a bounded sequence, else 0.
    pub capacity: u64,
    /// The bound of a bounded string (or of each string of an array), else 0.
    pub string_capacity: u64,
    /// `pkg/msg/Type` of a nested type, else empty.
    pub nested_type_name: String,
}

/// `type_description_interfaces/msg/Field`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldDescription {
    /// The field's name.
    pub name: String,
    /// Its type.
    pub field_type: FieldTypeDescription,
    /// Its default value as the definition writes it (empty if none); not part of the hash.
    pub default_value: String,
}

/// `type_description_interfaces/msg/IndividualTypeDescription`: one type's own fields.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IndividualTypeDescription {
    /// `pkg/msg/Type`.
    pub type_name: String,
    /// Its fields, in order.
    pub fields: Vec<FieldDescription>,
}

/// `type_description_interfaces/msg/TypeDescription`: a type and everything it refers to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TypeDescription {
    /// The type itself.
    pub type_description: IndividualTypeDescription,
    /// Every type it refers to, directly or not, sorted by name.
    pub referenced_type_descriptions: Vec<IndividualTypeDescription>,
}

impl TypeDescription {
    /// The description of a schema's root type.
    pub fn of(schema: &Schema) -> Self {
        let referenced_type_descriptions = referenced_types(schema)
            .into_values()
            .map(individual)
            .collect();
        Self {
            type_description: individual(schema.root_spec()),
            referenced_type_descriptions,
        }
    }

    /// The JSON text the hash is taken of (no default values).
    pub fn hashed_json(&self) -> String {
        let mut out = String::from("{\"type_description\": ");
        individual_json(&mut out, &self.type_description);
        out.push_str(", \"referenced_type_descriptions\": [");
        for (i, t) in self.referenced_type_descriptions.iter().enumerate() {
            if i > 0 {
                out.push_str(", ");
            }
            individual_json(&mut out, t);
        }
        out.push_str("]}");
        out
    }

    /// `RIHS01_` and the SHA-256 of [`TypeDescription::hashed_json`] in lower-case hex.
    pub fn rihs01(&self) -> String {
        let digest = Sha256::digest(self.hashed_json().as_bytes());
        digest.iter().fold(String::from("RIHS01_"), |mut s, b| {
            let _ = write!(s, "{b:02x}");
            s
        })
    }
}

/// The `RIHS01_` hash of `type_name` (`pkg/msg/Type`) defined by its `ros2msg` `schema` (e.g.
/// a message type's `TYPE_NAME` and `SCHEMA`).
pub fn type_hash(type_name: &str, schema: &str) -> Result<String, Ros2Error> {
    let schema = crate::msg::parse_schema(type_name, schema)?;
    Ok(TypeDescription::of(&schema).rihs01())
}

/// Every type the root refers to, directly or not, by full name (the order rosidl sorts in).
fn referenced_types(schema: &Schema) -> BTreeMap<String, &MessageSpec> {
    let mut found = BTreeMap::new();
    let mut queue = vec![schema.root_spec()];
    while let Some(spec) = queue.pop() {
        for (_, nested) in spec.references() {
            // `parse_schema` checked that every referenced type is defined.
            let Some(def) = schema.types().get(nested) else {
                continue;
            };
            if found.insert(nested.to_string(), def).is_none() {
                queue.push(def);
            }
        }
    }
    found
}

/// One type's own description; a message without fields gets rosidl's placeholder field.
fn individual(spec: &MessageSpec) -> IndividualTypeDescription {
    let mut fields: Vec<_> = spec
        .fields
        .iter()
        .map(|f| FieldDescription {
            name: f.name.clone(),
            field_type: field_type(&f.ty.base, f.ty.array),
            default_value: f.default.clone().unwrap_or_default(),
        })
        .collect();
    if fields.is_empty() {
        fields.push(FieldDescription {
            name: EMPTY_STRUCT_FIELD.to_owned(),
            field_type: field_type(&BaseType::Primitive(Primitive::Uint8), ArrayKind::Single),
            default_value: String::new(),
        });
    }
    IndividualTypeDescription {
        type_name: spec.type_name.to_string(),
        fields,
    }
}

/// The FieldType of a base type and array kind.
fn field_type(base: &BaseType, array: ArrayKind) -> FieldTypeDescription {
    // FieldType.msg: arrays, bounded and unbounded sequences add 48, 96 and 144 to the id.
    let (offset, capacity) = match array {
        ArrayKind::Single => (0, 0),
        ArrayKind::Fixed(n) => (48, n),
        ArrayKind::Bounded(n) => (96, n),
        ArrayKind::Unbounded => (144, 0),
    };
    let (id, string_capacity, nested_type_name) = match base {
        BaseType::Primitive(p) => (primitive_id(*p), 0, String::new()),
        BaseType::String(None) => (17, 0, String::new()),
        BaseType::WString(None) => (18, 0, String::new()),
        BaseType::String(Some(n)) => (21, *n, String::new()),
        BaseType::WString(Some(n)) => (22, *n, String::new()),
        BaseType::Nested(t) => (1, 0, t.to_string()),
    };
    FieldTypeDescription {
        type_id: id + offset,
        capacity,
        string_capacity,
        nested_type_name,
    }
}

/// FieldType.msg's id of a primitive, after rosidl_adapter's mapping to IDL.
fn primitive_id(p: Primitive) -> u8 {
    use Primitive::*;
    match p {
        Int8 => 2,
        // Jazzy's rosidl_adapter maps `.msg` char to IDL uint8 (Rolling changed it to char).
        Uint8 | Char => 3,
        Int16 => 4,
        Uint16 => 5,
        Int32 => 6,
        Uint32 => 7,
        Int64 => 8,
        Uint64 => 9,
        Float32 => 10,
        Float64 => 11,
        Bool => 15,
        // `byte` is IDL octet.
        Byte => 16,
    }
}

/// Appends one type's description as rosidl's JSON.
fn individual_json(out: &mut String, t: &IndividualTypeDescription) {
    out.push_str("{\"type_name\": ");
    json_string(out, &t.type_name);
    out.push_str(", \"fields\": [");
    for (i, f) in t.fields.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        out.push_str("{\"name\": ");
        json_string(out, &f.name);
        let ft = &f.field_type;
        let _ = write!(
            out,
            ", \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": {}, \"nested_type_name\": ",
            ft.type_id, ft.capacity, ft.string_capacity
        );
        json_string(out, &ft.nested_type_name);
        out.push_str("}}");
    }
    out.push_str("]}");
}

/// Appends `s` as a JSON string the way Python's `json.dumps(ensure_ascii=True)` writes it.
fn json_string(out: &mut String, s: &str) {
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            '\u{8}' => out.push_str("\\b"),
            '\u{c}' => out.push_str("\\f"),
            ' '..='~' => out.push(c),
            _ => {
                let mut units = [0u16; 2];
                for unit in c.encode_utf16(&mut units) {
                    let _ = write!(out, "\\u{unit:04x}");
                }
            }
        }
    }
    out.push('"');
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::SEPARATOR;

    #[test]
    fn json_is_pythons() {
        // What `json.dumps(d, separators=(', ', ': '))` prints for std_msgs/msg/String.
        let expected = "{\"type_description\": {\"type_name\": \"std_msgs/msg/String\", \"fields\": \
            [{\"name\": \"data\", \"type\": {\"type_id\": 17, \"capacity\": 0, \"string_capacity\": 0, \
            \"nested_type_name\": \"\"}}]}, \"referenced_type_descriptions\": []}";
        let schema = crate::parse_schema("std_msgs/msg/String", "string data\n").expect("parses");
        assert_eq!(TypeDescription::of(&schema).hashed_json(), expected);
        let mut escaped = String::new();
        json_string(&mut escaped, "a\"\\\n\u{1}é😀");
        assert_eq!(escaped, "\"a\\\"\\\\\\n\\u0001\\u00e9\\ud83d\\ude00\"");
    }

    #[test]
    fn field_ids_capacities_and_references() {
        let text = format!(
            "uint8[3] a\nstring<=5[<=2] b\nchar c\nbyte d\nq/Inner[] e\nwstring<=7 f\n\
             {SEPARATOR}\nMSG: q/Inner\nInner2 x\n{SEPARATOR}\nMSG: q/Inner2\n"
        );
        let schema = crate::parse_schema("q/msg/Outer", &text).expect("parses");
        let d = TypeDescription::of(&schema);
        let got: Vec<_> = (d.type_description.fields.iter())
            .map(|f| {
                (
                    f.field_type.type_id,
                    f.field_type.capacity,
                    f.field_type.string_capacity,
                )
            })
            .collect();
        assert_eq!(
            got,
            [
                (51, 3, 0),
                (117, 2, 5),
                (3, 0, 0),
                (16, 0, 0),
                (145, 0, 0),
                (22, 0, 7)
            ]
        );
        let refs: Vec<_> = d
            .referenced_type_descriptions
            .iter()
            .map(|t| t.type_name.as_str())
            .collect();
        assert_eq!(refs, ["q/msg/Inner", "q/msg/Inner2"]);
        let empty = &d.referenced_type_descriptions[1].fields;
        assert_eq!(empty.len(), 1);
        assert_eq!(
            (empty[0].name.as_str(), empty[0].field_type.type_id),
            (EMPTY_STRUCT_FIELD, 3)
        );
    }

    #[test]
    fn defaults_and_constants_do_not_change_the_hash() {
        let plain = type_hash("p/M", "float64 w\n").expect("hashes");
        let with_default = type_hash("p/M", "float64 w 1.0\n").expect("hashes");
        let with_constant = type_hash("p/M", "int8 ONE=1\nfloat64 w\n").expect("hashes");
        assert_eq!(plain, with_default);
        assert_eq!(plain, with_constant);
        assert_ne!(
            plain,
            type_hash("p/N", "float64 w\n").expect("hashes"),
            "the name counts"
        );
    }
}
