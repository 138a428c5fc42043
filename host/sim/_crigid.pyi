# Types of the C extension host.sim._crigid (host/sim/_crigid.c), for mypy.
from typing import Any

def integrate(
    Y: Any,
    h0: Any,
    params: Any,
    tables: Any,
    t_end: Any,
    x_end: Any,
    y_end: Any,
    z_max: Any,
    landed: Any,
) -> int: ...
def rk4_fixed(
    Y: Any,
    h: float,
    n_t: int,
    params: Any,
    tables: Any,
    states: Any,
    rates: Any,
) -> None: ...
