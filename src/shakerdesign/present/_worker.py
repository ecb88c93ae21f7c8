"""What the figure workers' server imports once (:mod:`.figure_pool`): matplotlib's Agg canvas
and the modules a design run and its figures unpickle into."""

import matplotlib.backends.backend_agg  # noqa: F401
import matplotlib.figure  # noqa: F401

import shakerdesign.jobs.job  # noqa: F401 - the models, exciters and loads a run holds
import shakerdesign.pipeline.result  # noqa: F401
import shakerdesign.present.figures  # noqa: F401  # noqa: F401
import shakerdesign.present.pool  # noqa: F401


def _warm_up() -> None:
    """Draw one labelled axes: loads the font and builds the glyph caches every figure uses."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2, 2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot([0, 1], [0, 1], label="x")
    ax.set_xlabel("time [s]")
    ax.legend()
    fig.canvas.draw()


_warm_up()
