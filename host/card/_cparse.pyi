# Types of the C extension host.card._cparse (host/card/_cparse.c), for mypy.
from typing import Any

def scan(
    data: Any,
    begin: int,
    soft_end: int,
    starts: Any,
    body_end: Any,
    kind: Any,
    line0: int,
    max_sample_len: int,
) -> tuple[int, int, bool, bool]: ...
def parse(
    data: Any, starts: Any, body_end: Any, idx: Any, ncol: int, outs: Any, bad: Any
) -> int: ...
