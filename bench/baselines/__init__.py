"""In-process sweeps over the geometry track's settings (:mod:`bench.baselines.map_sweep`), run by hand."""
