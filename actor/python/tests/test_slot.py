"""An actor's slot is held by one running process at a time."""

import os

import pytest

from hiu_actor.slot import claim_slot


def test_a_slot_is_held_once_and_freed_when_released(tmp_path):
    run = str(tmp_path)
    seven = claim_slot(run, 7)
    assert seven.id == 7
    # flock locks of separate opens exclude each other within one process too.
    with pytest.raises(ValueError, match=rf"actor slot 7 of {run} is taken by a running actor \(pid {os.getpid()}\)"):
        claim_slot(run, 7)
    first = claim_slot(run, None)
    second = claim_slot(run, None)
    assert (first.id, second.id) == (1000, 1001)
    first.release()
    assert claim_slot(run, None).id == 1000
    seven.release()
    assert claim_slot(run, 7).id == 7
