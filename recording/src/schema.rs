//! A payload's JSON Schema as Foxglove and Lichtblick read it. Their reader (the apps'
//! `parseJsonSchema`) takes a subset of JSON Schema: every property typed inline (no
//! `$ref`), arrays of primitives or of objects, never arrays of arrays; a channel whose
//! schema has anything else is dropped whole ("Failed to parse channel schema"), and the
//! layout's plots stay empty. So the subschemas are inlined, and the fields that are
//! arrays of arrays (a 6 x 6 matrix, a pose per robot) are left out of the schema: the
//! messages still carry them (JSON Schema allows properties it does not list), the schema
//! says which in its description, and the apps show them in their raw view.

use schemars::generate::SchemaSettings;
use schemars::JsonSchema;
use serde_json::{Map, Value};

/// The JSON Schema of `T` in the subset the apps read (see the module doc).
pub fn foxglove_schema<T: JsonSchema>() -> Value {
    let schema = SchemaSettings::draft2020_12()
        .with(|s| s.inline_subschemas = true)
        .into_generator()
        .into_root_schema_for::<T>();
    let mut v = schema.to_value();
    let mut left_out = Vec::new();
    drop_nested_arrays(&mut v, "", &mut left_out);
    if let (false, Some(root)) = (left_out.is_empty(), v.as_object_mut()) {
        // After the payload's own doc comment, which schemars put there.
        let doc = root
            .get("description")
            .and_then(Value::as_str)
            .unwrap_or("");
        let text = format!(
            "{doc}{}Arrays of arrays, in the messages but not in this schema (Foxglove's \
             reader refuses them): {}.",
            if doc.is_empty() { "" } else { " " },
            left_out.join(", ")
        );
        root.insert("description".into(), Value::String(text));
    }
    v
}

/// Removes the properties of `schema` (an object's, at `path`) that are arrays of
/// arrays, recursing into objects and arrays of objects; their paths go to `out`.
fn drop_nested_arrays(schema: &mut Value, path: &str, out: &mut Vec<String>) {
    let Some(props) = schema.get_mut("properties").and_then(Value::as_object_mut) else {
        return;
    };
    let nested: Vec<String> = props
        .iter()
        .filter(|(_, p)| is_array_of_arrays(p))
        .map(|(k, _)| k.clone())
        .collect();
    for k in nested {
        props.remove(&k);
        out.push(format!("{path}{k}"));
    }
    for (k, p) in props.iter_mut() {
        let inner = format!("{path}{k}.");
        match p.get("type").and_then(Value::as_str) {
            Some("object") => drop_nested_arrays(p, &inner, out),
            Some("array") => {
                if let Some(items) = p.get_mut("items") {
                    drop_nested_arrays(items, &format!("{path}{k}[]."), out);
                }
            }
            _ => {}
        }
    }
}

fn is_array_of_arrays(p: &Value) -> bool {
    p.get("type").and_then(Value::as_str) == Some("array")
        && p.pointer("/items/type").and_then(Value::as_str) == Some("array")
}

/// What the apps' reader would refuse in `schema`, as the path of each such field (empty:
/// it reads the whole schema). Mirrors its rules: an object with typed properties; a
/// property a boolean, string, number, integer, object, an array of one of those but an
/// array, or a `oneOf` of numbered constants.
pub fn unreadable(schema: &Value) -> Vec<String> {
    let mut out = Vec::new();
    check_object(schema, "", &mut out);
    out
}

fn check_object(schema: &Value, path: &str, out: &mut Vec<String>) {
    if schema.get("type").and_then(Value::as_str) != Some("object") {
        out.push(format!("{path}(not an object)"));
        return;
    }
    let empty = Map::new();
    let props = schema
        .get("properties")
        .and_then(Value::as_object)
        .unwrap_or(&empty);
    for (k, p) in props {
        let here = format!("{path}{k}");
        if let Some(alts) = p.get("oneOf").and_then(Value::as_array) {
            if !alts
                .iter()
                .all(|a| a.get("const").is_some_and(Value::is_number))
            {
                out.push(here);
            }
            continue;
        }
        match p.get("type").and_then(Value::as_str) {
            Some("boolean" | "string" | "number" | "integer") => {}
            Some("object") => check_object(p, &format!("{here}."), out),
            Some("array") => match p.pointer("/items/type").and_then(Value::as_str) {
                Some("boolean" | "string" | "number" | "integer") => {}
                Some("object") => check_object(&p["items"], &format!("{here}[]."), out),
                _ => out.push(here),
            },
            _ => out.push(here),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_messages::topics::{Topic, TopicId, Visit};
    use tandem_messages::Payload;

    /// Every payload's schema and the fields it leaves out.
    struct Check;

    impl Visit for Check {
        type Out = (Vec<String>, Option<String>);
        fn visit<T: Payload>(self, _: Topic<T>) -> Self::Out {
            let s = foxglove_schema::<T>();
            let description = s
                .get("description")
                .and_then(Value::as_str)
                .map(str::to_string);
            (unreadable(&s), description)
        }
    }

    #[test]
    fn every_payload_schema_is_one_the_apps_read_and_names_what_it_leaves_out() {
        for t in TopicId::ALL {
            if *t == TopicId::Events {
                continue; // recorded as foxglove.Log
            }
            let (bad, description) = t.visit(Check);
            assert!(bad.is_empty(), "{t:?}: unreadable fields {bad:?}");
            if *t == TopicId::Request {
                let d = description.expect("the matrix is left out, and named");
                assert!(d.contains(": h."), "{d}");
            }
        }
        let state = foxglove_schema::<tandem_messages::PlantState>();
        let text = state["description"].as_str().unwrap();
        assert!(
            text.starts_with("Everything the plant measures"),
            "the doc kept: {text}"
        );
        for f in ["object.grasp", "stage_us", "physics.values"] {
            assert!(text.contains(f), "{f} not named in {text}");
        }
        // What is readable stays: the joints and the stress of every robot.
        let robot = &state["properties"]["robots"]["items"]["properties"];
        assert_eq!(robot["q"]["items"]["type"], "number");
        assert!(state
            .pointer("/properties/object/properties/stress_position_m")
            .is_some());
    }

    #[test]
    fn the_check_finds_what_the_apps_refuse() {
        let bad = serde_json::json!({
            "type": "object",
            "properties": {
                "ok": {"type": "number"},
                "reference": {"$ref": "#/$defs/Header"},
                "matrix": {"type": "array", "items": {"type": "array", "items": {"type": "number"}}},
                "inner": {"type": "object", "properties": {"union": {"type": ["number", "null"]}}}
            }
        });
        assert_eq!(unreadable(&bad), ["reference", "matrix", "inner.union"]);
    }
}
