"""Stages 1-2, ingest: read a marker file (C3D, TRC, CSV), find the waist markers, fill gaps,
filter, pelvis centre and subject frame (``waistmodel ingest``, ``waistmodel inspect``)."""
