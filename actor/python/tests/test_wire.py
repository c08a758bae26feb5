"""The ctypes headers against docs/multiprocess.md, whose tables shared/tests/wire_doc.rs checks
against the Rust structs: so Python and Rust lay out every header alike."""

import ctypes
import pathlib
import re

from hiu_actor import wire

DOC = pathlib.Path(__file__).resolve().parents[3] / "docs" / "multiprocess.md"
CTYPES = {
    "u32": ctypes.c_uint32,
    "u64": ctypes.c_uint64,
    "[u8; 64]": ctypes.c_uint8 * wire.ENV_ID_LEN,
    "[u32; 16]": ctypes.c_uint32 * wire.MAX_EVAL_TASKS,
}


def field_table(type_name):
    """(offset, size, type, field) rows of the page's table under heading `### `type_name``."""
    text = DOC.read_text(encoding="utf-8")
    section = text.split(f"### `{type_name}`", 1)[1].split("\n#", 1)[0]
    rows = []
    for line in section.splitlines():
        cells = [c.strip().strip("`") for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and re.fullmatch(r"\d+", cells[0]):
            rows.append((int(cells[0]), int(cells[1]), cells[2], cells[3]))
    return rows


def test_every_header_is_laid_out_as_the_page_says():
    for struct in (
        wire.TransitionBatchHeader,
        wire.PolicyWeightsHeader,
        wire.LearnerStatus,
        wire.ActorAck,
        wire.EvalRequestHeader,
        wire.EvalResultHeader,
    ):
        doc = field_table(struct.type_name())
        code = [
            (getattr(struct, name).offset, getattr(struct, name).size, c_type, name)
            for name, c_type in struct._fields_
        ]
        assert [(o, s, CTYPES[t], n) for o, s, t, n in doc] == code, struct.type_name()
        offset, size, _, _ = doc[-1]
        assert ctypes.sizeof(struct) == offset + size
    assert ctypes.sizeof(wire.ActorAck) == 48
    # The constants the page lists, as shared/tests/wire_doc.rs reads them for Rust.
    text = DOC.read_text(encoding="utf-8")
    assert re.search(rf"^\| `WIRE_FORMAT` \| {wire.WIRE_FORMAT} \|", text, re.M)


def test_an_ack_is_found_by_its_publisher_id_not_by_actor_and_pid():
    publisher = (0x0123_4567_89AB_CDEF << 64) | 0xFEDC_BA98_7654_3210
    mine = wire.ActorAck(
        actor_id=7,
        incarnation=42,
        next_sequence=3,
        transitions=96,
        publisher_low=0xFEDC_BA98_7654_3210,
        publisher_high=0x0123_4567_89AB_CDEF,
    )
    assert mine.is_for(publisher)
    # Same actor id and pid, another port (a squatter claiming them, or an older incarnation).
    other = wire.ActorAck(7, 42, 3, 96, 0xFEDC_BA98_7654_3210, 0)
    assert not other.is_for(publisher)
    assert not mine.is_for(publisher ^ 1)
