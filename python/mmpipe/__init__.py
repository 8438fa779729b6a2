"""mmpipe: mathematical-morphology image processing, from Python.

Every operator of the loaded plugins is a function of :mod:`mmpipe.ops`
(numpy arrays in and out), pipeline files run with :class:`Pipeline`, and
:mod:`mmpipe.dask` applies neighbourhood operators to chunked dask arrays,
bit-identical to the whole image processed at once.

The shipped plugins are linked into the extension module: nothing to find
at import. Third-party plugin folders come in through :func:`load_plugins`
or ``MMPIPE_PLUGIN_PATH``, as for the command line.

    >>> import numpy as np, mmpipe
    >>> img = np.zeros((64, 64), np.uint8); img[20:40, 20:40] = 255
    >>> mmpipe.ops.erode(img, se="square:5").sum() < img.sum()
    True
"""

from __future__ import annotations

from collections import namedtuple
from typing import Any, Dict, List, Optional

from . import _native
from ._native import OperatorError, PipelineError
from ._pipeline import CalibrationReport, Pipeline, Problem, RunResult, SweepReport
from ._schema import Schema

__all__ = [
    "ops",
    "Pipeline",
    "RunResult",
    "SweepReport",
    "CalibrationReport",
    "calibrate",
    "Problem",
    "PipelineError",
    "OperatorError",
    "plugins",
    "inspect",
    "load_plugins",
    "set_threads",
    "threads",
    "last_operator_seconds",
]

__version__ = "0.1.0"

Plugin = namedtuple("Plugin", "name version origin operators")
Plugin.__doc__ = "A loaded plugin: its name, version, where it came from and its operators."


def plugins() -> List[Plugin]:
    """The loaded plugins (the shipped ones are linked in: origin ``<linked NAME>``)."""
    return [Plugin(*row) for row in _native.plugins()]


def inspect(name: str) -> Schema:
    """The schema of operator `name`: ports, parameters with their rules, docs.

    ``print(mmpipe.inspect("erode").docstring())`` shows what
    ``help(mmpipe.ops.erode)`` does.
    """
    from . import ops

    try:
        return ops._schemas[name]
    except KeyError:
        import difflib

        close = difflib.get_close_matches(name, list(ops._schemas), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"unknown operator {name!r}{hint}") from None


def load_plugins(*dirs: str) -> List[str]:
    """Loads the plugin libraries in `dirs` (and ``MMPIPE_PLUGIN_PATH``) beside
    the shipped ones, and regenerates :mod:`mmpipe.ops`. Returns the libraries
    refused, one message each (a plugin built for another ABI, say)."""
    import os

    errors = _native.load_plugins([os.fspath(d) for d in dirs])
    from . import ops

    ops._generate()
    return errors


def calibrate(pipeline, pairs, **options) -> CalibrationReport:
    """``mmpipe calibrate PIPELINE --pairs PAIRS``: `pipeline` is a path or a
    :class:`Pipeline`; the options are those of :meth:`Pipeline.calibrate`
    (``map``, ``group_by``, ``where``, ``set``, ``threads``)."""
    if not isinstance(pipeline, Pipeline):
        pipeline = Pipeline.load(pipeline)
    return pipeline.calibrate(pairs, **options)


def set_threads(threads: Optional[int]) -> None:
    """Worker threads of the runs that do not say (``None``: every core)."""
    _native.set_threads(threads)


def last_operator_seconds() -> Optional[float]:
    """The operator's own wall time, in seconds, in this thread's last call of
    a :mod:`mmpipe.ops` function: what ``mmpipe run --profile`` reports for
    its node. The rest of the call's time is what calling from Python adds
    (checking the call, copying the inputs in, the result's array)."""
    return _native.last_operator_seconds()


def threads(threads: Optional[int] = None) -> int:
    """How many worker threads a run with `threads` (default: the setting) uses."""
    return _native.threads(threads)


from . import ops  # noqa: E402  (generated from the schemas loaded above)
