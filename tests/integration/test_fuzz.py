"""Seeded, bounded hostile input on both links while the vehicle flies (tools/fuzz_links.py).

The long run is `python tools/fuzz_links.py --per-class 200 --out docs/robustness.md`.
"""

from __future__ import annotations

from tools.fuzz_links import run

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
    assert all(r.sent > 0 and r.refused + r.ignored >= r.sent for r in results)
