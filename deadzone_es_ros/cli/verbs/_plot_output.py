"""Before a run: refuse a figure path matplotlib cannot write, in one line (exit 2).

``check_plot_output(args.out, "--out")`` in a verb that saves a figure (``identify --plot``,
``plot --out``, ``run --out``) catches a file name whose format matplotlib does not know
(``run.xyz``) and an output directory that cannot be created or written, before any work, so
that no result is lost when the figure is saved at the end.
"""

from __future__ import annotations

import os


def supported_plot_formats() -> dict[str, str]:
    """{extension: description} of the formats ``Figure.savefig`` writes (without a backend)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return dict(FigureCanvasBase.get_supported_filetypes())


def plot_format(path: str) -> str:
    """The format ``savefig(path)`` would use: the file's extension, lower case (matplotlib's
    rule), or ``savefig.format`` (png) for a name without one."""
    extension = os.path.splitext(path)[1][1:]
    if extension:
        return extension.lower()
    import matplotlib

    return str(matplotlib.rcParams["savefig.format"]).lower()


def check_plot_output(path: str | None, what: str, inputs: tuple = ()) -> None:
    """One line (CliError) unless ``path`` (None: not given) is a file that can be created and
    does not overwrite one of ``inputs`` (:func:`._common.check_output`), in a format matplotlib
    writes."""
    if not path:
        return
    from ..errors import CliError
    from ._common import check_output

    check_output(path, what, inputs=inputs)
    fmt = plot_format(path)
    formats = supported_plot_formats()
    if fmt not in formats:
        raise CliError(f"{what} '{path}': format '{fmt}' is not supported (give a file name ending in "
                       f"{', '.join('.' + name for name in sorted(formats))})")


__all__ = ["check_plot_output", "plot_format", "supported_plot_formats"]
