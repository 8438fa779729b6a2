"""Pipeline files from Python: load, give inputs as arrays, override, run.

A pipeline's declared inputs (``[pipeline] inputs = { image = "scene.image" }``)
can be given as numpy arrays: each replaces the default producer the way
``mmpipe run --input image=FILE`` does (the generator is then not run, and
what only describes it, its ground truth say, is left out: ``notes`` says
so). Validation sees the arrays' real formats, so a float image sent where
only 8-bit is accepted is a :class:`~mmpipe.PipelineError` pointing at the
node, before anything runs.
"""

from __future__ import annotations

import json
import os
from collections import namedtuple
from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

from . import _native
from ._schema import toml_value

Problem = namedtuple("Problem", "code message location help warning")
Problem.__doc__ = (
    "One problem of an invalid pipeline: its code (mmpipe::unknown_op), message, "
    "location (FILE:LINE:COLUMN), help and whether it is only a warning."
)


def _convert_problems(error: BaseException) -> None:
    rows = getattr(error, "problems", None) or []
    error.problems = [p if isinstance(p, Problem) else Problem(*p) for p in rows]


@dataclass
class SweepReport:
    """What a sweep found: every trial, the best, and whether the best is an
    end of the values tried (then the optimum may lie beyond: ``edge``)."""

    column: str
    metric: str
    goal: str
    trials: List[Dict[str, Any]]
    best: Optional[int]
    best_value: Any
    edge: Optional[Dict[str, Any]]

    @property
    def at_edge(self) -> bool:
        """True when the best value is the lowest or highest value tried."""
        return self.edge is not None

    def rows(self) -> List[Dict[str, Any]]:
        """The trials table: one dict per trial (value, metric, extra columns)."""
        out = []
        for i, t in enumerate(self.trials):
            row = {self.column: t["value"], self.metric: t["metric"]}
            row.update(t["columns"])
            row["best"] = i == self.best
            if t.get("error"):
                row["error"] = t["error"]
            out.append(row)
        return out


@dataclass
class RunResult:
    """The outputs of a run.

    ``outputs`` maps ``"node.port"`` to the value of every output no node
    reads (numpy arrays, floats, dicts); ``result["node.port"]`` or
    ``result["node"]`` (a node's only output) reads one. ``files`` lists what
    the run wrote, ``sweep`` is the sweep's report (``None`` without a
    sweep), ``notes`` what reading the pipeline left out and why.
    """

    outputs: Dict[str, Any]
    files: List[str]
    sweep: Optional[SweepReport]
    notes: List[str] = field(default_factory=list)

    def __getitem__(self, key: str) -> Any:
        if key in self.outputs:
            return self.outputs[key]
        matches = [k for k in self.outputs if k.split(".", 1)[0] == key]
        if len(matches) == 1:
            return self.outputs[matches[0]]
        if matches:
            raise KeyError(f"node {key!r} has several outputs: {', '.join(matches)}")
        raise KeyError(f"no output {key!r}; the run's outputs: {', '.join(self.outputs) or 'none'}")


@dataclass
class CalibrationReport:
    """What a calibration found (``mmpipe calibrate``): the sweep's metric on
    every pair, its mean per swept value overall and per group, and the
    best value, with whether it is an end of the values tried."""

    column: str
    metric: str
    goal: str
    node: str
    param: str
    values: List[Any]
    pairs: List[Dict[str, Any]]
    measured: int
    skipped: int
    overall: List[Dict[str, Any]]
    group_by: Optional[str]
    groups: List[Dict[str, Any]]
    best: Optional[int]
    best_value: Any
    best_override: Optional[str]
    edge: Optional[Dict[str, Any]]

    @property
    def at_edge(self) -> bool:
        """True when the best value is the lowest or highest value tried."""
        return self.edge is not None

    def rows(self) -> List[Dict[str, Any]]:
        """One dict per swept value: the value, the mean metric over the
        pairs measured (and the count), each group's mean, and ``best``."""
        out = []
        for i, value in enumerate(self.values):
            row = {self.column: value, "mean": self.overall[i]["mean"], "pairs": self.overall[i]["count"]}
            for g in self.groups:
                row[g["name"]] = g["means"][i]
            row["best"] = i == self.best
            out.append(row)
        return out


def _sets(values: Union[None, Mapping[str, Any], Sequence[str]]) -> List[str]:
    if values is None:
        return []
    if isinstance(values, Mapping):
        return [f"{k}={toml_value(v, f'set {k}')}" for k, v in values.items()]
    return [str(v) for v in values]


def _inputs(inputs: Optional[Mapping[str, Any]]) -> list:
    if inputs is None:
        return []
    if not isinstance(inputs, Mapping):
        raise TypeError("inputs must be a dict of input name -> 2-D numpy array")
    return list(inputs.items())


class Pipeline:
    """A pipeline file (or text), checked against the operators' schemas each
    time it runs, with the inputs and overrides of that run.

    >>> p = mmpipe.Pipeline.load("pipelines/mgt.toml")
    >>> r = p.run(inputs={"image": photo, "ideal": mask}, set={"smooth.sigma": 2.0})
    >>> r.sweep.best_value, r["binary"]
    """

    def __init__(self, native: "_native.Pipeline"):
        self._native = native

    @classmethod
    def load(cls, path: Union[str, "os.PathLike[str]"]) -> "Pipeline":
        """Reads a pipeline file; its relative paths are resolved against its folder."""
        return cls(_native.read_pipeline(os.fspath(path)))

    @classmethod
    def from_str(cls, text: str, base_dir: Union[str, "os.PathLike[str]", None] = None, name: str = "<string>") -> "Pipeline":
        """A pipeline from TOML text; relative paths are resolved against
        `base_dir` (default: the current folder)."""
        return cls(_native.Pipeline(name, text, os.fspath(base_dir or os.getcwd())))

    @property
    def name(self) -> str:
        return self._native.name

    @property
    def text(self) -> str:
        return self._native.text

    def check(self, inputs=None, set=None, output_dir=None) -> List[str]:
        """Validates without running; raises :class:`~mmpipe.PipelineError`,
        else returns the notes (what the inputs given leave out)."""
        try:
            notes, _warnings = self._native.check(_inputs(inputs), _sets(set), _dir(output_dir))
        except _native.PipelineError as e:
            _convert_problems(e)
            raise
        return notes

    def run(
        self,
        inputs: Optional[Mapping[str, Any]] = None,
        set: Union[None, Mapping[str, Any], Sequence[str]] = None,
        threads: Optional[int] = None,
        output_dir: Union[str, "os.PathLike[str]", None] = None,
    ) -> RunResult:
        """Runs the pipeline.

        inputs: declared inputs given as 2-D arrays (uint8, uint16, float32;
            float64 is read as float32).
        set: overrides, ``{"smooth.sigma": 2.0}`` or ``["smooth.sigma=2.0"]``
            (values as in the pipeline file, e.g. ``{"fraction_of_max": 0.3}``).
        threads: worker threads of this run (default: :func:`mmpipe.set_threads`).
        output_dir: where relative output paths go (default: the file's ``output_dir``).
        """
        try:
            rows, files, sweep, notes = self._native.run(_inputs(inputs), _sets(set), threads, _dir(output_dir))
        except _native.PipelineError as e:
            _convert_problems(e)
            raise
        outputs = {}
        for node, port, kind, value in rows:
            outputs[f"{node}.{port}"] = json.loads(value) if kind == "json" else value
        report = None
        if sweep is not None:
            s = json.loads(sweep)
            report = SweepReport(
                column=s["column"],
                metric=s["metric"],
                goal=s["goal"],
                trials=s["trials"],
                best=s["best"],
                best_value=s["best_value"],
                edge=s["edge"],
            )
        return RunResult(outputs=outputs, files=files, sweep=report, notes=notes)

    def calibrate(
        self,
        pairs: Union[str, "os.PathLike[str]"],
        map: Optional[Mapping[str, str]] = None,
        group_by: Optional[str] = None,
        where: Optional[Mapping[str, str]] = None,
        set: Union[None, Mapping[str, Any], Sequence[str]] = None,
        threads: Optional[int] = None,
    ) -> "CalibrationReport":
        """The paper's training process, as ``mmpipe calibrate``: the
        pipeline's sweep measured on every (image, ideal) pair of `pairs`, an
        index CSV (paths relative to it) or a folder holding ``images/`` and
        ``masks/``; the best value is the one with the best mean metric.

        map: pipeline input -> CSV column (default: the column named like the
            input; ``ideal`` falls back to ``mask``).
        group_by: also take the means per value of this column.
        where: only rows whose columns equal these values.
        A pair that cannot be read or measured is skipped (``pairs[i]["error"]``).
        """
        try:
            text = self._native.calibrate(
                os.fspath(pairs),
                sorted((map or {}).items()),
                group_by,
                sorted((where or {}).items()),
                _sets(set),
                threads,
            )
        except _native.PipelineError as e:
            _convert_problems(e)
            raise
        return CalibrationReport(**json.loads(text))

    def __repr__(self) -> str:
        return f"Pipeline({self.name!r})"


def _dir(path) -> Optional[str]:
    return None if path is None else os.fspath(path)
