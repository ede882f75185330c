"""YAML reading through libyaml when PyYAML has it.

``yaml.safe_load`` parses in pure Python: the package's configuration, design and instrument
files cost about 40 ms of every command's start-up that way, 4 ms through libyaml's parser. Both
use PyYAML's safe constructor and resolver, so the documents load to the same Python values.
"""

from __future__ import annotations

from typing import IO, Any

import yaml

#: PyYAML's safe loader on libyaml's parser when available (the pure-Python one otherwise).
SafeLoader: type = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
#: What :func:`safe_load` raises on a document that is not valid YAML (either parser).
YAMLError = yaml.YAMLError


def safe_load(stream: str | bytes | IO[str] | IO[bytes]) -> Any:
    """Parse one YAML document with the safe loader (as ``yaml.safe_load``).

    Parameters
    ----------
    stream : str, bytes or file
        The document.

    Returns
    -------
    object
        The document's value (None for an empty document).

    Examples
    --------
    >>> safe_load("a: [1, 2.5, on]")
    {'a': [1, 2.5, True]}
    """
    return yaml.load(stream, Loader=SafeLoader)  # noqa: S506 - a safe loader
