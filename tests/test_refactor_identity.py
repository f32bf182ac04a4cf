"""A refactor changes no result: the fixed-seed tiny session and sweep cell of
``tests/fingerprint.py`` give bit-identical weights, episodes and evaluation records.

Bit for bit holds between hosts whose CPU kernels run the same instruction sets, so the
reference is this kind of host's. On a kind with none the run is still compared with each
reference kept (a match passes); matching none, it cannot tell a changed result from other
kernels, and is skipped saying which reference to add."""

import pytest

from fingerprint import load_references, fingerprint, host_signature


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
    references, host = load_references(), host_signature()
    if host not in references:
        if found in references.values():
            return
        pytest.skip(f"no reference for a host with {host} (kept: {'; '.join(references)}): "
                    "add one with python tests/fingerprint.py --write at a commit known to be good")
    differences = _differences(references[host], found)
    assert not differences, (
        f"results changed on {host} (python tests/fingerprint.py --write if meant):\n" + "\n".join(differences[:40])
    )
