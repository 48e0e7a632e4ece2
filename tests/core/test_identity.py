"""The meshes stay the same, vertex for vertex: the identity harness against its record.

See ``identity.py`` for the corpus and the fingerprint. A case that differs means the change
altered what a user gets; if that is intended, record anew and write down why.
"""

from __future__ import annotations

import pytest

from .identity import cases, fingerprint, recorded

CASES = list(cases())
RECORD = recorded()


def test_the_record_covers_the_corpus():
    assert sorted(RECORD) == sorted(c.name for c in CASES)


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_mesh_is_unchanged(case):
    assert fingerprint(case) == RECORD[case.name]
