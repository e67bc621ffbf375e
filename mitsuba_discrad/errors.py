"""Exception types.  A :class:`DiscradError` is the user's to fix (exit code 2 in the CLI).

A :class:`ParameterError` names the library parameter it is about (``transfer_radius must be >
0 ...``); the CLI rewrites the message with its own flag for it (``--transfer-radius must be >
0 ...``), see :meth:`ParameterError.message`.
"""

from __future__ import annotations

from collections.abc import Callable


class DiscradError(Exception):
    """An error in the user's input: bad scene, bad parameter, mismatched solution, ..."""


class SceneError(DiscradError):
    """The scene cannot be imported (missing file, malformed XML, bad geometry, no emitter)."""


class SolverError(DiscradError):
    """The radiosity problem cannot be solved as posed (reflectance >= 1, divergence, NaN)."""


class SolutionError(DiscradError):
    """A solution directory is missing, corrupt, or does not belong to the scene."""


class ParameterError(DiscradError):
    """A bad value of one named parameter (a function argument or a dataclass field).

    The message names parameters as the library does (``str(ex)``: ``"transfer_radius must be >
    0 (voxel sizes), got -1"``); :meth:`message` writes it with other names for them (the CLI
    passes its flags: ``"--transfer-radius must be > 0 (voxel sizes), got -1"``).

    Parameters
    ----------
    param : str
        The parameter, as the library calls it (``"transfer_radius"``).
    value
        The value that was refused.
    detail : str, optional
        What is wrong, the text that follows the parameter's name: ``"must be > 0, got -1"``.
    template : str, optional
        Instead of ``detail``: the whole message, for one that does not start with the parameter
        or names several; each parameter is a ``{name}`` field (``"lower {resolution} or raise
        {max_memory}"``), literal braces are doubled.

    Attributes
    ----------
    param, value : as given.
    """

    def __init__(self, param: str, value, detail: str | None = None, *,
                 template: str | None = None):
        if (detail is None) == (template is None):
            raise TypeError("ParameterError takes exactly one of detail and template")
        self.param, self.value = param, value
        self.detail, self.template = detail, template
        super().__init__(self.message())

    def message(self, name: Callable[[str], str] | None = None) -> str:
        """The message with each parameter called ``name(param)`` (default: its own name)."""
        name = name or str
        if self.template is None:
            return f"{name(self.param)} {self.detail}"
        return self.template.format_map(_Names(name))

    def __reduce__(self):  # pickles (Dask workers) despite the keyword-only ``template``
        return _rebuild, (type(self), self.param, self.value, self.detail, self.template)


def _rebuild(cls, param, value, detail, template):
    return cls(param, value, detail, template=template)


class _Names(dict):
    """``str.format_map`` mapping: every field is a parameter name, written as ``name(field)``."""

    def __init__(self, name: Callable[[str], str]):
        super().__init__()
        self.name = name

    def __missing__(self, key: str) -> str:
        return self.name(key)
