"""Every shipped scenario and a small-n copy of every shipped sweep reproduce the golden outputs.

The golden file is rewritten only by a change that alters results on purpose
(``python tests/golden_outputs.py --update``), which the CHANGELOG then lists.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import golden_outputs as G
import pytest

pytestmark = pytest.mark.slow

_GOLDEN = json.loads(G.GOLDEN.read_text()) if G.GOLDEN.exists() else {"cases": {}}


def test_every_shipped_scenario_and_sweep_has_a_golden_case() -> None:
    assert sorted(_GOLDEN["cases"]) == sorted(G.cases())


def _close(a_hex: str, b_hex: str, scale_hex: str) -> bool:
    a, b = float.fromhex(a_hex), float.fromhex(b_hex)
    scale = max(abs(a), abs(b), math.sqrt(abs(float.fromhex(scale_hex))))
    return abs(a - b) <= 1e-9 * scale


@pytest.mark.parametrize("case", G.cases())
def test_outputs_equal_the_golden_ones(case: str, tmp_path: Path) -> None:
    golden = _GOLDEN["cases"][case]
    got = G.produce(case, tmp_path)
    assert sorted(got) == sorted(golden), f"{case}: output files differ"
    same_platform = _GOLDEN.get("platform") == G.platform_id()
    for name, want in golden.items():
        have = got[name]
        if "numbers" in want:  # JSON: every number, to 1e-9 relative
            assert sorted(have["numbers"]) == sorted(want["numbers"]), f"{case}/{name}: keys"
            bad = [k for k, v in want["numbers"].items() if not _close(have["numbers"][k], v, v)]
        else:  # CSV and parquet: per numeric column, the sum and the sum of squares
            assert sorted(have["columns"]) == sorted(want["columns"]), f"{case}/{name}: columns"
            bad = [
                k
                for k, (s, s2) in want["columns"].items()
                if not (
                    _close(have["columns"][k][0], s, s2) and _close(have["columns"][k][1], s2, s2)
                )
            ]
        assert not bad, f"{case}/{name}: values changed in {bad[:10]}"
        if same_platform:
            assert have["sha256"] == want["sha256"], f"{case}/{name}: not byte-identical"
