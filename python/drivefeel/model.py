"""Loading models."""

from __future__ import annotations

import os
from pathlib import Path

from drivefeel import _core
from drivefeel.result import Result


class Model:
    """A compiled model, ready to simulate. Immutable: `simulate()` may be called any number of
    times (also from several threads; the simulation runs without holding the GIL)."""

    __slots__ = ("_inner", "_path")

    def __init__(self, inner: _core.Model, path: Path | None) -> None:
        self._inner = inner
        self._path = path

    @property
    def name(self) -> str:
        """The model name (`[model] name` in the file)."""
        return self._inner.name

    @property
    def path(self) -> Path | None:
        """The file the model was loaded from (None for a model made from text)."""
        return self._path

    def simulate(
        self,
        *,
        rtol: float | None = None,
        atol: float | None = None,
        stop_time: float | None = None,
        output_interval: float | None = None,
        energy_audit: bool | None = None,
    ) -> Result:
        """Run the model from its start to its stop time.

        The keyword arguments override the model file's `[simulation]` settings for this run
        only; None keeps the file's value. Raises `drivefeel.SimulationError` when the
        integration or the event iteration fails, and `drivefeel.ModelError` for an invalid
        override (naming it as the key).
        """
        raw = self._inner.simulate(
            rtol=rtol,
            atol=atol,
            stop_time=stop_time,
            output_interval=output_interval,
            energy_audit=energy_audit,
        )
        return Result(raw, model_name=self.name, file=self._inner.file)

    def __repr__(self) -> str:
        where = f" from {str(self._path)!r}" if self._path is not None else ""
        return f"<drivefeel.Model {self.name!r}{where}>"


def load(path: str | os.PathLike[str]) -> Model:
    """Read and compile a model file.

    Raises `drivefeel.ModelError` (a ValueError) naming the file, line, element and key when the
    file cannot be read, is not valid TOML or does not describe a valid model.
    """
    p = Path(path)
    return Model(_core.Model.load(p), p)


def loads(text: str, file: str = "<string>") -> Model:
    """Compile a model from TOML text; `file` names it in error messages."""
    return Model(_core.Model.from_str(text, file), None)
