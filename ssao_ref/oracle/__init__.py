"""The oracle: others' buffers read and written, the comparison against a reference, results on disk."""
