"""The actor's slot of a run, held for the whole process as `hiu actor` holds it: an exclusive
lock on RUN_DIR/actors/actor-N.lock, which the kernel releases when the process ends, however
it ends. A slot names an actor's training starts and labels it in the learner's counters, so
two running actors never share one."""

import fcntl
import os

FIRST_HAND_STARTED_SLOT = 1000


class Slot:
    """A claimed slot; held until `release()` or the process's end."""

    def __init__(self, slot_id, file):
        self.id = slot_id
        self._file = file

    def release(self):
        self._file.close()


def claim_slot(run_dir, slot_id=None):
    """Slot `slot_id` (ValueError naming the holder when a running actor has it), or, when
    None, the first free slot from 1000."""
    if slot_id is not None:
        slot, holder = _try_claim(run_dir, slot_id)
        if slot is None:
            raise ValueError(
                f"actor slot {slot_id} of {run_dir} is taken by a running actor{holder}; give "
                f"another --id, or none to take the first free slot from {FIRST_HAND_STARTED_SLOT}"
            )
        return slot
    slot_id = FIRST_HAND_STARTED_SLOT
    while True:
        slot, _ = _try_claim(run_dir, slot_id)
        if slot is not None:
            return slot
        slot_id += 1


def _try_claim(run_dir, slot_id):
    folder = os.path.join(run_dir, "actors")
    os.makedirs(folder, exist_ok=True)
    f = open(os.path.join(folder, f"actor-{slot_id}.lock"), "a+")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.seek(0)
        pid = f.read().strip()
        f.close()
        return None, f" (pid {pid})" if pid.isdigit() else ""
    except OSError:
        f.close()
        raise
    f.truncate(0)
    f.write(str(os.getpid()))
    f.flush()
    return Slot(slot_id, f), ""
