//! `--set PATH=VALUE` overrides, applied to the file's text with `toml_edit` (its layout is
//! kept, so error lines still point into the file) before it is parsed.

use super::{ScenarioError, parse};
use crate::model::Model;

/// Parses a scenario after applying overrides `path=value` (e.g. `rotor.LP.disk.disk 1.node=4`,
/// `speed.rpm=1530`). Path segments are table keys; an array of tables (`rotor`, `disk`,
/// `element`, `bearing`) is indexed by an item's `name` or its 1-based position. The value is
/// read as TOML (a number, `true`, `"text"`); anything else is taken as a string. Overrides are
/// applied with `toml_edit`, which keeps the file's layout, so error lines still point into it.
pub fn parse_with_overrides(
    file: &str,
    src: &str,
    overrides: &[String],
) -> Result<Model, ScenarioError> {
    if overrides.is_empty() {
        return parse(file, src);
    }
    parse(file, &apply_overrides(file, src, overrides)?)
}

/// The scenario text `src` (read from `file`) with the overrides `path=value` applied, as
/// [`parse_with_overrides`] applies them; the text is not validated as a scenario.
pub fn apply_overrides(
    file: &str,
    src: &str,
    overrides: &[String],
) -> Result<String, ScenarioError> {
    let err = |field: &str, value: &str, message: String| ScenarioError {
        file: file.to_string(),
        line: None,
        field: format!("--set {field}"),
        value: value.to_string(),
        message,
    };
    let mut doc: toml_edit::DocumentMut = src
        .parse()
        .map_err(|e: toml_edit::TomlError| err("", "", e.message().to_string()))?;
    for o in overrides {
        let (path, value) = o.split_once('=').ok_or_else(|| {
            err(
                o,
                "",
                "write overrides as PATH=VALUE, e.g. speed.rpm=1530".into(),
            )
        })?;
        let (path, value) = (path.trim(), value.trim());
        let v: toml_edit::Value = value
            .parse()
            .unwrap_or_else(|_| toml_edit::Value::from(value));
        let segs: Vec<&str> = path.split('.').map(str::trim).collect();
        set_path(doc.as_table_mut(), &segs, v).map_err(|m| err(path, value, m))?;
    }
    Ok(doc.to_string())
}

/// The value the scenario text `src` holds at `path` (the paths of [`parse_with_overrides`]),
/// written as TOML; an error says why there is none (a missing key, a list item that does not
/// exist, a table where a value was expected, or text that is not TOML).
pub fn value_at(src: &str, path: &str) -> Result<String, String> {
    let doc: toml_edit::DocumentMut = src
        .parse()
        .map_err(|e: toml_edit::TomlError| e.message().to_string())?;
    let segs: Vec<&str> = path.split('.').map(str::trim).collect();
    value_in_table(doc.as_table(), &segs)
}

fn value_in_table(t: &toml_edit::Table, segs: &[&str]) -> Result<String, String> {
    let Some((first, rest)) = segs.split_first() else {
        return Err("this names a list item, not a value".into());
    };
    let next = t
        .get(first)
        .ok_or_else(|| format!("there is no '{first}' here"))?;
    if rest.is_empty() {
        return match next.as_value() {
            Some(v) => Ok(v.to_string().trim().to_string()),
            None => Err("this names a table, not a value".into()),
        };
    }
    if let Some(arr) = next.as_array_of_tables() {
        let sel = rest[0];
        let n = arr.len();
        let item = arr
            .iter()
            .find(|t| t.get("name").and_then(|v| v.as_str()) == Some(sel))
            .or_else(|| {
                sel.parse::<usize>()
                    .ok()
                    .filter(|&k| k >= 1 && k <= n)
                    .and_then(|k| arr.get(k - 1))
            })
            .ok_or_else(|| {
                format!("'{first}' has no item named '{sel}' (nor a position 1 to {n})")
            })?;
        return value_in_table(item, &rest[1..]);
    }
    let sub = next
        .as_table()
        .ok_or_else(|| format!("'{first}' is a value, not a table"))?;
    value_in_table(sub, rest)
}

fn set_path(
    table: &mut dyn toml_edit::TableLike,
    segs: &[&str],
    value: toml_edit::Value,
) -> Result<(), String> {
    let Some((first, rest)) = segs.split_first() else {
        return Err("the path is empty".into());
    };
    if rest.is_empty() {
        table.insert(first, toml_edit::Item::Value(value));
        return Ok(());
    }
    if table.get(first).is_none() {
        // A missing table, e.g. `[gravity]` in a file that never wrote it.
        table.insert(first, toml_edit::Item::Table(toml_edit::Table::new()));
    }
    let item = table
        .get_mut(first)
        .ok_or_else(|| format!("there is no '{first}' here to change"))?;
    if let Some(arr) = item.as_array_of_tables_mut() {
        let (sel, rest2) = rest
            .split_first()
            .ok_or_else(|| format!("'{first}' is a list: name an item, e.g. {first}.NAME.field"))?;
        let n = arr.len();
        let pos = arr
            .iter()
            .position(|t| t.get("name").and_then(|v| v.as_str()) == Some(*sel))
            .or_else(|| {
                sel.parse::<usize>()
                    .ok()
                    .filter(|&i| i >= 1 && i <= n)
                    .map(|i| i - 1)
            })
            .ok_or_else(|| {
                format!("'{first}' has no item named '{sel}' (nor a position 1 to {n})")
            })?;
        let t = arr
            .get_mut(pos)
            .ok_or_else(|| format!("'{first}' has no item {sel}"))?;
        return set_path(t, rest2, value);
    }
    let t = item
        .as_table_like_mut()
        .ok_or_else(|| format!("'{first}' is a value, not a table"))?;
    set_path(t, rest, value)
}
