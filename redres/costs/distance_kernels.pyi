# Type stub of a compiled kernel module (Cython, built at install): its functions take and
# return numpy arrays; see the .pyx beside this file for their signatures.
from typing import Any

def __getattr__(name: str) -> Any: ...
