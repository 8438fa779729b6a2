"""Every loaded operator as a function, generated at import from its schema.

``mmpipe.ops.erode(image, se="disk:3")``: input ports are positional or
keyword arrays, parameters are keywords with the schema's defaults, and
``threads=`` sets the worker threads of the call. Each function has a real
signature (:func:`inspect.signature`) and a docstring listing ports,
parameters, their ranges and units (``help(mmpipe.ops.erode)``).

An operator with one output returns it (a numpy array, a float, or a dict
for paths and tables); one with several returns a named tuple of them, in
the schema's order. The GIL is released while the operator runs.
"""

from __future__ import annotations

import json
import keyword
from collections import namedtuple
from typing import Callable, Dict

from . import _native
from ._pipeline import _convert_problems
from ._schema import Schema, py_name, toml_value

_schemas: Dict[str, Schema] = {}
#: The host's own operators (its sources for values given in memory): what
#: an argument of a function here already is, so not functions themselves.
_HOST_SOURCES: set = set()
_generated: list = []


def _result(kind, value):
    if kind == "json":
        return json.loads(value)
    return value


def _make(schema: Schema) -> Callable:
    signature = schema.signature()
    port_names = {py_name(p.name): p.name for p in schema.inputs}
    port_kinds = {p.name: p.kind for p in schema.inputs}
    param_names = {schema.param_py_name(p.name): p.name for p in schema.params}
    outputs = [o.name for o in schema.outputs]
    fields = [o if o.isidentifier() and not keyword.iskeyword(o) else f"{o}_" for o in outputs]
    Outputs = namedtuple(f"{schema.name}_outputs", fields) if len(outputs) > 1 else None

    def operator(*args, **kwargs):
        try:
            bound = signature.bind(*args, **kwargs)
        except TypeError as e:
            raise TypeError(f"{schema.name}(): {e}") from None
        threads = bound.arguments.pop("threads", None)
        inputs = []
        params = []
        for name, value in bound.arguments.items():
            if name in port_names:
                if value is not None:
                    port = port_names[name]
                    if port_kinds[port] in ("path", "table") and isinstance(value, (dict, list)):
                        value = json.dumps(value)  # as the operators return them
                    inputs.append((port, value))
            elif name in param_names:
                real = param_names[name]
                params.append((real, toml_value(value, f"parameter `{real}` of {schema.name}")))
        try:
            rows = _native.call(schema.name, inputs, params, threads)
        except _native.PipelineError as e:
            _convert_problems(e)
            raise
        got = {port: _result(kind, value) for _node, port, kind, value in rows}
        if Outputs is not None:
            return Outputs(*(got.get(o) for o in outputs))
        if outputs:
            return got.get(outputs[0])
        return None

    operator.__name__ = schema.name
    operator.__qualname__ = schema.name
    operator.__module__ = __name__
    operator.__signature__ = signature
    operator.__doc__ = schema.docstring()
    operator.schema = schema
    return operator


def _generate() -> None:
    """(Re)creates one function per loaded operator in this module."""
    for name in _generated:
        globals().pop(name, None)
    _generated.clear()
    _schemas.clear()
    _HOST_SOURCES.clear()
    _HOST_SOURCES.update(op for name, _, _, ops in _native.plugins() if name == "host" for op in ops)
    for text in _native.schemas():
        schema = Schema.parse(text)
        if schema.name in _HOST_SOURCES:
            continue
        _schemas[schema.name] = schema
        if schema.name.isidentifier() and not keyword.iskeyword(schema.name):
            globals()[schema.name] = _make(schema)
            _generated.append(schema.name)


def __dir__():
    return sorted(set(globals()) | set(_generated))


_generate()
