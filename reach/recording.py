"""rerun recordings written atomically: logged to a temp file, renamed when complete."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import rerun as rr


@contextmanager
def recording(path: str | os.PathLike[str], application_id: str = "reach") -> Iterator[rr.RecordingStream]:
    """A ``RecordingStream`` saving to ``path``; the file appears only once it is complete."""
    path = Path(path)
    if path.suffix != ".rrd":
        raise ValueError(f"recording path must end in .rrd, got {path}")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    # Chunks close by size, not by the clock: rerun's default closes one every 200 ms, so
    # on a starved CPU a recording came out of many small chunks, 4x its usual size.
    batching = rr.ChunkBatcherConfig(flush_tick=3600.0, flush_num_bytes=2 * 2**20)
    rec = rr.RecordingStream(application_id, batcher_config=batching)
    rec.save(str(tmp))
    try:
        yield rec
        rec.flush()
        rec.disconnect()
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
