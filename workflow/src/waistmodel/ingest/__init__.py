"""Stages 1-2, ingest: read a marker file (C3D, TRC, CSV), find the waist markers, fill gaps,
filter, pelvis centre and subject frame (``waistmodel ingest``, ``waistmodel inspect``).

Modules
-------
capture
    The :class:`~waistmodel.ingest.capture.Capture` record and the helpers the readers share.
c3d, trc, csvfile
    One reader per file format.
readers
    :func:`~waistmodel.ingest.readers.read_capture` (by extension) and the waist and leg marker
    lookup.
labels
    Label prefixes and aliases, and the one definition of the waist layouts and their roles.
inspect
    :func:`~waistmodel.ingest.inspect.inspect_file`, ``waistmodel inspect``.
signals
    The marker signals: length check, edge trim, gap fill, rigid rebuild, low-pass.
vertical
    The lab's up axis decided from the data (:func:`~waistmodel.ingest.vertical.decide_up`).
pelvis
    The pelvis algorithm (gap filling, low-pass, centre, subject frame, H).
stage
    :func:`~waistmodel.ingest.stage.run_ingest`, ``waistmodel ingest``: the only module that
    knows output paths and provenance.
"""

__all__: list[str] = []
