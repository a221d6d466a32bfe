"""The known-vs-identified table of docs/ch09-rcac.md against the experiments' outputs.

Each row is a `-idgf` experiment in its full form; the one-step rows (seconds each) run in
the default suite, the two-step rows (tens of seconds each) in the slow one.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from retrocost.experiments import Context, get, registry

PAGE = Path(__file__).resolve().parents[1] / "docs" / "ch09-rcac.md"
COLUMNS = ("z_rms_tail_known", "z_rms_tail", "u_max_known", "u_max", "gf_markov_rel_error",
           "startup_steps")
ROUNDING = 1e-12           # below this a tail RMS is rounding: only its size is compared


def table() -> dict:
    text = PAGE.read_text(encoding="utf-8")
    head = text.index("| experiment | z_rms_tail known |")
    rows = {}
    for line in text[head:].splitlines()[2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        name = cells[0].strip("`")
        rows[name] = dict(zip(COLUMNS, cells[1:]))
    return rows


ROWS = table()


def test_the_table_has_every_idgf_experiment():
    names = [n for n in registry() if n.endswith("-idgf")]
    assert len(names) == 8 and sorted(ROWS) == sorted(names)
    assert all(len(r) == len(COLUMNS) for r in ROWS.values())


def _matches(cell: str, value: float) -> bool:
    shown = float(cell)
    if "e" in cell.lower():
        if abs(shown) < ROUNDING:
            return abs(value) < ROUNDING
        digits = len(cell.lower().split("e")[0].replace(".", "").lstrip("-"))
    else:
        digits = len(re.sub(r"^0\.0*", "", cell.replace("-", "")).replace(".", ""))
    # what the cell shows is the value rounded to its digits (half a unit in the last place)
    return abs(value - shown) <= 0.5 * 10 ** (np.floor(np.log10(abs(shown))) - digits + 1) \
        * (1 + 1e-9)


@pytest.mark.parametrize("name", [
    pytest.param(n, marks=[] if n.startswith("rcac-") else pytest.mark.slow) for n in ROWS])
def test_table_row_matches_the_full_run(name):
    out = get(name)(Context(quick=False))
    bad = {c: (ROWS[name][c], out.metrics[c]) for c in COLUMNS
           if not _matches(ROWS[name][c], out.metrics[c])}
    assert not bad, f"{name}: docs table vs run (shown, measured): {bad}"


def test_matches_is_strict_enough():
    assert _matches("2.2e-03", 2.16e-3) and not _matches("2.2e-03", 2.3e-3)
    assert _matches("5.08", 5.0769) and not _matches("5.08", 5.1)
    assert _matches("0.1", 0.1) and not _matches("0.1", 0.16)
    assert _matches("250", 250.0) and not _matches("250", 253.0)
    assert _matches("4.4e-16", 6e-16) and not _matches("4.4e-16", 1e-9)
