"""The error of a bad render argument, named as the library takes it and worded for the command line."""

from __future__ import annotations

from collections.abc import Mapping


class RenderArgumentError(ValueError):
    """A bad argument of the render stage.

    ``argument`` names it as :func:`lfbench.render.grid.render_lightfield`
    takes it (``views``, ``focus``, ``references[2]``); the message is
    ``argument + detail``.  A detail that names further arguments (``views 65
    and size 8192 need ...``, ``references[1] ... repeats references[0]``)
    holds them as the fields ``{0}``, ``{1}``, ... of ``others``, so that
    :meth:`named_as` can call every argument by the name the caller uses
    (the command line's ``--size``, ``--ref 0,1``).
    """

    def __init__(self, argument: str, detail: str, others: tuple[str, ...] = ()):
        self.argument = argument
        self.others = tuple(others)
        self.template = detail
        self.detail = detail.format(*self.others) if self.others else detail
        super().__init__(f"{argument}{self.detail}")

    def __reduce__(self):  # pickled (e.g. from a Dask worker) by its arguments, not its message
        return type(self), (self.argument, self.template, self.others)

    def named_as(self, names: Mapping[str, str]) -> str:
        """The message with each argument called ``names[argument]`` (the library's name when absent)."""
        def name(a: str) -> str:
            return names.get(a, a)

        detail = self.template.format(*map(name, self.others)) if self.others else self.template
        return f"{name(self.argument)}{detail}"
