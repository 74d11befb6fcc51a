"""Batch evaluation: batch files, running cases on the workers, results, replays."""
