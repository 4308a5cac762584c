//! `--set key=value`: edits the TOML text before it is parsed, so that every error still
//! points at a line of the file.
//!
//! Keys are dotted paths. Arrays of tables (`robots`, `tasks`, `actions`) are addressed by
//! the element's `name` (or its index): `tasks.align.gain=0.8`, `robots.left.q0=[...]`.
//! The value is TOML (`0.8`, `"binary"`, `[1, 2, 3]`); anything else is taken as a string.

use toml_edit::{DocumentMut, Item, Value};

use crate::error::ConfigError;

fn set_error(key: &str, message: impl Into<String>) -> ConfigError {
    ConfigError {
        file: "--set".into(),
        line: 0,
        column: 0,
        key: key.into(),
        message: message.into(),
    }
}

/// Applies `key=value` overrides to `text`. Without overrides `text` is returned unchanged.
pub fn apply_overrides(
    text: &str,
    file: &str,
    overrides: &[String],
) -> Result<String, ConfigError> {
    if overrides.is_empty() {
        return Ok(text.to_string());
    }
    let mut doc: DocumentMut = text.parse().map_err(|e: toml_edit::TomlError| {
        let (line, column) = e
            .span()
            .map(|s| {
                let before = &text[..s.start.min(text.len())];
                (
                    before.matches('\n').count() + 1,
                    before.rsplit('\n').next().map_or(0, str::len) + 1,
                )
            })
            .unwrap_or((0, 0));
        ConfigError {
            file: file.into(),
            line,
            column,
            key: String::new(),
            message: e.message().to_string(),
        }
    })?;
    for o in overrides {
        let (key, value) = o
            .split_once('=')
            .ok_or_else(|| set_error(o, "expected key=value"))?;
        let key = key.trim();
        let value: Value = value
            .trim()
            .parse()
            .unwrap_or_else(|_| Value::from(value.trim()));
        let parts: Vec<&str> = key.split('.').collect();
        if parts.iter().any(|p| p.is_empty()) {
            return Err(set_error(key, "empty key segment"));
        }
        set(doc.as_item_mut(), &parts, value, key)?;
    }
    Ok(doc.to_string())
}

fn set(item: &mut Item, parts: &[&str], value: Value, key: &str) -> Result<(), ConfigError> {
    let (head, rest) = (parts[0], &parts[1..]);
    if let Some(array) = item.as_array_of_tables_mut() {
        let names: Vec<String> = array
            .iter()
            .filter_map(|t| t.get("name").and_then(|n| n.as_str()).map(str::to_string))
            .collect();
        let index = head
            .parse::<usize>()
            .ok()
            .filter(|&i| i < array.len())
            .or_else(|| names.iter().position(|n| n == head))
            .ok_or_else(|| {
                set_error(
                    key,
                    format!("no element named `{head}` (names: {})", names.join(", ")),
                )
            })?;
        let table = array.get_mut(index).expect("index checked");
        if rest.is_empty() {
            return Err(set_error(key, "cannot replace a whole table element"));
        }
        let child = table.entry(rest[0]).or_insert(Item::None);
        return set_leaf_or_descend(child, &rest[1..], value, key);
    }
    let table = item
        .as_table_like_mut()
        .ok_or_else(|| set_error(key, format!("`{head}` is not inside a table")))?;
    if table.get(head).is_none() && !rest.is_empty() {
        table.insert(head, Item::Table(toml_edit::Table::new()));
    }
    let child = table.entry(head).or_insert(Item::None);
    set_leaf_or_descend(child, rest, value, key)
}

fn set_leaf_or_descend(
    item: &mut Item,
    rest: &[&str],
    value: Value,
    key: &str,
) -> Result<(), ConfigError> {
    if rest.is_empty() {
        // Keep the decoration (comments) of an existing value.
        if let Some(old) = item.as_value() {
            let decor = old.decor().clone();
            let mut value = value;
            *value.decor_mut() = decor;
            *item = Item::Value(value);
        } else {
            *item = Item::Value(value);
        }
        return Ok(());
    }
    if item.is_none() {
        *item = Item::Table(toml_edit::Table::new());
    }
    set(item, rest, value, key)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sets_plain_and_named_elements() {
        let text = "[mission]\ndt = 0.005 # step\n\n[[tasks]]\nname = \"a\"\ngain = 1.0\n\n[[tasks]]\nname = \"b\"\n";
        let out = apply_overrides(
            text,
            "f",
            &["mission.dt=0.001".into(), "tasks.b.gain=0.8".into()],
        )
        .unwrap();
        let v: toml::Table = toml::from_str(&out).unwrap();
        assert_eq!(v["mission"]["dt"].as_float(), Some(0.001));
        assert_eq!(
            v["tasks"].as_array().unwrap()[1]["gain"].as_float(),
            Some(0.8)
        );
        assert!(out.contains("# step"), "comments survive: {out}");
        // Lines of untouched keys do not move, so error positions stay true.
        assert_eq!(
            out.lines().position(|l| l.starts_with("name = \"b\"")),
            Some(8)
        );
    }

    #[test]
    fn unknown_element_is_an_error_naming_the_choices() {
        let text = "[[tasks]]\nname = \"a\"\n";
        let e = apply_overrides(text, "f", &["tasks.zz.gain=1".into()]).unwrap_err();
        assert_eq!(e.file, "--set");
        assert!(
            e.message.contains("no element named `zz` (names: a)"),
            "{e}"
        );
        let e = apply_overrides(text, "f", &["nokey".into()]).unwrap_err();
        assert!(e.message.contains("key=value"));
    }
}
