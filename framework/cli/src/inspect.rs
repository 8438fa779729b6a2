//! `mmpipe plugins` and `mmpipe inspect`: what is loaded, and what each
//! operator takes, in the manner of `gst-inspect`.

use mmpipe_host::diagnostic::did_you_mean;
use mmpipe_host::Registry;
use mmpipe_plugin_api::{OpSchema, PortKind, PortSpec};
use std::fmt::Write as _;

/// The plugin list: file, version, ABI and operators of each plugin, then
/// refused libraries, notes and the directories searched.
pub fn plugins_text(registry: &Registry) -> String {
    let mut s = String::new();
    if registry.plugins.is_empty() {
        let _ = writeln!(s, "no plugins found");
    }
    for p in &registry.plugins {
        let _ = writeln!(s, "{} {}", p.name, p.version);
        let _ = writeln!(s, "  file:       {}", p.path.display());
        let _ = writeln!(
            s,
            "  ABI:        {}.{} (plugin API {})",
            p.abi.0, p.abi.1, p.sdk_version
        );
        let _ = writeln!(s, "  operators:  {}", p.ops.join(", "));
    }
    if !registry.errors.is_empty() {
        let _ = writeln!(s, "\nrefused:");
        for e in &registry.errors {
            let _ = writeln!(s, "  {e}");
        }
    }
    if !registry.notes.is_empty() {
        let _ = writeln!(s, "\nnotes:");
        for n in &registry.notes {
            let _ = writeln!(s, "  {n}");
        }
    }
    let _ = writeln!(s, "\nsearched:");
    for d in &registry.searched {
        let _ = writeln!(s, "  {}", d.display());
    }
    s
}

fn port_line(s: &mut String, port: &PortSpec, output: bool) {
    let mut kind = port.kind.describe();
    if output {
        match (&port.format_param, &port.same_format_as) {
            (Some(param), Some(input)) => {
                kind.push_str(&format!(", format set by `{param}` (\"same\": as `{input}`)"))
            }
            (Some(param), None) => kind.push_str(&format!(", format set by `{param}`")),
            (None, Some(input)) => kind.push_str(&format!(", same format as `{input}`")),
            (None, None) => {}
        }
        if let Some(input) = &port.same_size_as {
            kind.push_str(&format!(", size of `{input}`"));
        }
    } else if port.optional {
        kind.push_str(", optional");
    }
    let _ = writeln!(s, "  {:<12} {kind}", port.name);
    if !port.doc.is_empty() {
        let _ = writeln!(s, "  {:<12} {}", "", port.doc);
    }
}

/// The description of one operator.
pub fn schema_text(schema: &OpSchema, plugin: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{} — {}", schema.name, schema.summary);
    let _ = writeln!(s, "plugin: {plugin}");
    if !schema.description.is_empty() {
        let _ = writeln!(s);
        for line in wrap(&schema.description, 88) {
            let _ = writeln!(s, "{line}");
        }
    }
    let _ = writeln!(s, "\nInputs:");
    if schema.inputs.is_empty() {
        let _ = writeln!(s, "  (none)");
    }
    for p in &schema.inputs {
        port_line(&mut s, p, false);
    }
    let _ = writeln!(s, "\nOutputs:");
    if schema.outputs.is_empty() {
        let _ = writeln!(s, "  (none)");
    }
    for p in &schema.outputs {
        port_line(&mut s, p, true);
    }
    let _ = writeln!(s, "\nParameters:");
    if schema.params.is_empty() {
        let _ = writeln!(s, "  (none)");
    }
    for p in &schema.params {
        let unit = if p.unit.is_empty() {
            String::new()
        } else {
            format!(", unit: {}", p.unit)
        };
        let _ = writeln!(s, "  {:<12} {}{unit}", p.name, p.ty.name());
        let default = match &p.default {
            Some(v) => format!("default: {v}"),
            None => "required".to_string(),
        };
        let _ = writeln!(s, "  {:<12} {default}", "");
        if let Some(c) = p.ty.describe_constraint(&p.name) {
            let _ = writeln!(s, "  {:<12} allowed: {c}", "");
        }
        if let mmpipe_plugin_api::ParamType::Choice(variants) = &p.ty {
            for v in variants.iter().filter(|v| !v.doc.is_empty()) {
                let _ = writeln!(s, "  {:<12}   {}: {}", "", v.name, v.doc);
            }
        }
        for line in wrap(&p.doc, 74) {
            let _ = writeln!(s, "  {:<12} {line}", "");
        }
    }
    s
}

/// `mmpipe inspect OP`, or why it cannot be shown.
pub fn inspect_text(registry: &Registry, op: &str) -> Result<String, String> {
    let providers = registry.providers(op);
    if providers.is_empty() {
        let dirs: Vec<String> = registry
            .searched
            .iter()
            .map(|d| d.display().to_string())
            .collect();
        let hint = if registry.ops.is_empty() {
            format!(
                "no plugins were found; searched: {}. Put plugin libraries in one of these, \
                 or pass --plugin-dir / set MMPIPE_PLUGIN_PATH",
                dirs.join(", ")
            )
        } else if let Some(s) = did_you_mean(op, registry.op_names()) {
            format!("did you mean `{s}`?")
        } else {
            format!(
                "available operators: {}; plugins were searched in: {} \
                 (add folders with --plugin-dir or MMPIPE_PLUGIN_PATH)",
                registry.op_names().collect::<Vec<_>>().join(", "),
                dirs.join(", ")
            )
        };
        return Err(format!("unknown operator `{op}`: {hint}"));
    }
    let mut out = String::new();
    for (i, h) in providers.iter().enumerate() {
        if i > 0 {
            out.push('\n');
        }
        let p = &registry.plugins[h.plugin];
        out.push_str(&schema_text(&h.schema, &format!("{} {}", p.name, p.version)));
        let _ = writeln!(out, "\nfile: {}", p.path.display());
    }
    Ok(out)
}

fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines = Vec::new();
    for paragraph in text.split('\n') {
        let mut line = String::new();
        for word in paragraph.split_whitespace() {
            if !line.is_empty() && line.len() + 1 + word.len() > width {
                lines.push(std::mem::take(&mut line));
            }
            if !line.is_empty() {
                line.push(' ');
            }
            line.push_str(word);
        }
        lines.push(line);
    }
    while lines.last().is_some_and(String::is_empty) {
        lines.pop();
    }
    lines
}

/// Whether a port carries an image.
pub fn is_image(port: &PortSpec) -> bool {
    matches!(port.kind, PortKind::Image(_))
}

/// `mmpipe plugins --json`.
pub fn plugins_json(registry: &Registry) -> serde_json::Value {
    serde_json::json!({
        "plugins": registry.plugins.iter().map(|p| serde_json::json!({
            "name": p.name,
            "version": p.version,
            "file": p.path.display().to_string(),
            "abi": format!("{}.{}", p.abi.0, p.abi.1),
            "plugin_api": p.sdk_version,
            "operators": p.ops,
        })).collect::<Vec<_>>(),
        "refused": registry.errors.iter().map(ToString::to_string).collect::<Vec<_>>(),
        "notes": registry.notes.iter().map(ToString::to_string).collect::<Vec<_>>(),
        "searched": registry.searched.iter().map(|d| d.display().to_string()).collect::<Vec<_>>(),
    })
}

/// `mmpipe inspect OP --json`: the schema as the plugin declares it.
pub fn inspect_json(registry: &Registry, op: &str) -> Result<String, String> {
    inspect_text(registry, op)?;
    let providers: Vec<serde_json::Value> = registry
        .providers(op)
        .iter()
        .map(|h| {
            let p = &registry.plugins[h.plugin];
            serde_json::json!({
                "plugin": p.name,
                "version": p.version,
                "file": p.path.display().to_string(),
                "schema": serde_json::from_str::<serde_json::Value>(&h.schema.to_json()).unwrap_or_default(),
            })
        })
        .collect();
    Ok(format!("{}\n", serde_json::Value::Array(providers)))
}
