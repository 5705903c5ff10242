"""Parameter cases shared by the controller-gate tests (tests/control) and their REST
counterparts (tests/daemon): one base set of gains per law, its numeric parameters, edge values."""

import math
import sys

from antiswing.control import controller_spec as spec

# explicit swing gains (the designs of docs/controllers.md, rounded): no design runs per example
BASE = {"pd": {}, "fuzzy": {},
        "delay": {"k_del": -65.0, "tau_del": 0.119},
        "delay2": {"k_del": 0.265, "tau_del": 0.277},
        "swing_pd": {"kp_swing": -35.0, "kd_swing": 9.0}}
LAWS = tuple(BASE)
NUMERIC = [(name, key) for name in LAWS
           for key, p in {**spec.COMMON, **spec.LAWS[name]}.items() if isinstance(p, spec.Param)]

EDGES = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1e-300, -1e-300, 1e-9, 1.0, -1.0,
         1e9, 1e308, -1e308, sys.float_info.max, -sys.float_info.max, math.inf, -math.inf,
         math.nan]
