//! Reads the JSON schema an operator descriptor carries back into the
//! plugin API's [`OpSchema`] type, so host and plugin share one definition of
//! what a schema is (the plugin side writes it, `OpSchema::to_json`).

use mmpipe_plugin_api::{
    ChoiceVariant, OpSchema, ParamSpec, ParamType, PixelFormat, PortKind, PortSpec, Value,
};
use serde_json::Value as Json;

/// Parses a schema; the error says which field is wrong.
pub fn parse_schema(text: &str) -> Result<OpSchema, String> {
    let json: Json = serde_json::from_str(text).map_err(|e| format!("schema is not valid JSON: {e}"))?;
    let obj = json.as_object().ok_or("schema is not a JSON object")?;
    let string = |key: &str| -> Result<String, String> {
        obj.get(key)
            .and_then(Json::as_str)
            .map(str::to_string)
            .ok_or_else(|| format!("schema field `{key}` is missing or not a string"))
    };
    let list = |key: &str| -> Result<&Vec<Json>, String> {
        obj.get(key)
            .and_then(Json::as_array)
            .ok_or_else(|| format!("schema field `{key}` is missing or not a list"))
    };
    let mut schema = OpSchema::new(&string("name")?, &string("summary")?);
    schema.description = string("description").unwrap_or_default();
    schema.inputs = list("inputs")?.iter().map(parse_port).collect::<Result<_, _>>()?;
    schema.outputs = list("outputs")?
        .iter()
        .map(parse_port)
        .collect::<Result<_, _>>()?;
    schema.params = list("params")?
        .iter()
        .map(parse_param)
        .collect::<Result<_, _>>()?;
    Ok(schema)
}

fn field<'a>(obj: &'a Json, key: &str) -> Option<&'a Json> {
    obj.get(key).filter(|v| !v.is_null())
}

fn str_field(obj: &Json, key: &str) -> String {
    field(obj, key)
        .and_then(Json::as_str)
        .unwrap_or_default()
        .to_string()
}

fn parse_port(json: &Json) -> Result<PortSpec, String> {
    let name = field(json, "name")
        .and_then(Json::as_str)
        .ok_or("port without a name")?;
    let kind = match field(json, "kind").and_then(Json::as_str) {
        Some("image") => {
            let formats = field(json, "formats")
                .and_then(Json::as_array)
                .ok_or_else(|| format!("image port `{name}` lists no formats"))?
                .iter()
                .map(|f| {
                    f.as_str()
                        .and_then(PixelFormat::from_name)
                        .ok_or_else(|| format!("port `{name}`: unknown pixel format {f}"))
                })
                .collect::<Result<Vec<_>, _>>()?;
            PortKind::Image(formats)
        }
        Some("scalar") => PortKind::Scalar,
        Some("path") => PortKind::Path,
        Some("table") => PortKind::Table,
        other => return Err(format!("port `{name}` has unknown kind {other:?}")),
    };
    let mut port = PortSpec::new(name, kind).doc(&str_field(json, "doc"));
    port.optional = field(json, "optional").and_then(Json::as_bool).unwrap_or(false);
    port.same_format_as = field(json, "same_format_as")
        .and_then(Json::as_str)
        .map(str::to_string);
    port.format_param = field(json, "format_param")
        .and_then(Json::as_str)
        .map(str::to_string);
    port.same_size_as = field(json, "same_size_as")
        .and_then(Json::as_str)
        .map(str::to_string);
    Ok(port)
}

fn opt_f64(json: &Json, key: &str) -> Option<f64> {
    field(json, key).and_then(Json::as_f64)
}

fn parse_param(json: &Json) -> Result<ParamSpec, String> {
    let name = field(json, "name")
        .and_then(Json::as_str)
        .ok_or("parameter without a name")?;
    let ty_json = field(json, "type").ok_or_else(|| format!("parameter `{name}` has no type"))?;
    let kind = field(ty_json, "kind").and_then(Json::as_str).unwrap_or_default();
    let ty = match kind {
        "bool" => ParamType::Bool,
        "int" => ParamType::Int {
            min: field(ty_json, "min").and_then(Json::as_i64),
            max: field(ty_json, "max").and_then(Json::as_i64),
            // Since ABI 1.2; absent from older schemas.
            allowed: match field(ty_json, "allowed") {
                None => Vec::new(),
                Some(list) => list
                    .as_array()
                    .and_then(|items| items.iter().map(Json::as_i64).collect::<Option<Vec<_>>>())
                    .ok_or_else(|| format!("`{name}`: `allowed` is not a list of integers"))?,
            },
            odd: field(ty_json, "odd").and_then(Json::as_bool).unwrap_or(false),
        },
        "float" => ParamType::Float {
            min: opt_f64(ty_json, "min"),
            max: opt_f64(ty_json, "max"),
            min_exclusive: field(ty_json, "min_exclusive")
                .and_then(Json::as_bool)
                .unwrap_or(false),
            max_exclusive: field(ty_json, "max_exclusive")
                .and_then(Json::as_bool)
                .unwrap_or(false),
        },
        "string" => ParamType::Str,
        "enum" => ParamType::Enum(
            field(ty_json, "values")
                .and_then(Json::as_array)
                .ok_or_else(|| format!("enum parameter `{name}` lists no values"))?
                .iter()
                .map(|v| {
                    v.as_str()
                        .map(str::to_string)
                        .ok_or_else(|| format!("`{name}`: enum value {v}"))
                })
                .collect::<Result<_, _>>()?,
        ),
        "structuring_element" => ParamType::StructuringElement,
        "point" => ParamType::Point,
        "float_list" => ParamType::FloatList {
            min: opt_f64(ty_json, "min"),
            max: opt_f64(ty_json, "max"),
            len: field(ty_json, "len").and_then(Json::as_u64).map(|n| n as usize),
        },
        "input_path" => ParamType::InputPath,
        "output_path" => ParamType::OutputPath,
        "choice" => ParamType::Choice(
            field(ty_json, "variants")
                .and_then(Json::as_array)
                .ok_or_else(|| format!("choice parameter `{name}` lists no variants"))?
                .iter()
                .map(|v| {
                    let has_value = field(v, "has_value").and_then(Json::as_bool).unwrap_or(false);
                    Ok(ChoiceVariant {
                        name: field(v, "name")
                            .and_then(Json::as_str)
                            .ok_or_else(|| format!("`{name}`: variant without a name"))?
                            .to_string(),
                        value: has_value.then(|| (opt_f64(v, "min"), opt_f64(v, "max"))),
                        doc: str_field(v, "doc"),
                    })
                })
                .collect::<Result<_, String>>()?,
        ),
        other => return Err(format!("parameter `{name}` has unknown type `{other}`")),
    };
    let mut spec = ParamSpec::new(name, ty)
        .unit(&str_field(json, "unit"))
        .doc(&str_field(json, "doc"));
    spec.default = field(json, "default").map(json_to_value).transpose()?;
    Ok(spec)
}

/// Converts JSON into a [`Value`] (objects keep their order).
pub fn json_to_value(json: &Json) -> Result<Value, String> {
    Ok(match json {
        Json::Bool(b) => Value::Bool(*b),
        Json::Number(n) => match n.as_i64() {
            Some(i) if !n.to_string().contains(['.', 'e', 'E']) => Value::Int(i),
            _ => Value::Float(n.as_f64().ok_or("number out of range")?),
        },
        Json::String(s) => Value::Str(s.clone()),
        Json::Array(items) => Value::List(items.iter().map(json_to_value).collect::<Result<_, _>>()?),
        Json::Object(map) => Value::Table(
            map.iter()
                .map(|(k, v)| Ok((k.clone(), json_to_value(v)?)))
                .collect::<Result<_, String>>()?,
        ),
        Json::Null => return Err("null is not a value".to_string()),
    })
}

/// Converts a [`Value`] into JSON (non-finite floats become `null`).
pub fn value_to_json(value: &Value) -> Json {
    match value {
        Value::Bool(b) => Json::Bool(*b),
        Value::Int(i) => Json::from(*i),
        Value::Float(f) => serde_json::Number::from_f64(*f)
            .map(Json::Number)
            .unwrap_or(Json::Null),
        Value::Str(s) => Json::String(s.clone()),
        Value::List(items) => Json::Array(items.iter().map(value_to_json).collect()),
        Value::Table(entries) => Json::Object(
            entries
                .iter()
                .map(|(k, v)| (k.clone(), value_to_json(v)))
                .collect(),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmpipe_plugin_api::schema::ChoiceVariant;

    #[test]
    fn schemas_round_trip_through_json() {
        let schema = OpSchema::new("demo", "A demo \"op\"")
            .description("Line one\nline two")
            .input(PortSpec::image("image", &[PixelFormat::Gray8, PixelFormat::GrayF32]).doc("in"))
            .input(PortSpec::scalar("k").optional())
            .output(
                PortSpec::image("image", &PixelFormat::ALL)
                    .same_format_as("image")
                    .format_param("output"),
            )
            .output(PortSpec::path("path"))
            .param(
                ParamSpec::positive_float("sigma", 0.0, Some(10.0))
                    .default(1.5)
                    .unit("px")
                    .doc("width"),
            )
            .param(ParamSpec::int("n", Some(1), None).default(3))
            .param(ParamSpec::new(
                "connectivity",
                ParamType::Int {
                    min: Some(4),
                    max: Some(8),
                    allowed: vec![4, 8],
                    odd: false,
                },
            ))
            .param(ParamSpec::new(
                "size",
                ParamType::Int {
                    min: Some(1),
                    max: None,
                    allowed: Vec::new(),
                    odd: true,
                },
            ))
            .param(ParamSpec::enumeration("border", &["a", "b"]).default("a"))
            .param(ParamSpec::structuring_element("se").default("square:3"))
            .param(ParamSpec::new("path", ParamType::InputPath))
            .param(ParamSpec::new(
                "fractions",
                ParamType::FloatList {
                    min: Some(0.0),
                    max: Some(1.0),
                    len: Some(8),
                },
            ))
            .param(ParamSpec::new(
                "threshold",
                ParamType::Choice(vec![
                    ChoiceVariant {
                        name: "mean".into(),
                        value: None,
                        doc: String::new(),
                    },
                    ChoiceVariant {
                        name: "absolute".into(),
                        value: Some((Some(0.0), None)),
                        doc: "v".into(),
                    },
                ]),
            ))
            .param(ParamSpec::float("f", None, None).default(2.0));
        let back = parse_schema(&schema.to_json()).unwrap();
        assert_eq!(back, schema);
    }
}
