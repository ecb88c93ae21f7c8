"""What the figure workers' server imports once (:mod:`.figure_pool`): matplotlib's Agg canvas
and the modules a design run and its figures unpickle into."""

import matplotlib.backends.backend_agg  # noqa: F401
import matplotlib.figure  # noqa: F401

import shakerdesign.jobs.job  # noqa: F401 - the models, exciters and loads a run holds
import shakerdesign.pipeline.result  # noqa: F401
import shakerdesign.present.figures  # noqa: F401  # noqa: F401
import shakerdesign.present.pool  # noqa: F401
from shakerdesign.present._warmup import warm_up

warm_up()
