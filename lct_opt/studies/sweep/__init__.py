"""Envelope sweeps: spec, planning, batches, results document and the run itself."""
