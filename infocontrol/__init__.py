"""infocontrol: rank an agent's action sets by the control they give it, before any learning.

Control is measured as the mutual information between the action and the next state,
M_s = H_s(S') - H_s(S'|A), averaged over states (Fleer & Ritter, ICANN 2017, eqs. 1-4).

The public names are re-exported here; the modules that define them are private in spirit
(import from ``infocontrol``, not from ``infocontrol.estimators``). ``import infocontrol``
imports neither pymunk nor matplotlib nor dask.

Four public submodules are attributes of the package, imported on first use:
``infocontrol.study`` (grids of seeded units, run anywhere, stored and verified),
``infocontrol.learning`` (the linear Q(lambda) learner), ``infocontrol.testing`` (environments
with known answers) and ``infocontrol.plotting`` (matplotlib figures).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("infocontrol")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__: list[str] = ["__version__"]

# --- estimators and control information (estimators.py, control.py, capacity.py) -------------
from infocontrol.capacity import channel_capacity, empowerment  # noqa: E402
from infocontrol.control import STATE_WEIGHTS, ControlInformation, control_information  # noqa: E402
from infocontrol.estimators import (  # noqa: E402
    ENTROPY_ESTIMATORS,
    MI_CORRECTIONS,
    conditional_entropy,
    entropy,
    mutual_information,
)
from infocontrol.knn import KNN_METRICS, knn_control_information  # noqa: E402

__all__ += [
    "ENTROPY_ESTIMATORS",
    "KNN_METRICS",
    "MI_CORRECTIONS",
    "STATE_WEIGHTS",
    "ControlInformation",
    "channel_capacity",
    "conditional_entropy",
    "control_information",
    "empowerment",
    "entropy",
    "knn_control_information",
    "mutual_information",
]

# --- discretisation, sampling, experiments, ranking (discretize.py, sampling.py, ...) ----------
from infocontrol.discretize import GridDiscretizer, VoronoiDiscretizer  # noqa: E402
from infocontrol.experiments import (  # noqa: E402
    MEASURE_METHODS,
    TESSELLATIONS,
    measure_control,
    rank_action_sets,
)
from infocontrol.ranking import RankCorrelation, rank_correlation  # noqa: E402
from infocontrol.results import UnitStore  # noqa: E402
from infocontrol.sampling import Transitions, random_walk  # noqa: E402

__all__ += [
    "TESSELLATIONS",
    "GridDiscretizer",
    "MEASURE_METHODS",
    "RankCorrelation",
    "Transitions",
    "UnitStore",
    "VoronoiDiscretizer",
    "measure_control",
    "random_walk",
    "rank_action_sets",
    "rank_correlation",
]

# --- action sets as wrappers (action_sets.py) --------------------------------------------------
from infocontrol.action_sets import DiscreteActionSet  # noqa: E402

__all__ += ["DiscreteActionSet"]

# --- predictors beyond M: reach, baselines, comparison (reach.py, baselines.py, predictors.py) -
from infocontrol.baselines import (  # noqa: E402
    Imitation,
    RandomPolicyReturn,
    imitation,
    random_policy_return,
)
from infocontrol.predictors import PREDICTORS, compare_predictors  # noqa: E402
from infocontrol.reach import (  # noqa: E402
    REACH_METHODS,
    ReachControlInformation,
    reach_control_information,
)

__all__ += [
    "PREDICTORS",
    "REACH_METHODS",
    "Imitation",
    "RandomPolicyReturn",
    "ReachControlInformation",
    "compare_predictors",
    "imitation",
    "random_policy_return",
    "reach_control_information",
]

# --- learning lives in the subpackage infocontrol.learning ------------------------------------

# --- submodules as attributes, imported on first use (PEP 562) -------------------------------
# `infocontrol.study` works after `import infocontrol` without importing the study engine, the
# learner or the test environments until they are touched: `import infocontrol` stays as fast as
# before, and `infocontrol.plotting` still imports matplotlib only inside its functions.
_SUBMODULES = ("learning", "plotting", "study", "testing")


def __getattr__(name: str):
    """Import the submodule ``infocontrol.<name>`` on first access.

    Parameters
    ----------
    name : str
        One of ``"learning"``, ``"plotting"``, ``"study"`` or ``"testing"``.

    Returns
    -------
    module
        The submodule, now also an attribute of ``infocontrol`` (later lookups skip this).

    Raises
    ------
    AttributeError
        If ``name`` is neither a public name nor one of these submodules.

    Examples
    --------
    >>> import infocontrol
    >>> infocontrol.study.__name__
    'infocontrol.study'
    """
    if name in _SUBMODULES:
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    """The module's names and its lazily imported submodules, for ``dir`` and tab completion.

    Returns
    -------
    list of str
        Sorted names.

    Examples
    --------
    >>> import infocontrol
    >>> "study" in dir(infocontrol)
    True
    """
    return sorted(set(globals()) | set(_SUBMODULES))
