"""The figure servers' warm-up (:mod:`._worker`, :mod:`._identify_worker`)."""


def warm_up() -> None:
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

