"""Sweeps: a grid of whole pipelines (`apprentice sweep SWEEP.toml`), one trial per grid point, each a
run folder of its own under runs/<sweep>/, run in parallel and compared in one report."""
