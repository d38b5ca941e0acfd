"""Sweep specs and their designs: what a sweep file (or `drivefeel.sweep(...)`) says, checked
and normalised, and the design's table of cases (docs/sweeps.md).

Designs: `grid` (the full product of every parameter's `values`), `list` (the `values` lists
zipped), `lhs` (Latin hypercube), `sobol` (scrambled Sobol points), both of scipy.stats.qmc
and scaled onto each `range` (linear, or `scale = "log"`), and `saltelli` (SALib's Saltelli
scheme for Sobol indices, first and total order: N (D + 2) cases).
"""

from __future__ import annotations

import itertools
import math
import tomllib
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from drivefeel._core import ModelError
from drivefeel.errors import nearest  # noqa: F401 - designs.nearest, as sweep.py uses it

DESIGNS = ("grid", "list", "lhs", "sobol", "saltelli")
SAMPLED = ("lhs", "sobol", "saltelli")
SWEEP_KEYS = ("model", "design", "n", "seed", "outputs", "metrics", "set")
PARAM_KEYS = ("range", "values", "scale", "template")
SCALES = ("linear", "log")
#: The placeholder a parameter's `template` holds where the case's value goes.
PLACEHOLDER = "$"


class SweepError(ModelError):
    """A sweep file or call that cannot run: one line naming the file and key."""


def error(source: str, key: str, message: str) -> SweepError:
    """`SOURCE: sweep error (key 'KEY'): MESSAGE`, the shape of every other drivefeel error."""
    err = SweepError(f"{source}: sweep error (key '{key}'): {message}")
    err.file, err.key, err.message, err.kind, err.line = source, key, message, "sweep", None
    return err


@dataclass(frozen=True)
class Parameter:
    """One swept path: a `range` (sampled designs) or `values` (grid and list); a `template`
    puts the case's value into a larger value (a table row) where it holds "$"."""

    path: str
    range: tuple[float, float] | None = None
    values: tuple[Any, ...] | None = None
    scale: str = "linear"
    template: Any = None

    def spec(self) -> dict[str, Any]:
        d: dict[str, Any] = {}
        if self.range is not None:
            d["range"] = list(self.range)
            d["scale"] = self.scale
        if self.values is not None:
            d["values"] = list(self.values)
        if self.template is not None:
            d["template"] = self.template
        return d

    def override(self, value: Any) -> Any:
        """The value the model gets for the case value `value`."""
        return value if self.template is None else fill(self.template, value)


def fill(template: Any, value: Any) -> Any:
    """`template` with every "$" replaced by `value` (lists and tables, recursively)."""
    if isinstance(template, str) and template == PLACEHOLDER:
        return value
    if isinstance(template, list | tuple):
        return [fill(t, value) for t in template]
    if isinstance(template, dict):
        return {k: fill(t, value) for k, t in template.items()}
    return template


@dataclass
class SweepSpec:
    """A checked sweep: the model file, base overrides, design and parameters; `outputs` and
    `metrics` None until `resolve` fills the defaults from the model."""

    model: Path
    parameters: list[Parameter]
    design: str = "lhs"
    n: int | None = None
    seed: int = 0
    base: dict[str, Any] = field(default_factory=dict)
    outputs: list[str] | None = None
    metrics: list[str] | None = None
    source: str = "sweep()"

    def to_dict(self) -> dict[str, Any]:
        """The normalised spec that sweep.json holds and spec_hash covers."""
        return {
            "model": str(self.model),
            "set": dict(self.base),
            "design": self.design,
            "n": self.n,
            "seed": self.seed,
            "parameters": {p.path: p.spec() for p in self.parameters},
            "outputs": list(self.outputs or []),
            "metrics": list(self.metrics or []),
        }


# Reading ------------------------------------------------------------------------------------


def read_sweep_file(path: str | Path) -> SweepSpec:
    """A sweep file (TOML): `[sweep]` (model relative to the file, design, n, seed, outputs,
    metrics, `[sweep.set]` base overrides) and `[parameters]`, checked."""
    p = Path(path)
    source = str(p)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as e:
        raise error(source, "sweep", f"cannot read the sweep file: {e.strerror or e}") from None
    except tomllib.TOMLDecodeError as e:
        raise error(source, "sweep", f"not valid TOML: {e}") from None
    for k in data:
        if k not in ("sweep", "parameters"):
            raise error(source, k, f"unknown table [{k}]{nearest(k, ['sweep', 'parameters'])}")
    sw = data.get("sweep")
    if not isinstance(sw, dict):
        raise error(source, "sweep", "the file needs a [sweep] table with model = ...")
    if "model" not in sw or not isinstance(sw["model"], str):
        raise error(source, "sweep.model", "needs the model file (a string, relative to here)")
    model = (p.parent / sw["model"]).resolve()
    return make_spec(
        model,
        data.get("parameters", {}),
        design=sw.get("design", "lhs"),
        n=sw.get("n"),
        seed=sw.get("seed", 0),
        outputs=sw.get("outputs"),
        metrics=sw.get("metrics"),
        base=sw.get("set", {}),
        source=source,
        extra=[k for k in sw if k not in SWEEP_KEYS],
    )


def make_spec(
    model: str | Path,
    parameters: Mapping[str, Any],
    *,
    design: str = "lhs",
    n: int | None = None,
    seed: int = 0,
    outputs: Sequence[str] | None = None,
    metrics: Sequence[str] | None = None,
    base: Mapping[str, Any] | None = None,
    source: str = "sweep()",
    extra: Sequence[str] = (),
) -> SweepSpec:
    """Check a sweep given in pieces (the file's tables or `drivefeel.sweep`'s arguments)."""
    for k in extra:
        raise error(source, f"sweep.{k}", f"unknown key{nearest(k, SWEEP_KEYS)}")
    if not isinstance(design, str) or design not in DESIGNS:
        hint = nearest(str(design), DESIGNS)
        raise error(
            source, "sweep.design", f"unknown design {design!r}{hint} ({', '.join(DESIGNS)})"
        )
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise error(source, "sweep.seed", f"must be an integer, found {seed!r}")
    if base is not None and not isinstance(base, Mapping):
        raise error(source, "sweep.set", "must be a table of overrides by path")
    if not isinstance(parameters, Mapping) or not parameters:
        raise error(source, "parameters", "the sweep names no parameter: add [parameters]")
    params = [_parameter(source, design, path, v) for path, v in parameters.items()]
    spec = SweepSpec(
        model=Path(model).resolve(),
        parameters=params,
        design=design,
        n=_n(source, design, n),
        seed=seed,
        base=dict(base or {}),
        outputs=_names(source, "sweep.outputs", outputs),
        metrics=_names(source, "sweep.metrics", metrics),
        source=source,
    )
    _check_shape(spec)
    return spec


def _n(source: str, design: str, n: Any) -> int | None:
    if design not in SAMPLED:
        if n is not None:
            raise error(source, "sweep.n", f"the {design} design takes no n (its values set it)")
        return None
    if n is None:
        what = "N, the base samples" if design == "saltelli" else "the number of cases"
        raise error(source, "sweep.n", f"the {design} design needs n ({what})")
    if not isinstance(n, int) or isinstance(n, bool):
        raise error(source, "sweep.n", f"must be an integer, found {n!r}")
    if n < 1:
        raise error(source, "sweep.n", f"the {design} design has zero cases (n = {n}); give n >= 1")
    return n


def _names(source: str, key: str, names: Sequence[str] | None) -> list[str] | None:
    if names is None:
        return None
    if isinstance(names, str) or not all(isinstance(x, str) for x in names):
        raise error(source, key, "must be a list of names (strings)")
    return list(names)


def _parameter(source: str, design: str, path: Any, v: Any) -> Parameter:
    """One `[parameters]` entry: a table, or (Python) a pair = range, a list = values."""
    key = f"parameters.{path}"
    if not isinstance(path, str) or not path:
        raise error(source, "parameters", f"a parameter path must be a string, found {path!r}")
    if not isinstance(v, Mapping):
        v = {"range": v} if design in SAMPLED else {"values": v}
    for k in v:
        if k not in PARAM_KEYS:
            raise error(source, f"{key}.{k}", f"unknown key{nearest(k, PARAM_KEYS)}")
    scale = v.get("scale", "linear")
    if scale not in SCALES:
        raise error(source, f"{key}.scale", f"must be 'linear' or 'log', found {scale!r}")
    template = v.get("template")
    if design in SAMPLED:
        if "values" in v:
            raise error(source, f"{key}.values", f"the {design} design takes range = [lo, hi]")
        return Parameter(path, range=_range(source, key, v, scale), scale=scale, template=template)
    if "range" in v:
        raise error(source, f"{key}.range", f"the {design} design takes values = [...]")
    values = _plain(v.get("values"))
    if isinstance(values, str | bytes) or not isinstance(values, Sequence):
        raise error(source, f"{key}.values", "needs values = [v1, v2, ...]")
    return Parameter(path, values=tuple(_plain(x) for x in values), template=template)


def _range(source: str, key: str, v: Mapping[str, Any], scale: str) -> tuple[float, float]:
    r = v.get("range")
    if r is None:
        raise error(source, f"{key}.range", "needs range = [lo, hi]")
    r = _plain(r)
    if isinstance(r, str) or not isinstance(r, Sequence) or len(r) != 2:
        raise error(source, f"{key}.range", f"must be [lo, hi], found {r!r}")
    if not all(isinstance(x, int | float) and not isinstance(x, bool) for x in r):
        raise error(source, f"{key}.range", f"must hold two numbers, found {r!r}")
    lo, hi = float(r[0]), float(r[1])
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise error(source, f"{key}.range", f"must be finite, found {r!r}")
    if lo >= hi:
        raise error(source, f"{key}.range", f"needs lo < hi, found [{lo:g}, {hi:g}]")
    if scale == "log" and lo <= 0.0:
        raise error(source, f"{key}.range", f"a log scale needs lo > 0, found {lo:g}")
    return lo, hi


def _plain(v: Any) -> Any:
    """NumPy values as the Python values they hold."""
    return v.tolist() if hasattr(v, "tolist") and not isinstance(v, list | tuple) else v


def _check_shape(spec: SweepSpec) -> None:
    if spec.design == "list":
        lengths = {p.path: len(p.values or ()) for p in spec.parameters}
        if len(set(lengths.values())) > 1:
            shown = ", ".join(f"{k}: {n}" for k, n in lengths.items())
            raise error(
                spec.source,
                "parameters",
                f"the list design needs values lists of equal length, found {shown}",
            )
    for p in spec.parameters:
        if p.values is not None and not p.values:
            raise error(
                spec.source,
                f"parameters.{p.path}.values",
                f"the {spec.design} design has zero cases: the values list is empty",
            )


# Designs ------------------------------------------------------------------------------------


def design_rows(spec: SweepSpec) -> list[dict[str, Any]]:
    """The cases of the design, in order: {path: value} each (the value the table holds; a
    templated parameter's override is `Parameter.override(value)`)."""
    names = [p.path for p in spec.parameters]
    if spec.design == "grid":
        grid = itertools.product(*[p.values or () for p in spec.parameters])
        return [dict(zip(names, row, strict=True)) for row in grid]
    if spec.design == "list":
        cols = [p.values or () for p in spec.parameters]
        return [dict(zip(names, row, strict=True)) for row in zip(*cols, strict=True)]
    unit = _unit_samples(spec)
    return [
        {p.path: _scaled(p, float(u)) for p, u in zip(spec.parameters, row, strict=True)}
        for row in unit
    ]


def _unit_samples(spec: SweepSpec) -> Any:
    """Samples in [0, 1)^D (saltelli: in the sampling space of `saltelli_problem`, mapped back
    to [0, 1) here so that every design scales the same way)."""
    import numpy as np
    from scipy.stats import qmc

    d, n = len(spec.parameters), int(spec.n or 0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scipy and SALib: "n is not a power of 2"
        if spec.design == "lhs":
            return qmc.LatinHypercube(d, rng=spec.seed).random(n)
        if spec.design == "sobol":
            return qmc.Sobol(d, scramble=True, rng=spec.seed).random(n)
        from SALib.sample import sobol

        problem = {
            "num_vars": d,
            "names": [p.path for p in spec.parameters],
            "bounds": [[0.0, 1.0]] * d,
        }
        return np.asarray(sobol.sample(problem, n, calc_second_order=False, seed=spec.seed))


def _scaled(p: Parameter, u: float) -> float:
    lo, hi = p.range or (0.0, 1.0)
    if p.scale == "log":
        return float(10.0 ** (math.log10(lo) + u * (math.log10(hi) - math.log10(lo))))
    return float(lo + u * (hi - lo))


def saltelli_problem(spec: SweepSpec) -> dict[str, Any]:
    """What the sensitivity analysis needs (sweep.json "saltelli"): SALib's problem dict (the
    parameters' ranges; a log-scale parameter by its log10 range, `scales` says which), N,
    and calc_second_order = false. Case k is row k of the Saltelli matrix."""
    bounds = [
        [math.log10(lo), math.log10(hi)] if p.scale == "log" else [lo, hi]
        for p in spec.parameters
        for lo, hi in [p.range or (0.0, 1.0)]
    ]
    problem = {
        "num_vars": len(spec.parameters),
        "names": [p.path for p in spec.parameters],
        "bounds": bounds,
    }
    return {
        "problem": problem,
        "N": spec.n,
        "calc_second_order": False,
        "scales": [p.scale for p in spec.parameters],
    }
