"""What the identification's figure server imports once (:mod:`.pool`): pyplot's Agg canvas
and the modules an :class:`~shakerdesign.fe_update.identify.IdentifyRun` unpickles into."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot  # noqa: E402, F401 - the identification's figures draw with pyplot

import shakerdesign.fe_update.figures  # noqa: E402, F401
import shakerdesign.fe_update.identify  # noqa: E402, F401
import shakerdesign.present.pool  # noqa: E402, F401
from shakerdesign.present._warmup import warm_up  # noqa: E402

warm_up()
