"""Seeded, bounded hostile input on both links while the vehicle flies (tools/fuzz_links.py).

The long run is `python tools/fuzz_links.py --per-class 200 --out docs/robustness.md`.
"""

from __future__ import annotations

import pytest

from tools.fuzz_links import run

pytestmark = pytest.mark.slow  # whole flights: the full suite's, not the fast tier's

MUST_REFUSE = {"NaN/inf COMMAND_LONG", "NaN/inf PARAM_SET", "NaN/inf MISSION_ITEM_INT",
               "absurd mission counts (0, 65535)"}


def test_hostile_input_is_refused_or_ignored_and_changes_nothing(tmp_path):
    results, summary = run(per_class=8, seed=3, workdir=tmp_path)
    assert all(v is None for v in summary["crashes"].values()), summary["crashes"]
    assert summary["changed"] == []
    assert summary["flying"] and summary["failsafes"] == []
    assert summary["max_tilt_deg"] < 15.0
    by_name = {r.name: r for r in results}
    for name in MUST_REFUSE:
        assert by_name[name].refused == by_name[name].sent, name
    # nothing hostile is taken as a command: no ACCEPTED answer to any of it, but to the
    # MAVLink 1 frames, which are valid commands in the older framing (an ARM of the armed
    # vehicle): each of those answered as any command is
    assert all(r.sent > 0 for r in results)
    v1 = by_name.pop("MAVLink 1 frames")
    assert v1.accepted == v1.sent
    assert {n: r.accepted for n, r in by_name.items() if r.accepted} == {}
