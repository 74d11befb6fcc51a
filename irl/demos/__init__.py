"""Demonstrations: the dataset on disk, SUMO's drivers, the keyboard driver, log import, the summary."""
