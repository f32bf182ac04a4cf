"""A refactor changes no result: the fixed-seed tiny session and sweep cell of
``tests/fingerprint.py`` give bit-identical weights, episodes and evaluation records."""

import json

from fingerprint import REFERENCE, fingerprint


def _differences(expected: dict, found: dict, where: str = "") -> list[str]:
    out = []
    for key in sorted(set(expected) | set(found)):
        name = f"{where}/{key}" if where else key
        if key not in found:
            out.append(f"{name}: missing")
        elif key not in expected:
            out.append(f"{name}: not in the reference")
        elif isinstance(expected[key], dict) and isinstance(found[key], dict):
            out.extend(_differences(expected[key], found[key], name))
        elif expected[key] != found[key]:
            out.append(f"{name}: {expected[key]!r} -> {found[key]!r}")
    return out


def test_a_fixed_seed_session_and_sweep_cell_match_the_reference_bit_for_bit(tmp_path, capsys):
    found = fingerprint(tmp_path)
    capsys.readouterr()
    expected = json.loads(REFERENCE.read_text())
    differences = _differences(expected, found)
    assert not differences, "results changed (python tests/fingerprint.py --write if meant):\n" + "\n".join(
        differences[:40])
