"""Operator schemas as Python objects: signatures, docstrings, TOML values.

The schemas come from the plugins themselves (the JSON text each operator
descriptor carries through the ABI), so the functions of `mmpipe.ops` always
match what is loaded: a plugin added with `mmpipe.load_plugins` gets its
functions too.
"""

from __future__ import annotations

import inspect as _inspect
import keyword
import json
import math
from dataclasses import dataclass, field
from typing import Any

DTYPES = {
    "gray8": "uint8",
    "gray16": "uint16",
    "grayf32": "float32",
}


@dataclass(frozen=True)
class Port:
    name: str
    kind: str
    doc: str
    formats: tuple = ()
    optional: bool = False

    def describe(self) -> str:
        if self.kind == "image":
            dtypes = [DTYPES[f] for f in self.formats]
            text = "2-D " + " or ".join(dtypes) + " array"
            if "float32" in dtypes:
                text += " (float64 is read as float32, rounded to nearest)"
            return text
        return {"scalar": "float", "path": "dict (path table)", "table": "dict (table)"}.get(self.kind, self.kind)


@dataclass(frozen=True)
class Param:
    name: str
    type: dict
    default: Any
    unit: str
    doc: str

    @property
    def required(self) -> bool:
        return self.default is None

    def allowed(self) -> str:
        """The rule a value must follow, in words (as `mmpipe inspect` says it)."""
        t = self.type
        kind = t["kind"]
        if kind in ("int", "float", "float_list"):
            lo, hi = t.get("min"), t.get("max")
            lo_op = "<" if t.get("min_exclusive") else "<="
            hi_op = "<" if t.get("max_exclusive") else "<="
            subject = "each item" if kind == "float_list" else self.name
            parts = []
            if lo is not None and hi is not None:
                parts.append(f"{_num(lo)} {lo_op} {subject} {hi_op} {_num(hi)}")
            elif lo is not None:
                parts.append(f"{subject} {'>' if t.get('min_exclusive') else '>='} {_num(lo)}")
            elif hi is not None:
                parts.append(f"{subject} {hi_op} {_num(hi)}")
            if t.get("allowed"):
                parts.append("one of " + ", ".join(str(v) for v in t["allowed"]))
            if t.get("odd"):
                parts.append("odd")
            if t.get("len"):
                parts.append(f"{t['len']} items")
            return "; ".join(parts)
        if kind == "enum":
            return "one of " + ", ".join(repr(v) for v in t["values"])
        if kind == "choice":
            options = []
            for v in t["variants"]:
                if not v.get("has_value"):
                    options.append(repr(v["name"]))
                else:
                    lo, hi = v.get("min"), v.get("max")
                    rule = ""
                    if lo is not None and hi is not None:
                        rule = f" with {_num(lo)} <= value <= {_num(hi)}"
                    elif lo is not None:
                        rule = f" with value >= {_num(lo)}"
                    options.append(f"{{{v['name']!r}: value}}{rule}")
            return "one of " + ", ".join(options)
        if kind == "structuring_element":
            return "'square:n', 'rect:WxH', 'cross:n', 'disk:r' or a 0/1 matrix (odd sides; origin at the centre)"
        if kind == "point":
            return "[x, y] (x = column, y = row)"
        return ""

    def type_name(self) -> str:
        return {
            "structuring_element": "structuring element",
            "input_path": "path of a file to read",
            "output_path": "path of a file to write",
            "float_list": "list of floats",
            "str": "string",
        }.get(self.type["kind"], self.type["kind"])


@dataclass(frozen=True)
class Schema:
    name: str
    summary: str
    description: str
    inputs: tuple
    outputs: tuple
    params: tuple
    raw: dict = field(repr=False, compare=False)

    @staticmethod
    def parse(text: str) -> "Schema":
        raw = json.loads(text)

        def port(p):
            return Port(p["name"], p["kind"], p.get("doc", ""), tuple(p.get("formats", ())), p.get("optional", False))

        return Schema(
            name=raw["name"],
            summary=raw.get("summary", ""),
            description=raw.get("description", ""),
            inputs=tuple(port(p) for p in raw["inputs"]),
            outputs=tuple(port(p) for p in raw["outputs"]),
            params=tuple(
                Param(p["name"], p["type"], p.get("default"), p.get("unit", ""), p.get("doc", "")) for p in raw["params"]
            ),
            raw=raw,
        )

    def param_py_name(self, name: str) -> str:
        """A parameter's keyword: its name, with `_` after a Python keyword or
        the name of one of the operator's ports (`save_path(path, path_=...)`)."""
        if keyword.iskeyword(name) or any(p.name == name for p in self.inputs):
            return name + "_"
        return name

    def signature(self) -> _inspect.Signature:
        P = _inspect.Parameter
        params = []
        for port in self.inputs:
            default = None if port.optional else P.empty
            params.append(P(py_name(port.name), P.POSITIONAL_OR_KEYWORD, default=default))
        for p in self.params:
            default = P.empty if p.required else _python_default(p.default)
            params.append(P(self.param_py_name(p.name), P.KEYWORD_ONLY, default=default))
        params.append(P("threads", P.KEYWORD_ONLY, default=None))
        return _inspect.Signature(params)

    def docstring(self) -> str:
        lines = [self.summary, ""]
        if self.description:
            lines += _wrap(self.description) + [""]
        if self.inputs:
            lines += ["Inputs", "------"]
            for port in self.inputs:
                optional = ", optional" if port.optional else ""
                lines.append(f"{py_name(port.name)} : {port.describe()}{optional}")
                lines += ["    " + line for line in _wrap(port.doc, 72)]
            lines.append("")
        lines += ["Parameters", "----------"]
        for p in self.params:
            head = f"{self.param_py_name(p.name)} : {p.type_name()}"
            head += ", required" if p.required else f", default {_python_default(p.default)!r}"
            if p.unit:
                head += f", in {p.unit}"
            lines.append(head)
            lines += ["    " + line for line in _wrap(p.doc, 72)]
            rule = p.allowed()
            if rule:
                lines += ["    " + line for line in _wrap("Allowed: " + rule, 72)]
        lines.append("threads : int, optional")
        lines.append("    Worker threads for this call (default: mmpipe.set_threads, else every core).")
        lines += ["", "Returns", "-------"]
        if len(self.outputs) > 1:
            names = ", ".join(o.name for o in self.outputs)
            lines.append(f"A named tuple ({names}):")
        for port in self.outputs:
            kind = {"image": "numpy.ndarray"}.get(port.kind, port.describe())
            if port.kind == "image":
                kind += " (" + " or ".join(DTYPES[f] for f in port.formats) + ")"
            lines.append(f"{port.name} : {kind}")
            lines += ["    " + line for line in _wrap(port.doc, 72)]
        if not self.outputs:
            lines.append("None (the operator writes a file)")
        lines += [
            "",
            "Raises",
            "------",
            "TypeError, ValueError",
            "    A wrong dtype, a non-2-D array, a missing input, an unknown parameter.",
            "mmpipe.PipelineError",
            "    A parameter the operator refuses (the message says which and why).",
            "mmpipe.OperatorError",
            "    The operator failed while running (or panicked).",
        ]
        return "\n".join(lines)


def py_name(name: str) -> str:
    """A port or parameter name as a Python identifier (`lambda` -> `lambda_`)."""
    import keyword

    return name + "_" if keyword.iskeyword(name) else name


def _num(x: float) -> str:
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    return repr(x)


def _python_default(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_python_default(v) for v in value)
    return value


def _wrap(text: str, width: int = 76) -> list:
    import textwrap

    out = []
    for para in text.split("\n"):
        out += textwrap.wrap(para, width) or [""]
    return out


def toml_value(value: Any, what: str) -> str:
    """A Python value as a TOML value (what parameters are written in)."""
    try:
        import numpy as np

        if isinstance(value, np.generic):
            value = value.item()
        elif isinstance(value, np.ndarray):
            value = value.tolist()
    except ImportError:  # pragma: no cover - numpy is a dependency
        pass
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v, what) for v in value) + "]"
    if isinstance(value, dict):
        items = []
        for k, v in value.items():
            key = k if str(k).replace("_", "").replace("-", "").isalnum() else json.dumps(str(k))
            items.append(f"{key} = {toml_value(v, what)}")
        return "{ " + ", ".join(items) + " }"
    if hasattr(value, "__fspath__"):
        return json.dumps(str(value.__fspath__()))
    raise TypeError(f"{what}: cannot pass a {type(value).__name__} as a parameter value")
