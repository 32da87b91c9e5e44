"""`cosim tune`: the same tuning for both controllers (docs/tuning.md)."""
