"""ThirdPartyCmg: a test FMU standing for a CMG model exported by another tool, whose
variables are named otherwise than ours (tests/interop/test_cli_swap.py).

It is ZpmCmg (the momentum-level array, bundled beside this script as
``third_party_cmg_base``) with its inputs and outputs registered under other names
(``THEIRS`` of ``third_party_cmg_names``: our name -> theirs); parameters keep our names,
so that ZpmCmg's own parameter checks still find them. Connected through a scenario's rename table
(``[components.cmg.renames]``, theirs -> ours) it must give ZpmCmg's run to the last bit.
"""

from __future__ import annotations

from typing import Any

from third_party_cmg_base import ZpmCmg
from third_party_cmg_names import THEIRS


class ThirdPartyCmg(ZpmCmg):
    """ZpmCmg under another vendor's variable names."""

    description = "test stand-in for a third-party CMG FMU: ZpmCmg with other variable names"

    def _add(self, name: str, kind: str, causality: str, start: Any, unit: str | None,
             description: str, *args: Any, **kwargs: Any) -> int:
        def theirs(deps: Any) -> Any:
            return None if deps is None else tuple(THEIRS.get(d, d) for d in deps)

        if len(args) > 3:  # (lo, hi, lo_open, depends, ...): depends by our names
            args = (*args[:3], theirs(args[3]), *args[4:])
        if "depends" in kwargs:
            kwargs["depends"] = theirs(kwargs["depends"])
        return super()._add(THEIRS.get(name, name), kind, causality, start, unit,
                            description, *args, **kwargs)
