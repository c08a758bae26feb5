"""Reads a log folder with TensorBoard's own reader and prints what it holds, one value a line:
`S run tag step value` for scalars and `T run tag step hex(utf-8)` for text. Orphaned data (of
steps a restart marker disowns) is kept: the test sees what the files hold, not what the
reader repairs."""

import sys

from tensorboard.backend.event_processing import event_multiplexer

logdir = sys.argv[1]
mux = event_multiplexer.EventMultiplexer(
    size_guidance={"scalars": 0, "tensors": 0}, purge_orphaned_data=False
)
mux.AddRunsFromDirectory(logdir)
mux.Reload()
for run in sorted(mux.Runs()):
    tags = mux.Runs()[run]
    for tag in sorted(tags["scalars"]):
        for event in mux.Scalars(run, tag):
            print("S", run, tag, event.step, repr(event.value))
    for tag in sorted(tags["tensors"]):
        for event in mux.Tensors(run, tag):
            for text in event.tensor_proto.string_val:
                print("T", run, tag, event.step, text.hex())
