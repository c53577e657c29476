"""Encoder-offset calibration from leg-parallelism readings (thesis ch. 7, annex V, DESIGN §7)."""
