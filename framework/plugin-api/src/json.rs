//! The JSON the schema crosses the ABI as ([`crate::OpSchema::to_json`]),
//! written by hand: the plugin API has no dependencies, and the host reads
//! it back with a JSON library (`mmpipe_host::schema_json`).

use crate::schema::{format_float, OpSchema, ParamType, PortKind, PortSpec};
use crate::value::Value;
use std::fmt::Write as _;

/// `schema` as JSON.
pub(crate) fn schema(schema: &OpSchema) -> String {
    let mut out = String::new();
    out.push('{');
    json_key(&mut out, "name");
    json_str(&mut out, &schema.name);
    out.push(',');
    json_key(&mut out, "summary");
    json_str(&mut out, &schema.summary);
    out.push(',');
    json_key(&mut out, "description");
    json_str(&mut out, &schema.description);
    out.push(',');
    json_key(&mut out, "inputs");
    json_ports(&mut out, &schema.inputs);
    out.push(',');
    json_key(&mut out, "outputs");
    json_ports(&mut out, &schema.outputs);
    out.push(',');
    json_key(&mut out, "params");
    out.push('[');
    for (i, p) in schema.params.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        out.push('{');
        json_key(&mut out, "name");
        json_str(&mut out, &p.name);
        out.push(',');
        json_key(&mut out, "type");
        json_param_type(&mut out, &p.ty);
        out.push(',');
        json_key(&mut out, "default");
        match &p.default {
            Some(v) => json_value(&mut out, v),
            None => out.push_str("null"),
        }
        out.push(',');
        json_key(&mut out, "unit");
        json_str(&mut out, &p.unit);
        out.push(',');
        json_key(&mut out, "doc");
        json_str(&mut out, &p.doc);
        out.push('}');
    }
    out.push(']');
    out.push('}');
    out
}

fn json_key(out: &mut String, key: &str) {
    json_str(out, key);
    out.push(':');
}

pub(crate) fn json_str(out: &mut String, s: &str) {
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if (c as u32) < 0x20 => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
}

fn json_opt_f64(out: &mut String, v: Option<f64>) {
    match v {
        Some(v) if v.is_finite() => out.push_str(&format_float(v)),
        _ => out.push_str("null"),
    }
}

fn json_opt_i64(out: &mut String, v: Option<i64>) {
    match v {
        Some(v) => {
            let _ = write!(out, "{v}");
        }
        None => out.push_str("null"),
    }
}

fn json_ports(out: &mut String, ports: &[PortSpec]) {
    out.push('[');
    for (i, p) in ports.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        out.push('{');
        json_key(out, "name");
        json_str(out, &p.name);
        out.push(',');
        json_key(out, "kind");
        json_str(out, p.kind.name());
        if let PortKind::Image(formats) = &p.kind {
            out.push(',');
            json_key(out, "formats");
            out.push('[');
            for (j, f) in formats.iter().enumerate() {
                if j > 0 {
                    out.push(',');
                }
                json_str(out, f.name());
            }
            out.push(']');
        }
        out.push(',');
        json_key(out, "optional");
        out.push_str(if p.optional { "true" } else { "false" });
        for (key, v) in [
            ("same_format_as", &p.same_format_as),
            ("format_param", &p.format_param),
            ("same_size_as", &p.same_size_as),
        ] {
            if let Some(v) = v {
                out.push(',');
                json_key(out, key);
                json_str(out, v);
            }
        }
        out.push(',');
        json_key(out, "doc");
        json_str(out, &p.doc);
        out.push('}');
    }
    out.push(']');
}

fn json_param_type(out: &mut String, ty: &ParamType) {
    out.push('{');
    json_key(out, "kind");
    let kind = match ty {
        ParamType::Bool => "bool",
        ParamType::Int { .. } => "int",
        ParamType::Float { .. } => "float",
        ParamType::Str => "string",
        ParamType::Enum(_) => "enum",
        ParamType::StructuringElement => "structuring_element",
        ParamType::Point => "point",
        ParamType::FloatList { .. } => "float_list",
        ParamType::InputPath => "input_path",
        ParamType::OutputPath => "output_path",
        ParamType::Choice(_) => "choice",
    };
    json_str(out, kind);
    match ty {
        ParamType::Int {
            min,
            max,
            allowed,
            odd,
        } => {
            out.push_str(",\"min\":");
            json_opt_i64(out, *min);
            out.push_str(",\"max\":");
            json_opt_i64(out, *max);
            // The 1.2 fields only when used, so a 1.1 schema reads as before.
            if !allowed.is_empty() {
                out.push_str(",\"allowed\":[");
                for (i, v) in allowed.iter().enumerate() {
                    if i > 0 {
                        out.push(',');
                    }
                    let _ = write!(out, "{v}");
                }
                out.push(']');
            }
            if *odd {
                out.push_str(",\"odd\":true");
            }
        }
        ParamType::Float {
            min,
            max,
            min_exclusive,
            max_exclusive,
        } => {
            out.push_str(",\"min\":");
            json_opt_f64(out, *min);
            out.push_str(",\"max\":");
            json_opt_f64(out, *max);
            let _ = write!(
                out,
                ",\"min_exclusive\":{min_exclusive},\"max_exclusive\":{max_exclusive}"
            );
        }
        ParamType::FloatList { min, max, len } => {
            out.push_str(",\"min\":");
            json_opt_f64(out, *min);
            out.push_str(",\"max\":");
            json_opt_f64(out, *max);
            if let Some(n) = len {
                let _ = write!(out, ",\"len\":{n}");
            }
        }
        ParamType::Enum(values) => {
            out.push_str(",\"values\":[");
            for (i, v) in values.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                json_str(out, v);
            }
            out.push(']');
        }
        ParamType::Choice(variants) => {
            out.push_str(",\"variants\":[");
            for (i, v) in variants.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                out.push('{');
                json_key(out, "name");
                json_str(out, &v.name);
                out.push_str(",\"has_value\":");
                out.push_str(if v.value.is_some() { "true" } else { "false" });
                let (lo, hi) = v.value.unwrap_or((None, None));
                out.push_str(",\"min\":");
                json_opt_f64(out, lo);
                out.push_str(",\"max\":");
                json_opt_f64(out, hi);
                out.push(',');
                json_key(out, "doc");
                json_str(out, &v.doc);
                out.push('}');
            }
            out.push(']');
        }
        _ => {}
    }
    out.push('}');
}

/// Writes a [`Value`] as JSON (tables become objects, in order).
pub(crate) fn json_value(out: &mut String, v: &Value) {
    match v {
        Value::Bool(b) => out.push_str(if *b { "true" } else { "false" }),
        Value::Int(i) => {
            let _ = write!(out, "{i}");
        }
        Value::Float(f) => {
            if f.is_finite() {
                out.push_str(&format_float(*f));
            } else {
                out.push_str("null");
            }
        }
        Value::Str(s) => json_str(out, s),
        Value::List(items) => {
            out.push('[');
            for (i, item) in items.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                json_value(out, item);
            }
            out.push(']');
        }
        Value::Table(entries) => {
            out.push('{');
            for (i, (k, item)) in entries.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                json_key(out, k);
                json_value(out, item);
            }
            out.push('}');
        }
    }
}
